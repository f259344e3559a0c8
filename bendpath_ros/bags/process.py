"""``bendpath bag process``: perception and speed advice over a bag, offline.

For every image message, in bag order, exactly what the live nodes do with it:

1. decode it with :mod:`bendpath_ros.messages.image_codec` (the rclpy message is
   deserialised with ``rclpy.serialization``, so the decoder sees the same object type as
   in the node);
2. :meth:`PerceptionSession.process(image, stamp) <bendpath_ros.core.session.
   PerceptionSession.process>` with the perceive node's configuration; when the bag holds
   a ``sensor_msgs/CameraInfo`` topic beside the image topic (``/cam/image_raw`` ->
   ``/cam/camera_info``) and ``use_camera_info`` is on, the newest valid CameraInfo logged
   at or before the image gives the focal length, scaled to the image width, as in the
   node (invalid ones are skipped with one warning; frames before the first run
   uncalibrated);
3. :func:`bendpath_ros.nodes.outputs.build_outputs` -> the perceive topics;
4. :meth:`SpeedAdvisor.observe(stamp, slope, confidence) <bendpath_ros.core.advisor.
   SpeedAdvisor.observe>` and the advise node's messages -> the advise topics.

No ROS context is created and nothing goes over DDS; the outputs are the rclpy messages
the live nodes build, serialised with ``rclpy.serialization.serialize_message``, so they
are equal field for field to what the nodes publish (not always byte for byte: the CDR
serialiser leaves alignment padding bytes uninitialised).  Each output message has the
input's header and is logged at the input message's log time, so the output bag lines up
with the input in Foxglove.  The
result does not depend on the machine's speed: the live ``perceive`` node drops stale
frames when it falls behind, ``bag process`` never does (it is the "every frame"
reference), so both agree exactly whenever the live node dropped nothing.

With ``jobs`` > 1 (``--jobs``) step 2's pipeline call runs in worker processes
(:mod:`bendpath_ros.workers`): the main process still decodes the frames, folds each
into the session's static region before it goes out (that region depends on the images
only) and folds the results into the session (:meth:`PerceptionSession.finish
<bendpath_ros.core.session.PerceptionSession.finish>`), the advisor and the output bag in
bag order, a few frames behind; a stamp going backwards is processed alone, as it resets
the session.  The outputs are those of ``jobs = 1``.

The advisor runs in advisory mode (a bag has no planner ``cmd_vel`` to filter).  Time is
the image stamps, as in the live ``advise`` node; its timer ticks only matter after a
timeout, which cannot happen between frames of a bag processed offline.

The per-frame CSV has one row per input message (a malformed image gets a row with an
``error`` and no outputs, as the live node skips it):

``index, stamp_ns, slope_rad, confidence, raw_slope_rad, motion, advised_speed,
healthy, reason, processing_ms, total_ms, focal_px`` (empty: uncalibrated),
``mask_confidence`` (the measured probability that the frame's own path mask is right,
:func:`~bendpath_ros.core.mask_calibration.mask_probability`; empty with ``--no-mask``,
whose frames make no mask to publish), stage timings
(ms, one column ``<stage>_ms`` per pipeline stage named in any frame's
SceneUnderstanding.timings_ms, empty where a frame had no such stage), ``error``
"""

from __future__ import annotations

import csv
import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from bendpath_ros.bags.reader import (
    COMPRESSED_TYPE,
    BagCorruptError,
    BagError,
    ImageBag,
    header_stamp_ns,
)
from bendpath_ros.bags.writer import BagWriter

#: Fixed leading CSV columns (stage timing columns and ``error`` follow).
CSV_FIELDS = ('index', 'stamp_ns', 'slope_rad', 'confidence', 'raw_slope_rad', 'motion',
              'advised_speed', 'healthy', 'reason', 'processing_ms', 'total_ms', 'focal_px',
              'mask_confidence')


@dataclass(frozen=True)
class ProcessOptions:
    """Options of :func:`process_bag`.

    Attributes
    ----------
    topic : str, optional
        Image topic when the bag has several.
    perceive_params, advise_params : path, optional
        ROS parameter files (the format of ``config/perceive.yaml``); the node defaults
        are used for anything they do not set.
    overlay : bool
        Write ``bendpath/overlay`` too (if the perceive configuration enables it).
    mask : bool
        Write ``bendpath/mask``, ``bendpath/surfaces`` and ``bendpath/overlay``.  False
        writes the slope, the advice and the CSV only, and the frames run
        :func:`~bendpath_ros.core.fusion.slope_method` of the method (``bending`` for
        ``auto``): the same slopes and advice, as the node's ``lazy_mask`` gives a robot
        that subscribes no mask.
    overwrite : bool
        Replace an existing output bag.
    csv_path : path, optional
        Default ``OUT/frames.csv``.
    perceive_overrides, advise_overrides : dict
        Parameter values applied after the files (``{'method': 'forest'}``;
        ``'pipeline_config'`` names a pipeline file).
    jobs : int
        Processes running the pipeline (1: this one).  More give the same outputs (the
        frames are still folded into the session, the advisor and the output bag in bag
        order) in less time on a machine with as many cores.
    """

    topic: str | None = None
    perceive_params: Path | None = None
    advise_params: Path | None = None
    overlay: bool = True
    mask: bool = True
    overwrite: bool = False
    csv_path: Path | None = None
    perceive_overrides: dict = field(default_factory=dict)
    advise_overrides: dict = field(default_factory=dict)
    jobs: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.jobs, int) or isinstance(self.jobs, bool) or self.jobs < 1:
            raise ValueError(f'jobs={self.jobs!r} is not a positive integer')


@dataclass(frozen=True)
class ProcessSummary:
    """What :func:`process_bag` did."""

    bag: Path
    out: Path
    csv: Path
    frames: int
    malformed: int
    topics: dict
    wall_s: float
    bag_s: float
    camera_info: str = 'none'

    @property
    def realtime_factor(self) -> float:
        """Bag duration / processing wall time (> 1: faster than real time)."""
        return self.bag_s / self.wall_s if self.wall_s > 0 else math.inf

    def describe(self) -> str:
        """Return a one-paragraph human summary."""
        fps = self.frames / self.wall_s if self.wall_s > 0 else math.inf
        topics = ', '.join(f'{t} ({n})' for t, n in sorted(self.topics.items()))
        return (f'processed {self.frames} frame(s) of {self.bag} in {self.wall_s:.2f} s '
                f'({fps:.1f} frames/s, x{self.realtime_factor:.2f} real time'
                f'{f"; {self.malformed} malformed skipped" if self.malformed else ""})\n'
                f'intrinsics: {self.camera_info}\n'
                f'wrote {self.out}: {topics}\nwrote {self.csv}')


# -- parameters ----------------------------------------------------------------------------
def read_ros_params(path: str | Path | None, node_name: str,
                    known: set[str] | None = None) -> dict:
    """Return the parameters a ROS 2 params file gives node ``node_name``, dotted names.

    Sections apply in the order rcl applies them: ``/**`` (any node) first, then the
    node's own name (``perceive`` or ``/perceive``); nested maps become dotted names.
    With ``known`` (the node's parameter names), a name in the node's own sections that
    the node does not have is an error (a misspelt name would otherwise be ignored and the
    bag processed with the default); in ``/**``, which may hold other nodes' parameters,
    it is a warning (:class:`UserWarning`).  ROS's own (``use_sim_time``,
    ``qos_overrides.*``) are always allowed.

    Raises
    ------
    ValueError
        The file is not a ROS 2 parameter file, or names a parameter not in ``known``.
    """
    if path is None:
        return {}
    from ruamel.yaml import YAML

    from bendpath_ros.nodes.parameters import dotted
    path = Path(path)
    try:
        data = YAML(typ='safe').load(path.read_text()) or {}
    except Exception as err:  # noqa: BLE001 - any YAML problem is the file's problem
        raise ValueError(f'{path}: not a YAML parameter file: {err}') from None
    if not isinstance(data, dict):
        raise ValueError(f'{path}: not a ROS 2 parameter file (top level is not a map)')
    values: dict = {}
    for section in ('/**', node_name, '/' + node_name):
        params = (data.get(section) or {}).get('ros__parameters') if isinstance(
            data.get(section), dict) else None
        if params:
            flat = dotted(params)
            values.update(flat)
            if known is not None:
                _refuse_unknown(path, node_name, set(flat), known,
                                warn_only=section == '/**')
    return values


def _refuse_unknown(path: Path, node_name: str, names: set[str], known: set[str],
                    warn_only: bool = False) -> None:
    import warnings

    from bendpath_ros.nodes.parameters import unknown_parameters
    unknown = unknown_parameters(names, known)
    if not unknown:
        return
    message = (f'{path}: {node_name} has no parameter ' + ', '.join(unknown)
               + ' (docs/parameters.md lists them)')
    if warn_only:
        warnings.warn(message + "; ignored (a /** section may hold other nodes' parameters)",
                      UserWarning, stacklevel=5)
        return
    raise ValueError(message)


def _node_configs(groups: dict, path, node_name: str, overrides: dict) -> dict:
    """Return a node's config groups from its defaults + params file + overrides."""
    from bendpath_ros.nodes.parameters import flatten, rebuild
    known = {spec.name for prefix, config in groups.values()
             for spec in flatten(config, prefix)}
    values = read_ros_params(path, node_name, known)
    values.update(overrides)
    return {group: rebuild(config, values, prefix)
            for group, (prefix, config) in groups.items()}


def _perceive_configs(options: ProcessOptions) -> dict:
    """Return the perceive node's config groups, from its defaults + file + overrides.

    ``'pipeline'`` is the pipeline file the ``pipeline_config`` parameter names.
    """
    from bendpath_ros.nodes.perceive import parameter_groups
    from bendpath_ros.nodes.pipeline_file import load_pipeline_config
    configs = _node_configs(parameter_groups(), options.perceive_params, 'perceive',
                            options.perceive_overrides)
    configs['pipeline'] = load_pipeline_config(configs['node'].pipeline_config)
    return configs


def _advise_configs(options: ProcessOptions) -> dict:
    """Return the advise node's config groups, from its defaults + file + overrides."""
    from bendpath_ros.nodes.advise import parameter_groups
    return _node_configs(parameter_groups(), options.advise_params, 'advise',
                         options.advise_overrides)


def start_advisor(advisor_config, tick_rate: float):
    """Return a SpeedAdvisor in the state the live ``advise`` node has at the first slope.

    The node starts its advisor at ``t0 = 0`` and ticks it at ``tick_rate`` while it
    waits for the first slope (discovery and start-up take longer than the timeout), so
    when the first frame arrives it is in fail-safe at ``safe_speed``.  The same ticks are
    replayed here on the same time base until the speed has settled; from then on the
    state no longer depends on how long the node waited.
    """
    from bendpath_ros.core.advisor import SpeedAdvisor
    advisor = SpeedAdvisor(advisor_config, t0=0.0)
    cfg = advisor_config
    k = 1
    limit = 10_000  # 1000 s of ticks at 10 Hz: far beyond any sane settle time
    while k < limit:
        t = k / tick_rate
        k += 1
        if t <= cfg.timeout:
            continue
        before = advisor.speed
        advisor.tick(t)
        if advisor.speed == before and advisor.speed <= cfg.safe_speed:
            break
    return advisor


def advice_messages(advice, header, node_config) -> dict:
    """Return ``{topic: rclpy message}`` the ``advise`` node publishes for one slope.

    Advisory mode, as ``AdviseNode._on_slope``: ``bendpath/motion`` (String) and
    ``cmd_vel_advice`` with ``linear.x`` the proposed speed (Twist, or TwistStamped with
    the slope's stamp and ``base_frame`` when ``twist_stamped``).
    """
    from geometry_msgs.msg import Twist, TwistStamped
    from std_msgs.msg import String

    from bendpath_ros.nodes.outputs import copy_header

    twist = Twist()
    twist.linear.x = float(advice.speed)
    if node_config.twist_stamped:
        stamped = TwistStamped(twist=twist, header=copy_header(header))
        stamped.header.frame_id = node_config.base_frame
        twist = stamped
    return {'bendpath/motion': String(data=advice.motion), 'cmd_vel_advice': twist}


def _camera_infos(bag, use: bool) -> tuple[list, str]:
    """Return the valid CameraInfos beside the image topic as ``[(log_time_ns, Intrinsics)]``.

    Also a description for the summary.  Invalid ones are skipped with one
    :class:`UserWarning` (count and first reason); a damaged bag keeps those before the
    damage (the image loop reports the damage).
    """
    import warnings

    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import CameraInfo

    from bendpath_ros.bags.reader import CAMERA_INFO_TYPE
    from bendpath_ros.messages.camera_info import CalibrationError, from_camera_info
    topic = bag.camera_info_topic()
    if topic is None:
        return [], f'no CameraInfo beside {bag.topic}: uncalibrated'
    if not use:
        return [], f'{topic} not used (use_camera_info false): uncalibrated'
    found, rejected = [], []
    try:
        for message in bag.messages(topic, CAMERA_INFO_TYPE):
            try:
                intrinsics = from_camera_info(deserialize_message(message.rawdata, CameraInfo))
            except CalibrationError as err:
                rejected.append(f'#{message.index}: {err}')
                continue
            found.append((message.log_time_ns, intrinsics))
    except BagCorruptError:
        pass
    if rejected:
        warnings.warn(f'{bag.path}: {len(rejected)} CameraInfo message(s) on {topic} '
                      f'ignored, first {rejected[0]}', UserWarning, stacklevel=2)
    if not found:
        return [], f'no valid CameraInfo on {topic}: uncalibrated'
    fx = sorted({round(i.fx, 3) for _, i in found})
    return found, f'{topic} ({len(found)} valid, fx {", ".join(f"{f:g}" for f in fx)})'


# -- processing ----------------------------------------------------------------------------
class _Csv:
    """Per-frame CSV rows, written on :meth:`close` with one column per stage seen."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.rows: list[tuple[dict, dict]] = []
        self.stages: dict[str, None] = {}  # ordered set, first-seen order

    def row(self, values: dict, stages: dict | None) -> None:
        stages = stages or {}
        self.stages.update(dict.fromkeys(stages))
        self.rows.append((values, stages))

    def close(self) -> None:
        with open(self.path, 'w', newline='') as stream:
            writer = csv.writer(stream)
            writer.writerow(list(CSV_FIELDS) + [f'{s}_ms' for s in self.stages] + ['error'])
            for values, stages in self.rows:
                writer.writerow([_fmt(values.get(k)) for k in CSV_FIELDS]
                                + [_fmt(stages.get(s)) for s in self.stages]
                                + [values.get('error', '')])


def _fmt(value) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return '' if math.isnan(value) else repr(value)
    return str(value)


@dataclass
class _Frame:
    """A frame between its preparation and its finish (:func:`process_bag`).

    ``image`` None: a malformed message (only its CSV row).  ``job``: the future of the
    pipeline result ``(SceneUnderstanding, ms)``.
    """

    row: dict
    log_time_ns: int = 0
    header: object = None
    image: object = None
    stamp: float = 0.0
    config: object = None
    t0: float = 0.0
    job: object = None
    static_ms: float = 0.0


def process_bag(bag_path: str | Path, out: str | Path,
                options: ProcessOptions | None = None) -> ProcessSummary:
    """Process every image of ``bag_path``; write the output bag ``out`` and the CSV.

    Raises
    ------
    BagError
        Unusable input or output path (nothing written).
    BagCorruptError
        The input broke off: the output bag and CSV hold every frame before the damage
        (the bag is closed properly and readable), then the error is re-raised.
    ValueError
        Invalid parameters.
    BrokenProcessPool
        A worker process (``jobs`` > 1) died; the outputs hold the frames before it.
    """
    from rclpy.serialization import deserialize_message

    from bendpath_ros.core.fusion import slope_method
    from bendpath_ros.core.mask_calibration import mask_probability
    from bendpath_ros.core.session import PerceptionSession
    from bendpath_ros.messages.camera_info import focal_source, with_focal
    from bendpath_ros.messages.image_codec import (
        ImageDecodeError,
        decode_compressed,
        image_msg_to_bgr,
    )
    from bendpath_ros.nodes.outputs import MASK_TOPICS, build_outputs
    from bendpath_ros.replay.player import message_class
    from bendpath_ros.workers import FramePool

    options = options or ProcessOptions()
    bag = ImageBag(bag_path, options.topic)
    configs = _perceive_configs(options)
    advise = _advise_configs(options)
    if advise['node'].mode != 'advisory':
        raise ValueError("bag process runs the advisor in 'advisory' mode only (a bag has "
                         'no planner cmd_vel to filter)')
    out = Path(out)
    output_config = configs['output']
    if not options.overlay:
        from dataclasses import replace
        output_config = replace(output_config, publish_overlay=False)
    msg_class = message_class(bag.msgtype)
    max_pixels = configs['node'].max_pixels
    session = PerceptionSession(configs['pipeline'], configs['session'])
    method = session.config.method if options.mask else \
        slope_method(session.config.method, configs['pipeline'])
    infos, info_text = _camera_infos(bag, configs['node'].use_camera_info)
    intrinsics, next_info = None, 0
    advisor = start_advisor(advise['advisor'], advise['node'].tick_rate)
    start = time.perf_counter()
    frames = malformed = 0
    first_log = last_log = None
    writer = BagWriter(out, storage='mcap', overwrite=options.overwrite)
    csv_path = Path(options.csv_path) if options.csv_path else out / 'frames.csv'
    failure: BagCorruptError | None = None
    pool = FramePool(options.jobs)
    pending: deque[_Frame] = deque()
    last_stamp: float | None = None

    def finish(frame: _Frame) -> None:
        """Fold one frame's result into the session, the advisor and the outputs."""
        nonlocal frames
        if frame.image is None:                         # malformed: its row only
            table.row(frame.row, None)
            return
        scene, ms = frame.job.result()
        session.pipeline_config = frame.config
        result = session.finish(frame.stamp, scene, frame.static_ms + ms)
        advice = advisor.observe(frame.stamp, result.slope_rad, result.confidence)
        outputs = build_outputs(result, frame.header, output_config, frame.image)
        if not options.mask:
            outputs = {t: m for t, m in outputs.items() if t not in MASK_TOPICS}
        outputs.update(advice_messages(advice, frame.header, advise['node']))
        for topic, out_msg in outputs.items():
            writer.write_rclpy('/' + topic.lstrip('/'), frame.log_time_ns, out_msg)
        frames += 1
        frame.row.update(slope_rad=result.slope_rad, confidence=result.confidence,
                         raw_slope_rad=result.scene.slope_rad, motion=advice.motion,
                         advised_speed=advice.speed, healthy=advice.healthy,
                         reason=advice.reason, processing_ms=result.processing_ms,
                         total_ms=(time.perf_counter() - frame.t0) * 1e3,
                         mask_confidence=(mask_probability(result.scene.method,
                                                           result.scene.confidence)
                                          if options.mask else None))
        table.row(frame.row, dict(result.scene.timings_ms))

    def drain(keep: int = 0) -> None:
        while len(pending) > keep:
            finish(pending.popleft())

    with writer:
        table = _Csv(csv_path)
        try:
            for message in bag:
                t0 = time.perf_counter()
                first_log = message.log_time_ns if first_log is None else first_log
                last_log = message.log_time_ns
                row: dict = {'index': message.index}
                try:
                    msg = deserialize_message(message.rawdata, msg_class)
                    row['stamp_ns'] = header_stamp_ns(msg)
                    if bag.msgtype == COMPRESSED_TYPE:
                        image = decode_compressed(msg, max_pixels)
                    else:
                        image = image_msg_to_bgr(msg, max_pixels)
                except (ImageDecodeError, ValueError, TypeError) as err:
                    malformed += 1
                    row['error'] = f'malformed image skipped: {err}'
                    pending.append(_Frame(row))
                    drain(pool.ahead)
                    continue
                stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                if not math.isfinite(stamp):
                    raise ValueError(f'stamp must be finite, got {stamp}')
                while next_info < len(infos) and infos[next_info][0] <= message.log_time_ns:
                    intrinsics = infos[next_info][1]
                    next_info += 1
                source, focal = focal_source(configs['pipeline'], intrinsics, image.shape[1])
                config = with_focal(configs['pipeline'], focal) \
                    if source == 'camera_info' else configs['pipeline']
                row['focal_px'] = focal
                # A stamp going backwards (a bag that loops) resets the session when the
                # frame is finished, its static region with it: every frame before it is
                # finished first, and it is finished before the next one is prepared.
                backwards = last_stamp is not None and stamp < last_stamp
                last_stamp = stamp
                if backwards:
                    drain()
                t_static = time.perf_counter()
                exclude = session.static_mask(image, stamp)
                static_ms = (time.perf_counter() - t_static) * 1e3
                job = pool.submit(image, method, config, exclude)
                pending.append(_Frame(row, message.log_time_ns, msg.header, image, stamp,
                                      config, t0, job, static_ms))
                drain(0 if backwards else pool.ahead)
            drain()
        except BagCorruptError as err:
            failure = err
            drain()                                     # every frame before the damage
        finally:
            pool.close()
            table.close()
    wall = time.perf_counter() - start
    if failure is not None:
        raise failure
    if frames == 0 and malformed == 0:
        raise BagError(f'{bag.path}: no image message on {bag.topic}')
    bag_s = (last_log - first_log) * 1e-9 if first_log is not None else 0.0
    # A bag of N frames at rate r spans (N - 1) / r; count the last frame's period too.
    if frames + malformed > 1:
        bag_s *= (frames + malformed) / (frames + malformed - 1)
    return ProcessSummary(bag.path, out, csv_path, frames, malformed, dict(writer.counts),
                          wall, bag_s, info_text)
