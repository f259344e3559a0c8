"""One perception stream: pipeline configuration plus the temporal state between frames.

The live ``perceive`` node and offline ``bendpath bag process`` both feed frames through a
:class:`PerceptionSession`, so they produce the same numbers from the same images and
stamps.  The per-frame work is :func:`bendpath_ros.core.pipeline.understand`; the session
adds what needs time:

- **slope smoothing**: the published slope is an exponential moving average of the
  per-frame dominant slope G (Eq. 33) with time constant ``smoothing_tau`` seconds,
  ``alpha = 1 - exp(-dt / tau)`` so that the result does not depend on the frame rate
  (``tau = 0`` turns it off).  Only frames with a finite slope and a confidence of at
  least ``min_confidence`` update it; a gap longer than ``hold_time`` restarts it.
- **hold**: a frame without slope evidence publishes the last smoothed slope for at
  most ``hold_time`` seconds, its confidence fading linearly to 0 over that time; after
  that the slope is NaN with confidence 0, which the advisor treats as "perception
  failed" (brake to a safe speed).  One bad frame therefore does not brake the robot.

- **mask smoothing** (off by default, ``mask_smoothing_tau`` > 0 turns it on; beyond the
  papers): the path indicator of the label mask (labels 1 and 2) is an exponential moving
  average over the frames, the newest frame weighted ``(1 - exp(-dt / tau))`` times its
  confidence (:class:`~bendpath_ros.core.forest.temporal.RoadSmoother`'s update with a
  frame-rate-free weight); pixels at or above 0.5 are path.  The published mask then
  takes the smoothed path: pixels that turn path become label 1, pixels that stop being
  path label 0; the surfaces (polygons, slopes) stay those of the frame.  A gap longer
  than ``hold_time`` or a change of the image size restarts it.  It stays off by
  default: it helps on generated drives (``python -m bendpath_ros.evaluation.
  mask_smoothing``), no real sequence with ground truth is at hand, and a moving average
  lags behind a scene that changes fast; 0.15 s is the value to try with ``auto`` and
  ``forest`` (figures in ``docs/experiments.md``, "Moved from the code").

- **motion persistence** (off by default, ``persist_frames`` >= 2 turns it on; beyond the
  papers): a slope ahead stays in view over consecutive frames, a false one flickers.  A
  frame whose Table 3 motion (the pipeline's dead band) differs from the published one
  is not averaged in at once: it counts as a frame without evidence (the hold above: the
  published slope is kept, its confidence fading) until ``persist_frames`` consecutive
  frames with evidence agree on the new motion; the moving average then restarts from
  those frames, so the published motion changes at once and is not dragged through the
  dead band by the old one.  Frames without evidence in between neither break nor extend
  the run; a frame with a third motion starts a new run; a gap longer than
  ``hold_time`` forgets it.  Every change needs the run, leaving maintain as well as
  returning to it: most false alarms of the moving average alone are the old slope
  trailing after the slope ahead is gone.  The confidences are the per-frame calibrated
  probabilities, averaged over frames of one motion only.  It costs ``persist_frames -
  1`` frames at every change and removes the single-frame false slopes and the old slope
  trailing behind a change; it stays off by default because it does not pay on real
  images as well as on generated ones (``python -m bendpath_ros.evaluation.slope_stream``;
  the figures are in ``docs/experiments.md``, "Slope over a stream").

- **static region** (on by default, ``static_region``): a part of the vehicle in view (a
  hood, a bumper) stays the same while the scene moves.  Every frame updates a
  :class:`~bendpath_ros.core.appearance.StaticRegion` (the static pixels connected to the
  bottom row, after ``min_frames`` moving frames); while it holds pixels they go to
  :func:`~bendpath_ros.core.pipeline.understand` as ``exclude``: the forest road's colour
  seed and road and the slope's colour-seeded path outline leave them out, and no
  method's mask calls them path.  A single image,
  the first frames of a stream and a stream without such a part run exactly as before.
  It restarts with the session, after a gap of more than ``static_max_gap`` seconds,
  on a new image size and at a cut (the static region itself changes: another camera
  or mount).

Stamps go backwards when a bag loops: the state is then reset, the pending run with it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from bendpath_ros.core.appearance import StaticRegion
from bendpath_ros.core.slope import motion_for_slope
from bendpath_ros.core.types import MOTION_MAINTAIN, PATH_LABELS, Label, SceneUnderstanding


def _meta(description: str, lo: float | None = None, hi: float | None = None) -> dict:
    out: dict = {'description': description}
    if lo is not None:
        out['range'] = (lo, hi)
    return out


@dataclass(frozen=True)
class SessionConfig:
    """Temporal parameters of a :class:`PerceptionSession`."""

    method: str = field(default='auto', metadata=_meta(
        "pipeline method: 'bending', 'forest' or 'auto'"))
    smoothing_tau: float = field(default=0.15, metadata=_meta(
        'time constant of the slope moving average, s (0 = no smoothing)', 0.0, 10.0))
    hold_time: float = field(default=0.5, metadata=_meta(
        'keep the last slope this long when a frame has no evidence, s', 0.0, 10.0))
    min_confidence: float = field(default=0.2, metadata=_meta(
        'frames with a lower slope confidence do not update the smoothed slope', 0.0, 1.0))
    mask_smoothing_tau: float = field(default=0.0, metadata=_meta(
        'time constant of the moving average of the path mask, s (0 = off: every frame '
        'publishes its own mask)', 0.0, 10.0))
    persist_frames: int = field(default=0, metadata=_meta(
        'a change of the published Table 3 motion needs this many consecutive frames with '
        'evidence for the new motion; the moving average then restarts from them (0 or 1 = '
        'off: every frame is averaged in at once)', 0, 20))
    static_region: bool = field(default=True, metadata=_meta(
        'detect a static bottom region (a vehicle hood) over the stream and keep it out of '
        'the path and the colour seed'))
    static_max_gap: float = field(default=5.0, metadata=_meta(
        'a gap between frames longer than this restarts the static region, s', 0.0, 3600.0))

    def __post_init__(self) -> None:
        if self.method not in ('bending', 'forest', 'auto'):
            raise ValueError(f"method={self.method!r} is not 'bending', 'forest' or 'auto'")
        if not isinstance(self.static_region, bool):
            raise ValueError(f'static_region={self.static_region!r} is not a bool')
        for name in ('smoothing_tau', 'hold_time', 'min_confidence', 'mask_smoothing_tau',
                     'persist_frames', 'static_max_gap'):
            value = getattr(self, name)
            lo, hi = self.__dataclass_fields__[name].metadata['range']
            if not isinstance(value, (int, float)) or isinstance(value, bool) \
                    or not lo <= value <= hi:
                raise ValueError(f'{name}={value!r} is outside [{lo}, {hi}]')
        if not isinstance(self.persist_frames, int):
            raise ValueError(f'persist_frames={self.persist_frames!r} is not an integer')


@dataclass(frozen=True)
class FrameResult:
    """The session's output for one frame.

    Attributes
    ----------
    stamp : float
        Frame time, s (the input stamp).
    scene : SceneUnderstanding
        The pipeline's per-frame result (mask, surfaces, raw slope ...).
    slope_rad : float
        Smoothed (or held) dominant slope G, rad, positive uphill; NaN = no evidence.
    confidence : float
        0..1 confidence of ``slope_rad``.
    processing_ms : float
        Wall time of the pipeline call, ms.
    """

    stamp: float
    scene: SceneUnderstanding
    slope_rad: float
    confidence: float
    processing_ms: float


def _finite(confidence: float | None) -> float:
    """Return a confidence as a float; None or NaN count as 0 (no evidence)."""
    return float(confidence) if confidence is not None and math.isfinite(confidence) else 0.0


def _default_understand() -> Callable:
    from bendpath_ros.core.pipeline import understand
    return understand


class PerceptionSession:
    """Turn a stream of ``(image, stamp)`` into :class:`FrameResult` s.

    Parameters
    ----------
    pipeline_config : PipelineConfig or None
        Passed to ``understand`` unchanged (None = the pipeline's defaults).
    config : SessionConfig
    understand : callable, optional
        ``understand(image, method=..., config=...) -> SceneUnderstanding``; defaults to
        :func:`bendpath_ros.core.pipeline.understand`.  It is also given ``exclude=`` (the
        static region) on frames where one was found.
    """

    def __init__(self, pipeline_config=None, config: SessionConfig | None = None,
                 understand: Callable | None = None) -> None:
        self.pipeline_config = pipeline_config
        self.config = config or SessionConfig()
        self._understand = understand or _default_understand()
        self.static = StaticRegion()
        self._static_t: float | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the temporal state (slope, mask, pending motion, stamps, static region)."""
        self.static.reset()
        self._static_t = None
        self._road: np.ndarray | None = None
        self._road_t: float | None = None
        self._slope = math.nan
        self._confidence = 0.0
        self._last_valid_t: float | None = None
        self._last_t: float | None = None
        self._pending: list[tuple[float, float, float]] = []

    def forget_mask(self) -> None:
        """Forget the smoothed mask: the next frame's mask starts it again.

        For a caller whose frames' masks stop being comparable (a change of method).
        """
        self._road = None
        self._road_t = None

    def process(self, image: np.ndarray, stamp: float, method: str | None = None
                ) -> FrameResult:
        """Run the pipeline on one frame and update the temporal state.

        Parameters
        ----------
        image : (H, W) or (H, W, 3) uint8 / uint16 array
            Grey or BGR, as :func:`~bendpath_ros.core.pipeline.understand` takes.
        stamp : float
            Frame time, s.
        method : str, optional
            The method of this frame instead of ``config.method`` (the ``perceive`` node
            runs :func:`~bendpath_ros.core.fusion.slope_method` while nobody subscribes
            its mask).
        """
        if not math.isfinite(stamp):
            raise ValueError(f'stamp must be finite, got {stamp}')
        start = time.perf_counter()
        exclude = self.static_mask(image, stamp)
        kwargs = {} if exclude is None else {'exclude': exclude}
        scene = self._understand(image, method=method or self.config.method,
                                 config=self.pipeline_config, **kwargs)
        return self.finish(stamp, scene, (time.perf_counter() - start) * 1e3)

    def finish(self, stamp: float, scene: SceneUnderstanding,
               processing_ms: float = 0.0) -> FrameResult:
        """Fold a frame's pipeline result into the temporal state; return its FrameResult.

        The part of :meth:`process` after the pipeline call (mask smoothing, slope
        smoothing, hold, persistence), for a caller that ran the pipeline itself, as
        ``bendpath bag process --jobs`` does in worker processes: :meth:`static_mask` of
        the frame first, in stream order, then ``understand(image, method=config.method,
        config=pipeline_config, exclude=...)`` anywhere, then this, again in stream
        order.  The same frames give the same results as :meth:`process` as long as no
        stamp goes backwards between a frame's :meth:`static_mask` and its
        :meth:`finish` (a backwards stamp resets the whole state here, the static
        region with it).
        """
        if self.config.mask_smoothing_tau > 0:
            scene = replace(scene, mask=self.smooth_mask(stamp, scene.mask, scene.confidence))
        slope, confidence = self.update(stamp, scene.slope_rad, scene.slope_confidence)
        return FrameResult(stamp, scene, slope, confidence, processing_ms)

    def static_mask(self, image: np.ndarray, stamp: float) -> np.ndarray | None:
        """Fold one frame into the static region; return it, or None while it is empty.

        See the module docstring (static region).  None with ``static_region`` off.
        """
        if not self.config.static_region:
            return None
        last = self._static_t
        if last is not None and not 0.0 <= stamp - last <= self.config.static_max_gap:
            self.static.reset()
        self._static_t = stamp
        from bendpath_ros.core.pipeline import validate_image  # as _default_understand
        try:
            img = validate_image(image)
        except ValueError:
            return None                                 # the pipeline reports the error
        if img.shape[0] < 1 or img.shape[1] < 1:
            return None
        mask = self.static.update(img)
        return mask if mask.any() else None

    def smooth_mask(self, stamp: float, mask: np.ndarray, confidence: float) -> np.ndarray:
        """Fold one label mask into the smoothed path; return the mask to publish.

        See the module docstring (mask smoothing).  The first frame, a gap longer than
        ``hold_time``, a stamp going backwards or a new image size start from the frame.
        """
        cfg = self.config
        road = np.isin(mask, PATH_LABELS)
        fresh = (self._road is None or self._road.shape != road.shape or self._road_t is None
                 or not 0.0 <= stamp - self._road_t <= cfg.hold_time)
        conf = _finite(confidence)
        if fresh:
            self._road = road.astype(np.float32)
        else:
            weight = (1.0 - math.exp(-(stamp - self._road_t) / cfg.mask_smoothing_tau)) \
                * min(max(conf, 0.0), 1.0)
            self._road += np.float32(weight) * (road - self._road)
        self._road_t = stamp
        smooth = self._road >= 0.5
        out = mask.copy()
        out[smooth & ~road] = Label.PATH_FLOOR
        out[~smooth & road] = Label.UNCLASSIFIED
        return out

    def update(self, stamp: float, slope: float | None,
               confidence: float) -> tuple[float, float]:
        """Fold one per-frame slope into the smoothed slope; return ``(slope, confidence)``.

        This is the temporal part of :meth:`process`, usable on its own.
        """
        cfg = self.config
        if self._last_t is not None and stamp < self._last_t:
            self.reset()
        self._last_t = stamp
        value = math.nan if slope is None else float(slope)
        conf = _finite(confidence)
        if math.isfinite(value) and conf >= cfg.min_confidence:
            accepted = self._persist(stamp, value, conf)
            for frame in accepted:
                self._fold(*frame)
            if accepted:
                return self._slope, self._confidence
        if self._last_valid_t is None:
            return math.nan, 0.0
        age = stamp - self._last_valid_t
        if age > cfg.hold_time or not math.isfinite(self._slope):
            return math.nan, 0.0
        fade = 1.0 - age / cfg.hold_time if cfg.hold_time > 0 else 0.0
        return self._slope, self._confidence * fade

    def _fold(self, stamp: float, value: float, conf: float) -> None:
        """Fold one frame with evidence into the moving average of slope and confidence."""
        cfg = self.config
        fresh = self._last_valid_t is None or \
            stamp - self._last_valid_t > cfg.hold_time or not math.isfinite(self._slope)
        if fresh or cfg.smoothing_tau == 0:
            self._slope, self._confidence = value, conf
        else:
            alpha = 1.0 - math.exp(-(stamp - self._last_valid_t) / cfg.smoothing_tau)
            self._slope += alpha * (value - self._slope)
            self._confidence += alpha * (conf - self._confidence)
        self._last_valid_t = stamp

    def _persist(self, stamp: float, value: float,
                 conf: float) -> list[tuple[float, float, float]]:
        """Return the frames to fold now: this one, none (a change pending) or a streak.

        See the module docstring (motion persistence).  A frame whose Table 3 motion is the
        published one passes; another motion waits until ``persist_frames`` consecutive
        frames with evidence agree on it, then the average restarts from them.
        """
        cfg = self.config
        if cfg.persist_frames <= 1:
            return [(stamp, value, conf)]
        live = self._last_valid_t is not None and math.isfinite(self._slope) \
            and stamp - self._last_valid_t <= cfg.hold_time
        published = self._motion(self._slope) if live else MOTION_MAINTAIN
        motion = self._motion(value)
        if motion == published:
            self._pending = []
            return [(stamp, value, conf)]
        if self._pending and (self._motion(self._pending[-1][1]) != motion
                              or stamp - self._pending[-1][0] > cfg.hold_time):
            self._pending = []
        self._pending.append((stamp, value, conf))
        if len(self._pending) < cfg.persist_frames:
            return []
        frames, self._pending = self._pending, []
        self._last_valid_t = None
        return frames

    def _motion(self, slope: float) -> str:
        """Table 3 motion of a slope with the pipeline's dead band (the frames' own)."""
        slope_config = getattr(self.pipeline_config, 'slope', None)
        if slope_config is None:
            return motion_for_slope(slope)
        return motion_for_slope(slope, slope_config.dead_band_rad)
