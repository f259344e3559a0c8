"""rosbag2 / MCAP bags of camera images: reading, writing, making and offline processing.

Bag I/O uses ``rosbags`` (pure Python, no ROS installation, no DDS) with the ROS 2 Jazzy
type store; a damaged MCAP file is read record by record with ``mcap`` so that everything
before the damage is still used.  Nothing in this package starts a ROS context.

- :mod:`~bendpath_ros.bags.reader`: open a bag (rosbag2 directory with MCAP or sqlite3
  storage, or a bare ``.mcap`` / ``.db3`` file), pick its image topic, iterate messages.
- :mod:`~bendpath_ros.bags.writer`: write rosbag2 bags (MCAP by default, sqlite3 by option).
- :mod:`~bendpath_ros.bags.truth`: the ground-truth CSV kept beside a generated bag.
- :mod:`~bendpath_ros.bags.make`: images folder / video / synthetic drive -> image bag.
- :mod:`~bendpath_ros.bags.process`: run perception and the advisor over a bag offline.
"""
