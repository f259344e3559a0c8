"""Start the package's nodes as separate processes, the way ``ros2 run`` would.

``ros2 run bendpath_ros perceive`` executes ``<prefix>/lib/bendpath_ros/perceive``; when
that launcher is installed (a real ``pip install .`` or ``colcon build``) it is used here
too, so the demo exercises what a user runs.  In a source checkout without it the node
module is run with the current interpreter (``python -m bendpath_ros.nodes.<exe>``).

Every process gets its own environment: a ``ROS_DOMAIN_ID``, discovery restricted to
this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), ``ROS_LOG_DIR`` and one BLAS
thread; its output goes to a log file whose tail is shown when it fails.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

#: Node executables of the package.
EXECUTABLES = ('perceive', 'advise')


def node_command(exe: str) -> list[str]:
    """Command that runs node ``exe``: the installed launcher, else ``python -m``."""
    launcher = Path(sys.prefix) / 'lib' / 'bendpath_ros' / exe
    if launcher.is_file() and os.access(launcher, os.X_OK):
        return [str(launcher)]
    return [sys.executable, '-m', f'bendpath_ros.nodes.{exe}']


#: Fast DDS XML profile with a larger shared-memory segment (``{segment}`` bytes).
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- Written by bendpath_ros.replay: a shared-memory segment large enough for camera
     images.  Fast DDS' default segment (512 KiB) cannot hold a 640x480 bgr8 frame; such
     samples then hold back the small reliable topics of the same participant. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>bendpath_shm</transport_id>
      <type>SHM</type>
      <segment_size>{segment}</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>bendpath_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="bendpath_large_shm" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>bendpath_shm</transport_id>
        <transport_id>bendpath_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""


def write_fastdds_profile(path: str | Path, segment_mib: int) -> Path:
    """Write :data:`FASTDDS_PROFILE` with a ``segment_mib`` MiB segment; return the path."""
    if not 1 <= int(segment_mib) <= 1024:
        raise ValueError(f'shared-memory segment must be 1..1024 MiB, got {segment_mib}')
    path = Path(path)
    path.write_text(FASTDDS_PROFILE.format(segment=int(segment_mib) * 1024 * 1024))
    return path


def ros_environment(domain_id: int, log_dir: str | Path, base: dict | None = None,
                    fastdds_profile: str | Path | None = None) -> dict:
    """Environment of a ROS process confined to this machine and ``domain_id``.

    ``fastdds_profile`` sets ``FASTRTPS_DEFAULT_PROFILES_FILE`` unless the environment
    already names one (a user's own transport configuration wins).

    Raises
    ------
    ValueError
        ``domain_id`` outside 0..101 (the range ROS 2 maps to UDP ports on Linux).
    """
    if not 0 <= int(domain_id) <= 101:
        raise ValueError(f'ROS_DOMAIN_ID must be in 0..101, got {domain_id}')
    env = dict(os.environ if base is None else base)
    env.update(ROS_DOMAIN_ID=str(int(domain_id)), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_LOG_DIR=str(log_dir), PYTHONUNBUFFERED='1', OMP_NUM_THREADS='1',
               OPENBLAS_NUM_THREADS='1')
    env.pop('ROS_STATIC_PEERS', None)
    if fastdds_profile is not None:
        env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(fastdds_profile))
    return env


def _ros_value(value) -> str:
    """Format a parameter value as ``--ros-args -p name:=value`` wants it (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def read_rss_kib(pid: int) -> tuple[int, int] | None:
    """Return ``(VmRSS, VmHWM)`` of a process in KiB from ``/proc``, or None if gone."""
    try:
        text = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return None
    values = {}
    for line in text.splitlines():
        key, _, rest = line.partition(':')
        if key in ('VmRSS', 'VmHWM'):
            values[key] = int(rest.split()[0])
    if 'VmRSS' not in values:
        return None
    return values['VmRSS'], values.get('VmHWM', values['VmRSS'])


class NodeProcess:
    """One node running in its own process.

    Parameters
    ----------
    exe : str
        ``perceive`` or ``advise``.
    env : dict
        From :func:`ros_environment`.
    log_path : path
        stdout and stderr of the process.
    params : dict, optional
        ROS parameters (``-p name:=value``), after ``params_file``.
    params_file : path, optional
        ``--params-file`` (e.g. ``config/perceive.yaml``).
    remaps : dict, optional
        ``-r from:=to``.
    cpus : set of int, optional
        CPU affinity (e.g. ``{0}`` to measure on one core).
    """

    def __init__(self, exe: str, env: dict, log_path: str | Path,
                 params: dict | None = None, params_file: str | Path | None = None,
                 remaps: dict | None = None, cpus: set[int] | None = None) -> None:
        if exe not in EXECUTABLES:
            raise ValueError(f'unknown node {exe!r}; nodes: {EXECUTABLES}')
        self.exe = exe
        self.log_path = Path(log_path)
        args = ['--ros-args']
        if params_file is not None:
            args += ['--params-file', str(params_file)]
        for name, value in (params or {}).items():
            args += ['-p', f'{name}:={_ros_value(value)}']
        for src, dst in (remaps or {}).items():
            args += ['-r', f'{src}:={dst}']
        self.command = node_command(exe) + args
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, 'wb')
        self.process = subprocess.Popen(self.command, env=env, stdout=self._log,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        if cpus:
            os.sched_setaffinity(self.process.pid, cpus)

    @property
    def pid(self) -> int:
        """Process id (the launcher ``exec`` s Python, so it stays the node's pid)."""
        return self.process.pid

    def alive(self) -> bool:
        """Return True while the process runs."""
        return self.process.poll() is None

    def rss_kib(self) -> tuple[int, int] | None:
        """``(VmRSS, VmHWM)`` in KiB, or None when the process has ended."""
        return read_rss_kib(self.pid)

    def log_tail(self, lines: int = 15) -> str:
        """Return the last ``lines`` lines of the process output."""
        try:
            text = self.log_path.read_text(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (a clean ``rclpy`` shutdown), then SIGTERM, then SIGKILL; return status."""
        try:
            for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0),
                              (signal.SIGKILL, 3.0)):
                if self.process.poll() is not None:
                    break
                self.process.send_signal(sig)
                try:
                    self.process.wait(wait)
                except subprocess.TimeoutExpired:
                    continue
            return self.process.wait(1.0)
        finally:
            self._log.close()


def wait_alive(processes: list[NodeProcess], seconds: float) -> NodeProcess | None:
    """Sleep up to ``seconds`` while checking the processes; return the first that died."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        for proc in processes:
            if not proc.alive():
                return proc
        time.sleep(0.05)
    return None
