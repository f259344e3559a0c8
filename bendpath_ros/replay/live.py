"""One live replay: nodes in their own processes, a bag played into them over DDS.

Sequence of :func:`run_live`:

1. start ``perceive`` and ``advise`` (:class:`~bendpath_ros.replay.processes.NodeProcess`)
   in a ``ROS_DOMAIN_ID`` of the caller's, discovery on this machine only;
2. in this process, one rclpy context whose node plays and records the small topics,
   and a second one (its own DDS participant) that records the image topics, each spun
   by an executor thread (see :class:`_Participant` for why two);
3. wait for the graph, never a fixed sleep: the recorder has matched every output
   topic's publisher, ``advise`` subscribes ``bendpath/slope`` and the player's image
   publisher has matched ``perceive``; each of perceive's output publishers and advise's
   slope subscription report (in their status) that they have matched their peers
   themselves; then wait until ``advise`` has settled in its
   start-up fail-safe (no slope for longer than its timeout: it publishes braking advice
   until the speed stops changing).  A robot's advisor has been up for a while when the
   camera starts; waiting for that state, instead of racing discovery, makes the advice
   of a replay reproducible (``bag process`` starts its advisor in the same state);
4. play (bag timing / rate factor, or re-stamped and looped for a fixed duration when
   benchmarking), then wait until ``perceive`` has been quiet for ``settle_s``;
5. read each node's resident memory, stop the nodes (SIGINT), return everything.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from bendpath_ros.bags.reader import COMPRESSED_TYPE, ImageBag, cdr_header_stamp_ns
from bendpath_ros.replay.processes import NodeProcess, ros_environment, write_fastdds_profile
from bendpath_ros.replay.recorder import Received

#: Topics recorded by default (relative; design.md names).
OUTPUT_TOPICS = ('bendpath/mask', 'bendpath/surfaces', 'bendpath/slope', 'cmd_vel_advice',
                 'bendpath/motion')
OVERLAY_TOPIC = 'bendpath/overlay'
DIAGNOSTICS_TOPIC = '/diagnostics'
#: Small topics recorded by the player's own participant (the latency path).
LIGHT_TOPICS = ('bendpath/slope', 'cmd_vel_advice', 'bendpath/motion', DIAGNOSTICS_TOPIC)
#: perceive's outputs: one message per processed frame each.
FRAME_TOPICS = ('bendpath/mask', 'bendpath/surfaces', 'bendpath/slope', OVERLAY_TOPIC)


class LiveRunError(RuntimeError):
    """The live run could not be set up (a node died, the graph did not match)."""


@dataclass
class LiveRun:
    """Everything a live replay produced.

    Attributes
    ----------
    published : int
        Image messages published.
    publish_ns : dict of int to int
        Image header stamp (ns) -> wall time of publication, ``time.time_ns()``.
    received : list of Received
        Every output message, in arrival order (receive wall time, same clock).
    rss_kib : dict of str to (int, int)
        Node name -> (VmRSS, VmHWM) at the end of the input, KiB.
    returncodes : dict of str to int
        Node exit statuses after SIGINT (0 = clean shutdown).
    play_error : str
        Why playing stopped early ('' = the whole input was played).
    play_s : float
        Wall time of the playing phase, s.
    logs : dict of str to Path
        Node name -> its log file.
    types : dict of str to str
        Recorded topic -> ROS type.
    rss_samples : list of (float, dict)
        Loop mode: (seconds since the start of the input, node name -> (VmRSS, VmHWM)).
    perceive_counters : dict of str to int
        The last ``perceive`` diagnostics counters (``frames_received``,
        ``frames_processed``, ``frames_dropped`` (stale), ``frames_malformed``,
        ``frames_failed``), read after the input ended.
    """

    published: int = 0
    publish_ns: dict[int, int] = field(default_factory=dict)
    received: list[Received] = field(default_factory=list)
    rss_kib: dict[str, tuple[int, int]] = field(default_factory=dict)
    returncodes: dict[str, int] = field(default_factory=dict)
    play_error: str = ''
    play_s: float = 0.0
    logs: dict[str, Path] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    rss_samples: list[tuple[float, dict]] = field(default_factory=list)
    perceive_counters: dict[str, int] = field(default_factory=dict)

    @property
    def lost_in_transport(self) -> int | None:
        """Published images ``perceive`` never received (None: no diagnostics seen)."""
        received = self.perceive_counters.get('frames_received')
        return None if received is None else self.published - received


def restamp(rawdata: bytes, stamp_ns: int) -> bytes:
    """Return a CDR message (first field a Header) with ``header.stamp`` replaced.

    Used when a short bag is looped for a long benchmark: every publication gets a fresh,
    increasing stamp, so the latency is measured per message and the perception session
    never sees time go backwards.
    """
    import struct
    data = bytearray(rawdata)
    order = '<' if data[1] & 1 else '>'
    struct.pack_into(order + 'iI', data, 4, stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
    return bytes(data)


def _loop_play(player, rate_hz: float, duration_s: float, should_stop,
               sample=None, sample_every_s: float = 10.0) -> tuple[int, dict]:
    """Publish the bag's messages in a loop at ``rate_hz`` for ``duration_s``, re-stamped.

    ``sample(elapsed_s)`` is called about every ``sample_every_s`` seconds (memory).
    """
    frames = [m.rawdata for m in player.bag]
    publish_ns: dict[int, int] = {}
    start = time.monotonic()
    count = 0
    period = 1.0 / rate_hz
    next_sample = 0.0
    while not should_stop():
        due = start + count * period
        if due - start >= duration_s:
            break
        if sample is not None and due - start >= next_sample:
            sample(due - start)
            next_sample += sample_every_s
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now = time.time_ns()
        player.publisher.publish(restamp(frames[count % len(frames)], now))
        publish_ns[now] = now
        count += 1
    return count, publish_ns


def run_live(bag_path: str | Path, work_dir: str | Path, domain_id: int, *,
             topic: str | None = None, rate: float = 1.0,
             perceive_params: dict | None = None, advise_params: dict | None = None,
             perceive_params_file: str | Path | None = None,
             advise_params_file: str | Path | None = None,
             record_overlay: bool = False, record_topics: tuple[str, ...] = OUTPUT_TOPICS,
             perceive_cpus: set[int] | None = None,
             loop_rate_hz: float | None = None, loop_duration_s: float = 0.0,
             settle_s: float = 1.5, match_timeout_s: float = 40.0,
             shm_segment_mib: int | None = None,
             progress: Callable[[str], None] | None = None) -> LiveRun:
    """Replay ``bag_path`` through the real nodes and record their outputs.

    Parameters
    ----------
    bag_path : path
        Image bag (see :class:`~bendpath_ros.bags.reader.ImageBag`).
    work_dir : path
        Node logs and ROS logs go here.
    domain_id : int
        ``ROS_DOMAIN_ID`` of the run (nodes and this process).
    topic : str, optional
        Image topic of the bag when it has several.
    rate : float
        Bag timing factor (2 = twice as fast, 0 = as fast as possible).
    perceive_params, advise_params : dict, optional
        ROS parameters of the nodes (after their params files).
    record_overlay : bool
        Also record ``bendpath/overlay`` (perceive must publish it).
    record_topics : tuple of str
        Output topics to record (must include ``bendpath/slope``); long runs leave out
        the images so the recording stays small.
    perceive_cpus : set of int, optional
        Pin ``perceive`` to these CPUs.
    loop_rate_hz, loop_duration_s : float
        Benchmark mode: ignore the bag timing, publish its frames in a loop at
        ``loop_rate_hz`` for ``loop_duration_s`` with fresh stamps.
    settle_s : float
        After the input ends, wait until no ``bendpath/slope`` arrived for this long.
    match_timeout_s : float
        Longest wait for discovery.
    shm_segment_mib : int, optional
        Give every participant of the run (nodes and this process) a Fast DDS shared-
        memory segment of this size (:func:`~bendpath_ros.replay.processes.
        write_fastdds_profile`); None keeps Fast DDS' default.  Takes effect in this
        process only if no DDS participant was created in it before.
    progress : callable, optional
        Called with short status lines.

    Raises
    ------
    LiveRunError
        A node died or the graph did not match within ``match_timeout_s``; the message
        carries the node's log tail.
    """
    import os

    from bendpath_ros.replay.player import BagPlayer, wait_for
    from bendpath_ros.replay.recorder import TopicRecorder

    say = progress or (lambda _line: None)
    work_dir = Path(work_dir)
    log_dir = work_dir / 'ros_log'
    log_dir.mkdir(parents=True, exist_ok=True)
    profile = None
    if shm_segment_mib is not None:
        profile = write_fastdds_profile(work_dir / 'fastdds_profile.xml', shm_segment_mib)
    env = ros_environment(domain_id, log_dir, fastdds_profile=profile)
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR')})
    if 'FASTRTPS_DEFAULT_PROFILES_FILE' in env:
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = env['FASTRTPS_DEFAULT_PROFILES_FILE']
    bag = ImageBag(bag_path, topic)
    perceive_params = dict(perceive_params or {})
    if bag.msgtype == COMPRESSED_TYPE:  # played on image/compressed: perceive must listen
        perceive_params.setdefault('subscribe_compressed', True)
    run = LiveRun()
    nodes = {
        'perceive': NodeProcess('perceive', env, work_dir / 'perceive.log',
                                perceive_params, perceive_params_file, cpus=perceive_cpus),
        'advise': NodeProcess('advise', env, work_dir / 'advise.log', advise_params,
                              advise_params_file),
    }
    run.logs = {name: proc.log_path for name, proc in nodes.items()}
    topics = tuple(record_topics) + ((OVERLAY_TOPIC,) if record_overlay else ()) \
        + (DIAGNOSTICS_TOPIC,)
    light = [t for t in topics if t in LIGHT_TOPICS]
    heavy = [t for t in topics if t not in LIGHT_TOPICS]
    participants = [_Participant('bendpath_replay', domain_id)]
    if heavy:
        participants.append(_Participant('bendpath_replay_images', domain_id))
    node = participants[0].node

    def check_nodes() -> None:
        for name, proc in nodes.items():
            if not proc.alive():
                raise LiveRunError(f'{name} exited with status {proc.process.returncode}:\n'
                                   f'{proc.log_tail()}')

    try:
        recorder = _Recorders([TopicRecorder(node, light)] + (
            [TopicRecorder(participants[1].node, heavy)] if heavy else []))
        player = BagPlayer(node, bag)
        say(f'waiting for perceive and advise (ROS_DOMAIN_ID={domain_id}) ...')
        deadline = time.monotonic() + match_timeout_s

        def matched() -> bool:
            check_nodes()
            return (not recorder.wait_until_matched(timeout=0.0)
                    and node.count_subscribers('bendpath/slope') >= 2
                    and player.publisher.get_subscription_count() >= 1)
        if not wait_for(matched, max(deadline - time.monotonic(), 0.0), period=0.1):
            missing = recorder.wait_until_matched(timeout=0.0)
            raise LiveRunError(
                f'graph did not match within {match_timeout_s:.0f} s: unmatched outputs '
                f'{missing}, image subscribers {player.publisher.get_subscription_count()}, '
                f'slope subscribers {node.count_subscribers("bendpath/slope")}\n'
                + '\n'.join(f'--- {n}.log\n{p.log_tail()}' for n, p in nodes.items()))
        # The graph's view (above) can run ahead of a publisher's own matching: wait
        # until perceive reports that each recorded output's publisher has matched its
        # readers (the recorder, and advise on the slope), so that no first frame's output
        # is published before its reader matched.
        wanted = {t: 1 for t in topics if t in FRAME_TOPICS}
        wanted['bendpath/slope'] = 2
        if not wait_for(lambda: (check_nodes() or True) and _publishers_matched(
                recorder.snapshot(), wanted), timeout=match_timeout_s, period=0.1):
            raise LiveRunError(
                f'perceive did not match its readers within {match_timeout_s:.0f} s '
                f'(wanted {wanted}, last reported '
                f'{perceive_matched(recorder.snapshot())})\n{nodes["perceive"].log_tail()}')
        # The same from advise's side: its slope subscription has matched perceive's
        # publisher (a reader that has not matched a writer drops what it sends).
        def advise_matched() -> bool:
            check_nodes()
            return (advise_count(recorder.snapshot(), 'slope_publishers') or 0) >= 1
        if not wait_for(advise_matched, timeout=match_timeout_s, period=0.1):
            raise LiveRunError(
                f'advise did not match the slope publisher within {match_timeout_s:.0f} s'
                f'\n{nodes["advise"].log_tail()}')
        advice_topic = node.resolve_topic_name('cmd_vel_advice')
        if advice_topic in recorder.types:
            say('waiting for advise to settle in its start-up fail-safe ...')
            if not wait_for(lambda: (check_nodes() or True) and _advice_settled(
                    recorder.snapshot(), advice_topic), timeout=match_timeout_s, period=0.1):
                raise LiveRunError('advise published no settled start-up advice within '
                                   f'{match_timeout_s:.0f} s\n{nodes["advise"].log_tail()}')
        say(f'playing {len(bag)} frames of {bag.topic} '
            + (f'in a loop at {loop_rate_hz:g} Hz for {loop_duration_s:g} s'
               if loop_rate_hz else f'at rate x{rate:g}'))
        start = time.monotonic()
        if loop_rate_hz:
            def sample(elapsed: float) -> None:
                run.rss_samples.append(
                    (elapsed, {name: proc.rss_kib() for name, proc in nodes.items()}))
            run.published, run.publish_ns = _loop_play(
                player, loop_rate_hz, loop_duration_s, lambda: any(
                    not p.alive() for p in nodes.values()), sample)
        else:
            played = player.play(rate=rate, should_stop=lambda: any(
                not p.alive() for p in nodes.values()))
            run.published, run.publish_ns = played.published, played.publish_ns
            run.play_error = str(played.error) if played.error else ''
        run.play_s = time.monotonic() - start
        check_nodes()
        run.rss_kib = {name: proc.rss_kib() for name, proc in nodes.items()}

        # perceive's outputs end when it has worked off its last frame; advise keeps
        # publishing (braking after its timeout), so it does not count as activity.
        slope_topic = node.resolve_topic_name('bendpath/slope')

        def quiet() -> bool:
            slopes = [m for m in recorder.snapshot() if m.topic == slope_topic][-1:]
            last = slopes[0].recv_ns if slopes else start_ns
            return time.time_ns() - last > settle_s * 1e9
        start_ns = time.time_ns()
        wait_for(quiet, timeout=30.0, period=0.05)
        frame_topics = [node.resolve_topic_name(t) for t in topics if t in FRAME_TOPICS]
        advice_topic = node.resolve_topic_name('cmd_vel_advice') \
            if 'cmd_vel_advice' in topics else None

        def all_outputs_in() -> bool:
            # perceive's newest status has counted every frame whose outputs arrived
            # (status and outputs travel on different topics, in no guaranteed order: the
            # next status, 1 Hz by default, catches up), every per-frame output of the
            # counted frames has arrived (a reliable sample held back by a
            # retransmission, e.g. a large mask, can arrive late), and so has the advice
            # on every slope (one more hop: the last frame's comes last), and advise's
            # newest status has counted every slope (it reports once a second)
            received = recorder.snapshot()
            done = perceive_counters(received).get('frames_processed')
            return done is not None and all(
                sum(m.topic == t for m in received) == done for t in frame_topics) \
                and _advised_every_slope(received, slope_topic, advice_topic) \
                and advise_count(received, 'slopes_received') == done
        wait_for(all_outputs_in, timeout=10.0, period=0.1)
        run.received = recorder.snapshot()
        run.types = dict(recorder.types)
        run.perceive_counters = perceive_counters(run.received)
    finally:
        for name, proc in nodes.items():
            run.returncodes[name] = proc.stop()
        for participant in participants:
            participant.close()
    return run


class _Participant:
    """An rclpy context with one node spun by its own executor thread (one DDS participant).

    The image topics are recorded by a second participant so that their megabyte
    samples and callbacks never queue in front of the small latency-critical ones
    (``bendpath/slope``, ``cmd_vel_advice``).  What actually removed the latency spikes
    seen in replays (p95 image -> advice about 750 ms) was the larger Fast DDS
    shared-memory segment (``shm_segment_mib``, measured p95 38 ms); the split only keeps
    the two kinds of traffic apart.
    """

    def __init__(self, name: str, domain_id: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(domain_id))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self) -> None:
        """Stop spinning, destroy the node, shut the context down."""
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=5.0)


class _Recorders:
    """Several TopicRecorders (one per participant) seen as one."""

    def __init__(self, parts) -> None:
        self.parts = parts

    @property
    def types(self) -> dict[str, str]:
        merged: dict[str, str] = {}
        for part in self.parts:
            merged.update(part.types)
        return merged

    def wait_until_matched(self, timeout: float = 0.0) -> list[str]:
        return [t for part in self.parts for t in part.wait_until_matched(timeout)]

    def snapshot(self) -> list[Received]:
        return sorted((m for part in self.parts for m in part.snapshot()),
                      key=lambda m: m.recv_ns)


def _advice_settled(received: list[Received], topic: str) -> bool:
    """Return True once two consecutive ``cmd_vel_advice`` messages have equal speed."""
    from rclpy.serialization import deserialize_message

    from bendpath_ros.replay.player import message_class
    speeds = []
    for message in received:
        if message.topic == topic:
            msg = deserialize_message(message.rawdata, message_class(message.msgtype))
            speeds.append((msg.twist if hasattr(msg, 'twist') else msg).linear.x)
    return len(speeds) >= 2 and speeds[-1] == speeds[-2]


def _advised_every_slope(received: list[Received], slope_topic: str,
                         advice_topic: str | None) -> bool:
    """Tell whether a stamped advice with each recorded slope's stamp was recorded.

    True without recorded advice or with unstamped advice (``Twist``: nothing to match).
    """
    advice = [m for m in received if m.topic == advice_topic]
    if advice_topic is None or not advice or not advice[0].msgtype.endswith('TwistStamped'):
        return True
    stamps = {cdr_header_stamp_ns(m.rawdata) for m in advice}
    return all(cdr_header_stamp_ns(m.rawdata) in stamps
               for m in received if m.topic == slope_topic)


def _last_status(received: list[Received], key: str) -> dict[str, str] | None:
    """Return the key-value pairs of the newest status on ``/diagnostics`` that has ``key``."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    for message in reversed(received):
        if message.topic != DIAGNOSTICS_TOPIC:
            continue
        for status in deserialize_message(message.rawdata, DiagnosticArray).status:
            values = {kv.key: kv.value for kv in status.values}
            if key in values:
                return values
    return None


def perceive_matched(received: list[Received]) -> dict[str, int]:
    """Return the matched subscriptions per output of the last ``perceive`` status.

    ``{}`` before any status arrived (or from a ``perceive`` that does not report them).
    """
    values = _last_status(received, 'matched_subscribers')
    if values is None:
        return {}
    pairs = (item.rpartition('=') for item in values['matched_subscribers'].split())
    return {topic: int(n) for topic, _, n in pairs if n.isdigit()}


def _publishers_matched(received: list[Received], wanted: dict[str, int]) -> bool:
    """Tell whether perceive's last status shows at least ``wanted`` readers per output."""
    got = perceive_matched(received)
    return bool(got) and all(got.get(t, 0) >= n for t, n in wanted.items())


def advise_count(received: list[Received], key: str) -> int | None:
    """Return a count of ``advise``'s last recorded status (None before any has it).

    ``key``: ``'slopes_received'`` (slopes it has taken in) or ``'slope_publishers'``
    (publishers its slope subscription itself has matched).
    """
    values = _last_status(received, key)
    return None if values is None else int(values[key])


def perceive_counters(received: list[Received]) -> dict[str, int]:
    """Return the frame counters of the last ``perceive`` status on ``/diagnostics``."""
    values = _last_status(received, 'frames_received')
    if values is None:
        return {}
    return {k: int(v) for k, v in values.items()
            if k.startswith('frames_') and v.lstrip('-').isdigit()}


def write_recording(run: LiveRun, path: str | Path) -> Path:
    """Write a run's received messages as an MCAP rosbag2 bag (log time = receive time)."""
    from bendpath_ros.bags.writer import BagWriter
    with BagWriter(path, storage='mcap', overwrite=True) as writer:
        for message in run.received:
            writer.write_raw(message.topic, message.recv_ns, message.msgtype, message.rawdata)
    return Path(path)
