"""Write rosbag2 bags (MCAP storage by default, sqlite3 ``.db3`` by option) with ``rosbags``.

The bag is a rosbag2 directory (``metadata.yaml`` + one storage file), readable by
``ros2 bag``, Foxglove and :mod:`bendpath_ros.bags.reader`.  Messages are written as CDR
bytes: either ``rosbags`` message objects (serialised with the ROS 2 Jazzy type store) or
bytes produced elsewhere, e.g. by ``rclpy.serialization.serialize_message``, so that a bag
written offline holds the very messages a live node would publish.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin

from bendpath_ros.bags.reader import BagError, typestore

#: Storage names accepted by :class:`BagWriter` -> rosbags storage plugin.
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


def ros_type_name(msg_or_class) -> str:
    """Return ``pkg/msg/Type`` of an rclpy or rosbags message (object or class)."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    name = getattr(cls, '__msgtype__', None)  # rosbags classes carry it
    if name:
        return name
    package = cls.__module__.split('.')[0]  # rclpy: sensor_msgs.msg._image.Image
    return f'{package}/msg/{cls.__name__}'


class BagWriter:
    """A rosbag2 bag being written; use as a context manager.

    Parameters
    ----------
    path : str or Path
        Bag directory to create.
    storage : {'mcap', 'sqlite3'}
        Storage plugin; MCAP (default) is what Foxglove opens directly.
    overwrite : bool
        Remove an existing bag directory at ``path`` first (rosbags never overwrites).

    Raises
    ------
    BagError
        ``path`` exists (and not ``overwrite``), or an unknown storage.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap',
                 overwrite: bool = False) -> None:
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f'unknown bag storage {storage!r}; choose from {sorted(STORAGES)}')
        if self.path.exists():
            if not overwrite:
                raise BagError(f'{self.path} exists already (use another path or overwrite)')
            if self.path.is_dir() and not (self.path / 'metadata.yaml').exists() and any(
                    self.path.iterdir()):
                raise BagError(f'{self.path} is a non-empty directory that is not a bag; '
                               'refusing to delete it')
            shutil.rmtree(self.path) if self.path.is_dir() else self.path.unlink()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.storage = storage
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self._open = False

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # Always close properly: after an input error the messages written so far must
        # stay readable (metadata.yaml, MCAP summary).
        self.close()

    def open(self) -> None:
        """Create the bag directory and storage file."""
        self._writer.open()
        self._open = True

    def close(self) -> None:
        """Finish the storage file and write ``metadata.yaml``; idempotent."""
        if self._open:
            self._open = False
            self._writer.close()

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare ``topic`` of ROS type ``msgtype`` (``pkg/msg/Type``); idempotent."""
        if topic in self._connections:
            return
        if msgtype not in typestore().types:
            raise BagError(f'message type {msgtype} unknown to the ROS 2 Jazzy type store')
        self._connections[topic] = self._writer.add_connection(topic, msgtype,
                                                               typestore=typestore())
        self.counts[topic] = 0

    def write_raw(self, topic: str, log_time_ns: int, msgtype: str, rawdata: bytes) -> None:
        """Write CDR bytes of type ``msgtype`` on ``topic`` at ``log_time_ns``."""
        self.add_topic(topic, msgtype)
        self._writer.write(self._connections[topic], int(log_time_ns), rawdata)
        self.counts[topic] += 1

    def write_rosbags(self, topic: str, log_time_ns: int, msg) -> None:
        """Serialise a ``rosbags`` message object and write it."""
        msgtype = msg.__msgtype__
        self.write_raw(topic, log_time_ns, msgtype, typestore().serialize_cdr(msg, msgtype))

    def write_rclpy(self, topic: str, log_time_ns: int, msg) -> None:
        """Serialise an rclpy message with ``rclpy.serialization`` and write it.

        No ROS context is needed; the message is encoded as a live publisher encodes it.
        """
        from rclpy.serialization import serialize_message
        self.write_raw(topic, log_time_ns, ros_type_name(msg), serialize_message(msg))
