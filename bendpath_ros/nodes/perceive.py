"""The ``perceive`` node: camera image in, path understanding out.

Subscribes ``image`` (sensor_msgs/Image) and, when enabled, ``image/compressed``
(sensor_msgs/CompressedImage); publishes, each with the input header copied,
``bendpath/mask``, ``bendpath/surfaces``, ``bendpath/slope`` and ``bendpath/overlay``
(see :mod:`bendpath_ros.nodes.outputs`; the overlay only when ``publish_overlay`` is set
and someone subscribes it, since drawing it costs more than the other messages), and
``/diagnostics``.

Parameters: the handful an integrator tunes (QoS, inputs, rates, smoothing, confidence
gates, overlay; :class:`PerceiveConfig`, ``SessionConfig``, ``OutputConfig``); the core's
internals come from the pipeline file named by ``pipeline_config``
(:mod:`bendpath_ros.nodes.pipeline_file`), reloaded when the parameter is set.

Intrinsics (``use_camera_info``): the node subscribes the ``camera_info`` topic beside the
image topic it resolved (image_pipeline convention: ``/robot/cam/image_raw`` ->
``/robot/cam/camera_info``).  The newest valid CameraInfo's fx, scaled by image width /
calibration width, is the pipeline's ``slope.focal_px`` for every frame after it; before
one arrives (or if none ever does) ``slope.focal_px`` of the pipeline file applies (0 =
uncalibrated).  An invalid CameraInfo is ignored with a rate-limited warning naming what
is wrong, and the previous valid one stays in use.

Newest frame only (rclpy#763, ros2/ros2#509): the subscription callback only stores the
message in a one-slot mailbox; a worker thread processes whatever is in the slot.  A
frame that is replaced before the worker took it is dropped and counted, so when the
pipeline is slower than the camera the node skips frames instead of building a queue and
lagging behind.  The subscription's own history depth is ``qos_depth`` (1 by default).

Worker processes (``workers`` > 1): the worker thread still takes the newest frame from
the mailbox, decodes it and folds it into the session's static region, then hands the
pipeline call to one of ``workers`` processes (:mod:`bendpath_ros.workers`) as soon as one
is free, so up to ``workers`` frames are in the pipeline at once; a collector thread takes
their results in the order they were handed out, folds them into the session
(:meth:`~bendpath_ros.core.session.PerceptionSession.finish`) and publishes them.  The
outputs of each frame are what one process would give for the same frames (a stamp going
backwards, which resets the session, aside); the node then
keeps up with a camera up to ``workers`` times faster (the latency of a frame stays what
the pipeline takes).

The mask on demand (``lazy_mask``, on by default): while nobody subscribes
``bendpath/mask``, ``bendpath/surfaces`` or ``bendpath/overlay`` -- a robot that takes
only the slope and the advice -- the frames run
:func:`~bendpath_ros.core.fusion.slope_method` of the method (``bending`` for ``auto``),
which gives the same slope, motion and confidence without the forest road that only the
mask needs; the first frame after a mask subscriber appears runs the method again (the
smoothed mask starts afresh).  Diagnostics ``frame_method`` says which ran last.

Two threads per frame (``parallel_methods``, off by default; with ``workers`` 1 where the
node may use two or more CPUs): method ``auto``'s forest method runs in a second thread
while its bending method runs in the worker thread; the outputs are the same, and a frame
takes about the longer of the two methods instead of their sum where a core is idle (with
the camera driver busy on the same cores it gains nothing, docs/measurements.md).

A message that cannot be decoded is skipped with a rate-limited warning and counted; an
exception from the pipeline is logged and counted too: the node never dies from a
message.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field, replace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from visualization_msgs.msg import MarkerArray

from bendpath_ros.core.fusion import slope_method
from bendpath_ros.core.mask_calibration import mask_probability
from bendpath_ros.core.pipeline import slope_source
from bendpath_ros.core.session import PerceptionSession, SessionConfig
from bendpath_ros.messages.camera_info import (
    CalibrationError,
    camera_info_topic,
    focal_source,
    from_camera_info,
    with_focal,
)
from bendpath_ros.messages.image_codec import (
    ImageDecodeError,
    decode_compressed,
    image_msg_to_bgr,
)
from bendpath_ros.nodes.outputs import (
    MASK_TOPICS,
    TOPIC_MASK,
    TOPIC_OVERLAY,
    TOPIC_SLOPE,
    TOPIC_SURFACES,
    OutputConfig,
    build_outputs,
)
from bendpath_ros.nodes.parameters import ParameterBinding, StartupParameterError
from bendpath_ros.nodes.pipeline_file import PipelineFileError, load_pipeline_config
from bendpath_ros.nodes.runtime import endpoints, run_node
from bendpath_ros.workers import BrokenProcessPool, FramePool


@dataclass(frozen=True)
class PerceiveConfig:
    """Node-level parameters of ``perceive`` (the QoS and topic ones are read-only)."""

    qos_reliability: str = field(default='best_effort', metadata={
        'description': "input QoS reliability: 'best_effort' (sensor data) or 'reliable' "
                       '(read-only)'})
    qos_depth: int = field(default=1, metadata={
        'description': 'input QoS history depth; 1 = newest frame only (read-only)',
        'range': (1, 100)})
    subscribe_image: bool = field(default=True, metadata={
        'description': 'subscribe image (sensor_msgs/Image) (read-only)'})
    subscribe_compressed: bool = field(default=False, metadata={
        'description': 'subscribe image/compressed (sensor_msgs/CompressedImage) (read-only)'})
    use_camera_info: bool = field(default=True, metadata={
        'description': 'subscribe camera_info beside the image topic and use its fx as the '
                       'focal length (read-only)'})
    pipeline_config: str = field(default='', metadata={
        'description': "YAML file of the pipeline's internals (config/pipeline.yaml lists "
                       "them); '' = built-in defaults; setting it reloads the file"})
    max_pixels: int = field(default=7680 * 4320, metadata={
        'description': 'refuse images with more pixels than this (malformed / bomb)',
        'range': (1, 2 ** 31 - 1)})
    diagnostics_period: float = field(default=1.0, metadata={
        'description': 'period of /diagnostics, s', 'range': (0.05, 60.0)})
    no_image_timeout: float = field(default=2.0, metadata={
        'description': 'diagnostics WARN when no image arrived for this long, s',
        'range': (0.1, 600.0)})
    min_evidence: float = field(default=0.3, metadata={
        'description': 'diagnostics WARN when the slope confidence is below this (0..1)',
        'range': (0.0, 1.0)})
    warn_throttle: float = field(default=5.0, metadata={
        'description': 'at most one warning per this many seconds per kind, s',
        'range': (0.0, 3600.0)})
    workers: int = field(default=1, metadata={
        'description': "processes running the pipeline; 1 = the node's own thread, more "
                       'process that many frames at once on as many cores (read-only)',
        'range': (1, 64)})
    lazy_mask: bool = field(default=True, metadata={
        'description': 'while nobody subscribes bendpath/mask, bendpath/surfaces or '
                       'bendpath/overlay, run only what the slope needs (method auto: its '
                       'bending method; the same slope and advice, the forest road skipped)'})
    parallel_methods: bool = field(default=False, metadata={
        'description': "method auto: run its two methods in two threads at once (the same "
                       'results; faster only where a core is idle, docs/measurements.md); '
                       'applies with workers 1 on a process that may use two or more CPUs, '
                       "and sets the pipeline file's fusion.parallel_methods (read-only)"})

    def __post_init__(self) -> None:
        if self.qos_reliability not in ('best_effort', 'reliable'):
            raise ValueError(f"qos_reliability={self.qos_reliability!r} is not "
                             "'best_effort' or 'reliable'")
        if not (self.subscribe_image or self.subscribe_compressed):
            raise ValueError('subscribe_image and subscribe_compressed are both false: '
                             'the node would have no input')


def parallel_methods_apply(node: PerceiveConfig) -> bool:
    """Whether the node runs ``auto``'s two methods in two threads (``parallel_methods``).

    Only with ``workers`` 1 (more workers already keep the cores busy with frames) and when
    the process may run on two or more CPUs (on one, the threads only take turns and cost
    a little more than running one after the other).
    """
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):    # not Linux
        cpus = os.cpu_count() or 1
    return bool(node.parallel_methods) and node.workers == 1 and cpus >= 2


READ_ONLY = ('qos_reliability', 'qos_depth', 'subscribe_image', 'subscribe_compressed',
             'use_camera_info', 'workers', 'parallel_methods')


def parameter_groups() -> dict:
    """Return the parameter groups of the node: ``{group: (prefix, default config)}``."""
    return {
        'node': ('', PerceiveConfig()),
        'session': ('', SessionConfig()),
        'output': ('', OutputConfig()),
    }


class _Stats:
    """Counters shown in diagnostics; written by both threads under the node's lock."""

    def __init__(self) -> None:
        self.received = self.processed = self.dropped = self.malformed = self.errors = 0
        self.last_receipt = None            # monotonic s
        self.processing_ms: list[float] = []  # pipeline only, since the last diagnostics
        self.frame_ms: list[float] = []       # decode + pipeline + messages (before publish)
        self.window_start = time.monotonic()
        self.window_received = 0
        self.window_processed = 0
        self.last_confidence = math.nan
        self.last_mask_confidence = math.nan  # core.mask_calibration of the last frame
        self.last_slope = math.nan
        self.last_slope_source = 'none'
        self.last_work_scale = 1.0          # the scale the last frame was processed at
        self.last_method = 'none'           # the method the last frame ran
        self.last_problem = ''
        self.camera_info_received = self.camera_info_rejected = 0
        self.last_focal = math.nan          # focal length of the last frame, px (nan: none)
        self.last_intrinsics = 'none'       # where it came from
        # Frames the camera published that never reached the callback (the reader's
        # history was overwritten while the node was busy, or lost in transport), from
        # gaps of the publication sequence number: exact with one publisher per topic.
        self.unseen = 0
        self.last_seq: dict[str, int] = {}


@dataclass(eq=False)
class _Job:
    """A frame whose pipeline call runs in a worker process (``workers`` > 1).

    Compared by identity (``eq=False``): the pipeline holds each frame once.
    """

    result: object          # the pool's Future of (SceneUnderstanding, ms)
    generation: int         # FramePool.generation when it was handed out
    header: object
    image: object
    stamp: float
    start: float            # perf_counter when the worker thread took the message
    static_ms: float
    source: str
    focal: float


class PerceiveNode(Node):
    """Subscribe ``image``, run the pipeline on the newest frame, publish the results."""

    def __init__(self) -> None:
        super().__init__('perceive')
        self._lock = threading.Condition()  # mailbox, counters, config updates (brief)
        self._session_update: dict = {}     # new configs, applied by the worker
        self.stats = _Stats()
        self._params = ParameterBinding(self, parameter_groups(), READ_ONLY,
                                        self._on_params)
        cfg = self._params.configs
        self._parallel = parallel_methods_apply(cfg['node'])
        try:
            pipeline = self._load_pipeline(cfg['node'].pipeline_config)
        except PipelineFileError as exc:
            raise StartupParameterError(
                f"invalid start-up parameter 'pipeline_config': {exc}") from None
        self._session = PerceptionSession(pipeline, cfg['session'])
        self._pipeline = pipeline            # as the pipeline file gives it (worker thread)
        self._intrinsics = None              # the newest valid CameraInfo's
        self._applied = (self._pipeline, None)  # (pipeline file's config, camera focal/None)
        self._pending = None  # (kind, msg): the one-slot mailbox
        self._frame_method_last = None       # the method of the last frame handed out
        qos = QoSProfile(depth=cfg['node'].qos_depth, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.BEST_EFFORT
                         if cfg['node'].qos_reliability == 'best_effort'
                         else ReliabilityPolicy.RELIABLE,
                         durability=qos_profile_sensor_data.durability)
        if cfg['node'].subscribe_image:
            self.create_subscription(Image, 'image',
                                     lambda m, info: self._on_msg('raw', m, info), qos)
        if cfg['node'].subscribe_compressed:
            self.create_subscription(CompressedImage, 'image/compressed',
                                     lambda m, info: self._on_msg('compressed', m, info), qos)
        self.camera_info_topic = ''
        if cfg['node'].use_camera_info:
            image = 'image' if cfg['node'].subscribe_image else 'image/compressed'
            self.camera_info_topic = camera_info_topic(self.resolve_topic_name(image))
            self.create_subscription(CameraInfo, self.camera_info_topic,
                                     self._on_camera_info, qos)
        self._pubs = {
            TOPIC_MASK: self.create_publisher(Image, TOPIC_MASK, 10),
            TOPIC_SURFACES: self.create_publisher(MarkerArray, TOPIC_SURFACES, 10),
            TOPIC_SLOPE: self.create_publisher(Vector3Stamped, TOPIC_SLOPE, 10),
            TOPIC_OVERLAY: self.create_publisher(Image, TOPIC_OVERLAY, 10),
        }
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._diag_timer = self.create_timer(cfg['node'].diagnostics_period, self._diagnose)
        self._running = True
        self._pool = None
        self._in_flight: deque[_Job] = deque()   # handed to the pool, in that order
        self._session_lock = threading.Lock()     # worker thread vs. collector thread
        self._collector = None
        if cfg['node'].workers > 1:
            self._pool = FramePool(cfg['node'].workers)
            self._collector = threading.Thread(target=self._collect, name='perceive-collector',
                                               daemon=True)
            self._collector.start()
        self._worker = threading.Thread(target=self._work, name='perceive-worker',
                                        daemon=True)
        self._worker.start()
        node = cfg['node']
        self.get_logger().info(
            f'ready: {endpoints(self)}; method {cfg["session"].method}; input QoS '
            f'{node.qos_reliability}, depth {node.qos_depth}'
            + ('' if node.use_camera_info else '; camera_info not used')
            + (f'; {node.workers} worker processes' if node.workers > 1 else '')
            + ('; the mask stage only while the mask is subscribed (lazy_mask)'
               if node.lazy_mask and cfg['session'].method == 'auto' else '')
            + ('; auto in two threads' if self._parallel and cfg['session'].method == 'auto'
               else ''))

    # -- parameters -------------------------------------------------------------------
    def _load_pipeline(self, path: str):
        """Load a pipeline file; set its ``fusion.parallel_methods`` as the node runs it."""
        pipeline = load_pipeline_config(path)
        return replace(pipeline, fusion=replace(pipeline.fusion,
                                                parallel_methods=self._parallel))

    def _on_params(self, changed: dict) -> None:
        # The session belongs to the worker thread: it takes the new configs before its
        # next frame, so a parameter call never waits for a frame to finish.  A pipeline
        # file that does not load refuses the change (PipelineFileError is a ValueError).
        update = {k: v for k, v in changed.items() if k == 'session'}
        if 'node' in changed and changed['node'].pipeline_config != \
                self._params.configs['node'].pipeline_config:
            update['pipeline'] = self._load_pipeline(changed['node'].pipeline_config)
        with self._lock:
            self._session_update.update(update)
        if 'node' in changed and changed['node'].diagnostics_period != \
                self._params.configs['node'].diagnostics_period:
            self._diag_timer.cancel()
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(changed['node'].diagnostics_period,
                                                 self._diagnose)

    # -- input ------------------------------------------------------------------------
    def _on_msg(self, kind: str, msg, info=None) -> None:
        seq = info.get('publication_sequence_number') if isinstance(info, dict) else None
        with self._lock:
            last = self.stats.last_seq.get(kind)
            if seq and last and seq > last + 1:
                self.stats.unseen += seq - last - 1
            if seq:
                self.stats.last_seq[kind] = seq
            self.stats.received += 1
            self.stats.window_received += 1
            self.stats.last_receipt = time.monotonic()
            if self._pending is not None:
                self.stats.dropped += 1  # the worker never saw it: stale
            self._pending = (kind, msg)
            self._lock.notify()

    def _on_camera_info(self, msg) -> None:
        try:
            intrinsics = from_camera_info(msg)
        except CalibrationError as exc:
            with self._lock:
                self.stats.camera_info_rejected += 1
                self.stats.last_problem = f'camera_info ignored: {exc}'
            self.get_logger().warning(f'camera_info on {self.camera_info_topic} ignored: '
                                      f'{exc}', throttle_duration_sec=self._throttle())
            return
        with self._lock:
            self.stats.camera_info_received += 1
            self._intrinsics = intrinsics

    def _work(self) -> None:
        while True:
            with self._lock:
                while self._running and (self._pending is None or (
                        self._pool is not None and len(self._in_flight)
                        >= self._params.configs['node'].workers)):
                    self._lock.wait(0.5)
                if not self._running:
                    return
                kind, msg = self._pending
                self._pending = None
            try:
                if self._pool is not None:
                    self._submit(kind, msg)
                else:
                    self._process(kind, msg)
            except Exception as exc:  # noqa: BLE001 - the node must survive any frame
                if not self._running:
                    return
                self._count_failure('pipeline', exc)

    def _count_failure(self, stage: str, exc: Exception) -> None:
        """Count a frame lost to an exception and log it (rate-limited)."""
        with self._lock:
            self.stats.errors += 1
            self.stats.last_problem = f'{stage} error: {exc!r}'
        self.get_logger().error(f'frame skipped, {stage} error: {exc!r}',
                                throttle_duration_sec=self._throttle())

    def _throttle(self) -> float:
        return float(self._params.configs['node'].warn_throttle)

    def _decode(self, kind: str, msg):
        """Return the message's BGR image, or None (counted and warned) if malformed."""
        max_pixels = self._params.configs['node'].max_pixels
        try:
            if kind == 'raw':
                return image_msg_to_bgr(msg, max_pixels)
            return decode_compressed(msg, max_pixels)
        except ImageDecodeError as exc:
            with self._lock:
                self.stats.malformed += 1
                self.stats.last_problem = f'malformed {kind} image: {exc}'
            self.get_logger().warning(f'malformed {kind} image skipped: {exc}',
                                      throttle_duration_sec=self._throttle())
            return None

    def _take_updates(self) -> None:
        """Apply the parameter changes made since the last frame (worker thread)."""
        with self._lock:
            update, self._session_update = self._session_update, {}
        self._pipeline = update.get('pipeline', self._pipeline)
        if 'session' in update:
            self._session.config = update['session']

    def _prepare(self, kind: str, msg):
        """Return ``(image, stamp, source, focal)`` of a message (None: malformed).

        Also applies the parameter changes and the intrinsics for the frame.
        """
        image = self._decode(kind, msg)
        if image is None:
            return None
        self._take_updates()
        source, focal = self._apply_intrinsics(image.shape[1])
        return image, msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, source, focal

    def _process(self, kind: str, msg) -> None:
        start = time.perf_counter()
        frame = self._prepare(kind, msg)
        if frame is None:
            return
        image, stamp, source, focal = frame
        result = self._session.process(image, stamp, self._frame_method())
        self._publish(result, msg.header, image, start, source, focal)

    def _frame_method(self) -> str:
        """Return the method of the next frame (worker thread, session lock held if any).

        The session's method; while nobody subscribes the mask, the surfaces or the
        overlay (``lazy_mask``), :func:`~bendpath_ros.core.fusion.slope_method` of it.
        Going back to the session's method forgets the smoothed mask (it was smoothed
        over the other method's masks).
        """
        method = self._session.config.method
        if self._params.configs['node'].lazy_mask and not any(
                self._pubs[t].get_subscription_count() for t in MASK_TOPICS):
            method = slope_method(method, self._session.pipeline_config)
        if method != self._frame_method_last:
            if self._frame_method_last is not None:
                self._session.forget_mask()
                self.get_logger().info(f'frames now run method {method}'
                                       + (' (nobody subscribes the mask)'
                                          if method != self._session.config.method else ''))
            self._frame_method_last = method
        with self._lock:
            self.stats.last_method = method
        return method

    def _submit(self, kind: str, msg) -> None:
        """Decode a frame, fold it into the static region, hand its pipeline call out."""
        start = time.perf_counter()
        with self._session_lock:
            frame = self._prepare(kind, msg)
            if frame is None:
                return
            image, stamp, source, focal = frame
            t_static = time.perf_counter()
            exclude = self._session.static_mask(image, stamp)
            static_ms = (time.perf_counter() - t_static) * 1e3
            args = (image, self._frame_method(), self._session.pipeline_config, exclude)
        with self._lock:
            try:
                future = self._pool.submit(*args)
            except BrokenProcessPool as exc:      # a worker died while none was busy
                self._restart_locked(exc, self._pool.generation)
                future = self._pool.submit(*args)
            job = _Job(future, self._pool.generation, msg.header, image, stamp, start,
                       static_ms, source, focal)
            self._in_flight.append(job)
            self._lock.notify_all()

    def _collect(self) -> None:
        """Publish the pool's results in the order the frames were handed out."""
        while True:
            with self._lock:
                while self._running and not self._in_flight:
                    self._lock.wait(0.5)
                if not self._running:
                    return
                job = self._in_flight[0]
            try:
                scene, ms = job.result.result(timeout=0.5)
            except TimeoutError:
                continue
            except BrokenProcessPool as exc:
                with self._lock:
                    self._restart_locked(exc, job.generation)
                continue
            except Exception as exc:  # noqa: BLE001 - the node must survive any frame
                self._drop(job)
                if not self._running:
                    return
                self._count_failure('pipeline', exc)
                continue
            try:
                with self._session_lock:
                    result = self._session.finish(job.stamp, scene, job.static_ms + ms)
                self._publish(result, job.header, job.image, job.start, job.source, job.focal)
            except Exception as exc:  # noqa: BLE001
                self._count_failure('output', exc)
            finally:
                self._drop(job)

    def _restart_locked(self, exc: Exception, generation: int) -> None:
        """Start new workers after one died (caller holds the lock); count the lost frames.

        Only once per dead pool: a frame of an earlier ``generation`` than the pool's
        finds it restarted already.  The frames handed to the dead pool are lost.
        """
        lost = [j for j in self._in_flight if j.generation == generation]
        for j in lost:
            self._in_flight.remove(j)
        self._lock.notify_all()
        if generation != self._pool.generation or not self._running:
            return
        self._pool.restart()
        self.stats.errors += len(lost)
        self.stats.last_problem = f'worker process died: {exc!r}'
        self.get_logger().error(f'a worker process died ({exc!r}): {len(lost)} frame(s) '
                                'skipped, workers restarted',
                                throttle_duration_sec=self._throttle())

    def _drop(self, job: _Job) -> None:
        """Take a finished frame out of the pipeline (unless a restart took it already)."""
        with self._lock:
            if job in self._in_flight:
                self._in_flight.remove(job)
            self._lock.notify_all()

    def _publish(self, result, header, image, start: float, source: str, focal: float
                 ) -> None:
        """Build and publish one frame's outputs; count it."""
        cfg = self._params.configs
        # The overlay costs most of the message building: draw it only for a subscriber
        # (what image_transport does); the other outputs are always published.
        wanted = self._pubs[TOPIC_OVERLAY].get_subscription_count() > 0
        outputs = build_outputs(result, header, cfg['output'], image if wanted else None)
        frame_ms = (time.perf_counter() - start) * 1e3
        # Counted before its outputs go out: a /diagnostics status that arrives after a
        # frame's outputs always includes that frame (the diagnostics timer runs on another
        # thread and could fire between the two; the live replay saw 22 counted of 23).
        with self._lock:
            self.stats.processed += 1
            self.stats.window_processed += 1
            self.stats.processing_ms.append(result.processing_ms)
            self.stats.frame_ms.append(frame_ms)
            self.stats.last_confidence = result.confidence
            self.stats.last_mask_confidence = mask_probability(result.scene.method,
                                                               result.scene.confidence)
            self.stats.last_slope = result.slope_rad
            self.stats.last_slope_source = slope_source(result.scene)
            self.stats.last_work_scale = float(
                result.scene.details.get('work_scale', (1.0, 1.0))[0])
            self.stats.last_intrinsics, self.stats.last_focal = source, focal
        for topic, out in outputs.items():
            self._pubs[topic].publish(out)

    def _apply_intrinsics(self, width: int) -> tuple[str, float]:
        """Give the session the focal length of an image ``width`` wide; return its source.

        :func:`~bendpath_ros.messages.camera_info.focal_source`: the newest valid
        CameraInfo's fx (scaled to the width), else the pipeline file's ``slope.focal_px``.
        """
        with self._lock:
            intrinsics = self._intrinsics
        base = self._pipeline
        source, focal = focal_source(base, intrinsics, width)
        # the config the session needs: the pipeline file's, or it with the camera's focal
        wanted = (base, focal if source == 'camera_info' else None)
        if wanted[0] is not self._applied[0] or wanted[1] != self._applied[1]:
            self._session.pipeline_config = base if wanted[1] is None \
                else with_focal(base, focal)
            self._applied = wanted
        return source, focal

    # -- diagnostics ------------------------------------------------------------------
    def _diagnose(self) -> None:
        cfg = self._params.configs['node']
        now = time.monotonic()
        with self._lock:
            s = self.stats
            elapsed = max(now - s.window_start, 1e-6)
            in_rate, out_rate = s.window_received / elapsed, s.window_processed / elapsed
            times, frames = sorted(s.processing_ms), sorted(s.frame_ms)
            s.processing_ms, s.frame_ms, s.window_start = [], [], now
            s.window_received = s.window_processed = 0
            age = None if s.last_receipt is None else now - s.last_receipt
            values = {
                'input_rate_hz': f'{in_rate:.2f}', 'processed_rate_hz': f'{out_rate:.2f}',
                'processing_ms_median': f'{times[len(times) // 2]:.1f}' if times else 'nan',
                'processing_ms_max': f'{times[-1]:.1f}' if times else 'nan',
                'frame_ms_median': f'{frames[len(frames) // 2]:.1f}' if frames else 'nan',
                'frames_received': str(s.received), 'frames_processed': str(s.processed),
                'frames_dropped': str(s.dropped), 'frames_unseen': str(s.unseen),
                'frames_malformed': str(s.malformed),
                'frames_failed': str(s.errors),
                'evidence': f'{s.last_confidence:.3f}', 'slope_rad': f'{s.last_slope:.4f}',
                'slope_source': s.last_slope_source,
                'work_scale': f'{s.last_work_scale:g}',
                'mask_confidence': f'{s.last_mask_confidence:.3f}',
                'method': self._params.configs['session'].method,
                'frame_method': s.last_method,
                'pipeline_config': self._params.configs['node'].pipeline_config
                or '(built-in defaults)',
                'intrinsics': s.last_intrinsics, 'focal_px': f'{s.last_focal:.2f}',
                'camera_info_topic': self.camera_info_topic or '(not subscribed)',
                'camera_info_received': str(s.camera_info_received),
                'camera_info_rejected': str(s.camera_info_rejected),
                'last_problem': s.last_problem,
                # subscriptions each output publisher has matched (its own count, which
                # can lag behind the graph's: a sample published before a reader matched
                # never reaches that reader)
                'matched_subscribers': ' '.join(
                    f'{topic}={pub.get_subscription_count()}'
                    for topic, pub in self._pubs.items()),
            }
            confidence = s.last_confidence
        level, message = DiagnosticStatus.OK, 'ok'
        if age is None or age > cfg.no_image_timeout:
            level = DiagnosticStatus.WARN
            message = 'no image received yet' if age is None else f'no image for {age:.1f} s'
        elif not confidence >= cfg.min_evidence:  # also NaN
            level = DiagnosticStatus.WARN
            message = f'evidence too weak to advise ({confidence:.2f} < {cfg.min_evidence})'
        status = DiagnosticStatus(
            level=level, name=f'{self.get_fully_qualified_name()}: perception',
            message=message, hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array)

    def destroy_node(self) -> None:
        """Stop the worker thread, then destroy the node."""
        with self._lock:
            self._running = False
            self._lock.notify_all()
        if self._worker.is_alive():
            self._worker.join(timeout=5.0)
        if self._collector is not None and self._collector.is_alive():
            self._collector.join(timeout=5.0)
        if self._pool is not None:
            self._pool.close()
        super().destroy_node()


def main(args=None) -> int:
    """Run the node (``ros2 run bendpath_ros perceive``)."""
    return run_node(PerceiveNode, args, name='perceive')


if __name__ == '__main__':
    sys.exit(main())
