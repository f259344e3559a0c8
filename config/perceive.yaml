perceive:
  ros__parameters: {}
