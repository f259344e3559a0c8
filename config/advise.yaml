advise:
  ros__parameters: {}
