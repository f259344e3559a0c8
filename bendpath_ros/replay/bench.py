"""Node benchmark: what the live nodes sustain, their latency, drops and memory.

Every figure is measured in one run against a baseline of the same run:

- **baseline**: :func:`bendpath_ros.core.pipeline.understand` alone, in this process,
  pinned to the same core as ``perceive``, on the same frames (median ms per frame ->
  the rate the bare pipeline could sustain);
- **capacity** at each image size: frames published at ``probe_hz`` (60 Hz: faster than
  the pipeline) for ``trial_s``; the processed rate is what ``perceive`` keeps on one core
  (it drops the stale frames by design).  The trials subscribe with reliable QoS so that
  nothing is lost before the node; one 30 Hz trial with the best-effort camera default
  shows what the transport itself loses;
- **sustained rate, no growing lag**: trials at 90 % of that capacity, then 15 % lower
  each time (at most ``3`` trials) until at most 1 % of the frames are dropped; reported
  with the dropped frames and the growth of the latency image -> ``cmd_vel_advice`` over
  the trial (median of the last third minus median of the first third, and the
  least-squares trend in ms per minute; about 0 = no growing lag);
- **latency and drops at 30 Hz** at each size;
- **memory**: resident set (VmRSS) of each node, with the worker processes it started,
  sampled every 10 s during a long 30 Hz run (default 10 minutes);
- **bag process**: frames per second and the factor relative to real time on a 30 Hz bag,
  against the baseline pipeline time; from a second pass over the bag, the first (which
  pays the process's imports and first calls, a large share on a short bag) beside it.

``perceive`` is pinned to one CPU (``perceive_cpu``); this process (player, recorder,
baseline) runs on the other when there is one.  The frames are the synthetic drive,
looped and re-stamped with the publication time.

``workers`` N > 1 measures ``perceive -p workers:=N`` (and ``bag process --jobs N``): the
node and its worker processes are pinned to N CPUs; this process runs on the others, or
shares them when there are no more.  The baseline stays one ``understand()`` on one core.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bendpath_ros.replay.live import run_live

BENCH_TOPICS = ('bendpath/slope', 'cmd_vel_advice', 'bendpath/motion')


@dataclass
class TrialResult:
    """One loop-mode trial of the live nodes."""

    size: tuple[int, int]
    input_hz: float
    duration_s: float
    published: int
    processed: int
    latency_ms: list[float] = field(default_factory=list)
    lag_trend_ms_per_min: float = math.nan
    rss_samples: list = field(default_factory=list)
    rss_end: dict = field(default_factory=dict)
    counters: dict = field(default_factory=dict)

    @property
    def lag_growth_ms(self) -> float:
        """Median latency of the last third of the trial minus that of the first third."""
        n = len(self.latency_ms) // 3
        if n < 3:
            return math.nan
        return float(np.median(self.latency_ms[-n:]) - np.median(self.latency_ms[:n]))

    @property
    def drop_fraction(self) -> float:
        """Dropped / published."""
        return self.dropped / self.published if self.published else math.nan

    @property
    def processed_hz(self) -> float:
        """Processed frames per second of input time."""
        return self.processed / self.duration_s if self.duration_s > 0 else math.nan

    @property
    def dropped(self) -> int:
        """Published frames that produced no slope."""
        return self.published - self.processed

    def latency(self, q: float) -> float:
        """Latency percentile ``q`` (0..100), ms."""
        return float(np.percentile(self.latency_ms, q)) if self.latency_ms else math.nan


def _affinity(cpus: set[int] | None) -> None:
    if cpus and hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, cpus)


def cpu_plan(workers: int = 1) -> tuple[set[int], set[int] | None]:
    """Return (perceive's CPUs, this process' CPUs): different cores when possible.

    perceive gets ``workers`` CPUs (at most all of them); this process the rest, or None
    (no pinning) when none are left.
    """
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else [0]
    n = max(1, min(int(workers), len(cpus)))
    own = set(cpus[n:])
    return set(cpus[:n]), own or None


def make_frames_bag(path: Path, width: int, height: int, frames: int, rate_hz: float = 30.0):
    """Render ``frames`` of the synthetic drive at ``width`` x ``height`` into a bag."""
    from bendpath_ros.bags.make import frames_from_synthetic, make_bag
    return make_bag(frames_from_synthetic(frames, width, height, seed=1,
                                          workers=min(2, os.cpu_count() or 1)),
                    path, rate_hz=rate_hz, overwrite=True)


def baseline_ms(bag_path: Path, cpus: set[int], repeats: int = 1, with_mask: bool = False
                ) -> list[float]:
    """Per-frame wall time of ``understand`` alone (perceive's defaults), pinned to ``cpus``.

    ``with_mask`` False (as :func:`trial`): the method perceive runs while nobody
    subscribes its mask (``lazy_mask``: :func:`~bendpath_ros.core.fusion.slope_method` of
    its method); True: its method.
    """
    import cv2

    from bendpath_ros.bags.reader import ImageBag, deserialize
    from bendpath_ros.core.fusion import slope_method
    from bendpath_ros.core.pipeline import understand
    from bendpath_ros.messages.image_codec import image_msg_to_bgr
    from bendpath_ros.nodes.perceive import parameter_groups
    from bendpath_ros.nodes.pipeline_file import default_config

    method = parameter_groups()['session'][1].method
    config = default_config()
    if not with_mask:
        method = slope_method(method, config)
    images = [image_msg_to_bgr(deserialize(m)) for m in ImageBag(bag_path)]
    saved = os.sched_getaffinity(0)
    cv2.setNumThreads(1)
    _affinity(cpus)
    try:
        understand(images[0], method=method, config=config)  # warm-up
        times = []
        for _ in range(repeats):
            for image in images:
                start = time.perf_counter()
                understand(image, method=method, config=config)
                times.append((time.perf_counter() - start) * 1e3)
    finally:
        _affinity(saved)
    return times


def analyse(run, size, input_hz: float, duration_s: float) -> TrialResult:
    """Turn a loop-mode :class:`LiveRun` into a :class:`TrialResult`."""
    from rclpy.serialization import deserialize_message

    from bendpath_ros.replay.player import message_class
    slopes, latency, when = set(), [], []
    for received in run.received:
        if received.topic.endswith('bendpath/slope') or received.topic.endswith(
                'cmd_vel_advice'):
            msg = deserialize_message(received.rawdata, message_class(received.msgtype))
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            published = run.publish_ns.get(stamp)
            if published is None:
                continue  # advise's own fail-safe ticks
            if received.topic.endswith('bendpath/slope'):
                slopes.add(stamp)
            else:
                latency.append((received.recv_ns - published) * 1e-6)
                when.append(published * 1e-9)
    trend = math.nan
    if len(latency) >= 10:
        t = np.asarray(when) - when[0]
        trend = float(np.polyfit(t, np.asarray(latency), 1)[0] * 60.0)
    order = np.argsort(when)
    latency = [latency[i] for i in order]
    return TrialResult(size, input_hz, duration_s, run.published, len(slopes), latency,
                       trend, run.rss_samples, dict(run.rss_kib), dict(run.perceive_counters))


def trial(bag_path: Path, work_dir: Path, domain_id: int, size, input_hz: float,
          duration_s: float, perceive_cpus, own_cpus, qos: str = 'reliable',
          progress=None, workers: int = 1, with_mask: bool = False) -> TrialResult:
    """Run the nodes with the bag looped at ``input_hz`` for ``duration_s``.

    ``qos`` is perceive's ``qos_reliability``: ``reliable`` measures what the node keeps
    up with (nothing is lost before it), ``best_effort`` (the camera default) adds what
    the transport loses.  The recorder subscribes the advice's topics
    (:data:`BENCH_TOPICS`), as a robot that takes only the advice, so perceive runs only
    what the slope needs (``lazy_mask``); ``with_mask`` subscribes ``bendpath/mask`` too
    and measures the full method.
    """
    saved = os.sched_getaffinity(0)
    _affinity(own_cpus)
    try:
        run = run_live(bag_path, work_dir, domain_id, advise_params={'twist_stamped': True},
                       perceive_params={'qos_reliability': qos, 'workers': int(workers)},
                       record_topics=BENCH_TOPICS + (('bendpath/mask',) if with_mask
                                                     else ()),
                       perceive_cpus=perceive_cpus,
                       loop_rate_hz=input_hz, loop_duration_s=duration_s, settle_s=1.0,
                       progress=progress)
    finally:
        _affinity(saved)
    return analyse(run, size, input_hz, duration_s)


def bag_process_throughput(bag_path: Path, out: Path, cpus: set[int], jobs: int = 1,
                           passes: int = 2) -> list:
    """Run ``bag process --jobs jobs`` pinned to ``cpus`` ``passes`` times; their summaries.

    The first pass pays what a process pays once (module imports, first calls); on a bag
    of a few dozen frames that is a large share of its time, so the later passes give the
    rate a long bag is processed at.
    """
    from bendpath_ros.bags.process import ProcessOptions, process_bag
    saved = os.sched_getaffinity(0)
    _affinity(cpus)
    try:
        return [process_bag(bag_path, out, ProcessOptions(overwrite=True, jobs=int(jobs)))
                for _ in range(max(1, int(passes)))]
    finally:
        _affinity(saved)
