"""The ``auto`` method: per-frame, confidence-weighted fusion of the two papers' evidence.

Inputs are the results of the bending-path pipeline (seed 000: angle projections, Manhattan
floor and bending surfaces, slopes) and of the forest-road pipeline (seed 001: trunks,
contour and evidence lines, plus the colour cue).  The rule, per pixel of the path:

    w_f = c_forest,   w_b = bending_weight * max(c_bending, c_vp)   (0 below min_confidence)
    path  <=>  (w_f * [forest says path] + w_b * [bending says path]) / (w_f + w_b) >= 1/2

where c_vp is the confidence of the bending result's vanishing points: the bending
method's ``confidence`` is the confidence of its *slope* (Eq. 31-33), while its mask
rests on the Manhattan vanishing points and angle projections, so on a scene with a
clear Manhattan structure the mask deserves the vanishing-point confidence even when the
slope evidence is weak.  ``bending_weight`` (0.75) balances trails, where the bending
masks are poor, against plank paths, where they are good.

``bending_gate`` decides when the bending method runs at all.  The default, 1, runs it on
every frame: the slope G and the Table 3 motion come only from the bending method, and the
``advise`` node needs them on every frame.  A gate of 0.3 is the mask-only mode for users
who do not need the slope (bending then runs only where the forest confidence is below
0.3, a few per cent of trail frames, at a third of the cost).

The bending mask votes at full weight only where the bending method traced a board plane
(``details['board_planes']``: the path edges rebuilt from the ends of transverse boards,
which its floor and bending surfaces rest on); without one, and with the forest method
voting, its vote is multiplied by ``boardless_weight`` (default 0: it does not vote): on
trails the bending mask has no such support.  Where the forest method does not vote (no
road found, or below ``min_confidence``) the bending mask still decides alone, boards or
not (a Manhattan corridor, the bending paper's home ground) -- without boards only where
the Manhattan vanishing points it then rests on have at least ``boardless_min_vp`` of
their full support; otherwise nothing votes and the frame's mask has confidence 0.

So where the two agree the pixel is path, where they disagree the more confident method
wins, and with equal weights the union is kept.  A method whose confidence is below
``min_confidence`` does not vote, nor does a method that found no path pixel at all (its
confidence is then about other things -- a slope, side walls -- and must not veto the
other method's road); when neither votes the result has confidence 0 and the
forest mask (its best guess) is returned.  Pixels that only the bending method calls path
keep its label (1 floor or 2 bending surface); side and overhead labels come from the
forest result (it labels every pixel), otherwise from bending.  The slope, the motion and
the 3D surfaces come from the bending result, the only one that estimates them.

Where the bending result's path outline decided the slope, its far plane (the tracked path
above the width profile's break row, ``details['outline_surface']``, see
``core.path_outline``) is path in the fused mask wherever the bending mask is, whatever the
vote (``outline_far_plane``): the forest method's road often stops short of a slope ahead,
and the surface that carries the advice would otherwise lie outside the published path
(and be dropped by the agreement test below).

The surfaces of the result are those of both methods that agree with the fused mask
(:func:`agreeing_surfaces`, ``surface_min_agreement`` of the polygon: path under a floor,
bending or road surface, no path under a side wall or overhead): a method that lost the
vote no longer publishes surfaces the mask contradicts (the bending method's Manhattan
floor band or Eq. 32 quad beside a forest trail, a quad spanning a plank path and its
fence).  The slope and motion do not depend on it; the test runs on every fourth pixel.

Calibrated weights (``calibrated``, the default).  The two methods' raw confidences are
not comparable, so each method votes with the path IoU its masks reached at its
confidence: the forest road's rises with its confidence (``forest_iou`` at
``forest_iou_at``, interpolated), the bending mask's did not depend on its confidence
(``board_iou`` with board planes, ``boardless_iou`` without).  ``board_iou`` lies below
the forest's weight at ``min_confidence``: the forest road decides wherever it votes, the
board-plane mask where it does not, and the outline's far plane still joins the path.
``boardless_vs_weak_forest``: a road the forest found below ``min_confidence`` is kept
(confidence 0) instead of a boardless bending mask.  "No path here" from the forest
method (``details['no_path']``, :func:`~bendpath_ros.core.forest.understand.is_no_path`)
stands unless the bending method traced board planes.  The measurements behind all of
these choices are in ``docs/experiments.md`` ("Path masks (issue 19)", "Fusion weights",
"Moved from the code").

The confidence of the fused mask is the weighted mean confidence times the agreement of
the two masks where both vote, ``(w_f c_f + w_b c_b) / (w_f + w_b) * (0.5 + 0.5 IoU)``.
"""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from bendpath_ros.core.forest import ForestConfig, understand_forest
from bendpath_ros.core.lines import detect_segments
from bendpath_ros.core.methods import METHODS, takes_exclude, takes_segments
from bendpath_ros.core.types import PATH_LABELS, Label, SceneUnderstanding, Surface


@dataclass(frozen=True)
class FusionConfig:
    """Weights of the ``auto`` fusion rule."""

    bending_weight: float = field(default=0.75, metadata={
        'description': 'multiplier of the bending confidence in the vote', 'range': (0.0, 10.0)})
    min_confidence: float = field(default=0.15, metadata={
        'description': 'a method below this confidence does not vote', 'range': (0.0, 1.0)})
    boardless_weight: float = field(default=0.0, metadata={
        'description': 'multiplier of the bending vote when the bending method traced no board '
                       'plane (the path edges its mask rests on) and the forest method votes; '
                       '0 = it does not vote then', 'range': (0.0, 1.0)})
    calibrated: bool = field(default=True, metadata={
        'description': 'vote with calibrated weights (the path IoU a method reached at its '
                       'confidence: forest_iou, board_iou, boardless_iou) instead of '
                       'c_forest against bending_weight * max(c_bending, c_vp)'})
    forest_iou_at: tuple[float, ...] = field(
        default=(0.075, 0.225, 0.4, 0.6, 0.8, 0.95), metadata={
            'description': 'calibration of the forest confidence: the confidences at which '
                           'forest_iou was measured (increasing)'})
    forest_iou: tuple[float, ...] = field(
        default=(0.33, 0.57, 0.62, 0.79, 0.87, 0.89), metadata={
            'description': 'calibration of the forest confidence: the path IoU at each '
                           'forest_iou_at, interpolated linearly'})
    board_iou: float = field(default=0.32, metadata={
        'description': 'calibrated weight of a bending mask resting on board planes (its '
                       'path IoU did not depend on its confidence)', 'range': (0.0, 1.0)})
    boardless_iou: float = field(default=0.35, metadata={
        'description': 'calibrated weight of a bending mask without board planes (before '
                       'boardless_weight)', 'range': (0.0, 1.0)})
    boardless_min_vp: float = field(default=0.5, metadata={
        'description': 'a bending mask without board planes votes only when the confidence '
                       'of its Manhattan vanishing points (the structure it rests on) is at '
                       'least this; 0 = always', 'range': (0.0, 1.0)})
    boardless_vs_weak_forest: bool = field(default=True, metadata={
        'description': 'boardless_weight applies also where the forest method found a road '
                       'with a confidence below min_confidence (its road is then kept, with '
                       'confidence 0, rather than replaced by a boardless bending mask)'})
    bending_gate: float = field(default=1.0, metadata={
        'description': 'the bending method (the only source of the slope) runs only when '
                       'the forest confidence is below this; 1 = always (default), '
                       '0.3 = mask-only mode, about 3x faster',
        'range': (0.0, 1.0)})
    outline_far_plane: bool = field(default=True, metadata={
        'description': "the bending result's outline far plane (the tracked path whose width "
                       'profile decided the slope) is path in the auto mask wherever the '
                       'bending mask is, whatever the vote there'})
    share_lines: bool = field(default=False, metadata={
        'description': 'detect the line segments once, at the bending resolution (lines), '
                       'and give the forest method its view of them instead of its own '
                       'detection on the working image (one full-frame detection, a few ms '
                       'less; the forest loses the coarse-scale edges only its own '
                       'detection finds, docs/experiments.md "Speed, session 11")'})
    parallel_methods: bool = field(default=False, metadata={
        'description': 'run the forest method in a second thread while the bending method '
                       'runs in the calling one (when both run): the same results, a lower '
                       'latency where a second core is free (OpenCV and most numpy calls '
                       'release the GIL); off = one after the other'})
    surface_min_agreement: float = field(default=0.5, metadata={
        'description': 'a surface stays in the auto result when at least this fraction of its '
                       'polygon agrees with the fused mask (path pixels under a floor, bending '
                       'or road surface, no path under a side or overhead one); 0 keeps all',
        'range': (0.0, 1.0)})

    def __post_init__(self) -> None:
        at, iou = tuple(self.forest_iou_at), tuple(self.forest_iou)
        if len(at) != len(iou) or not at or np.any(np.diff(at) <= 0):
            raise ValueError(f'forest_iou_at must increase and match forest_iou in length, '
                             f'got {at} and {iou}')


PATH_KINDS = ('floor', 'bending', 'road')
AGREEMENT_STEP = 4
_PATH_LUT8 = np.zeros(256, np.uint8)
_PATH_LUT8[[int(v) for v in PATH_LABELS]] = 1


def _path8(mask: np.ndarray) -> np.ndarray:
    """Path pixels of a label mask as 0/1 uint8 (a table look-up, 0.25 ms at 640x480)."""
    return cv2.LUT(np.ascontiguousarray(mask, np.uint8), _PATH_LUT8)


def _set(mask: np.ndarray, where: np.ndarray, label: int) -> None:
    """``mask[where != 0] = label`` in place (OpenCV: numpy's boolean assignment is slower)."""
    cv2.copyTo(np.full(mask.shape, int(label), np.uint8), where, mask)


def surface_agreement(surface: Surface, path: np.ndarray, step: int = 1) -> float:
    """Fraction of ``surface``'s polygon that agrees with the path mask ``path`` (h, w) bool.

    Agreeing pixels are path pixels under a path surface (:data:`PATH_KINDS`) and non-path
    pixels under any other (side walls, overhead).  ``path`` may be the image's mask
    subsampled by ``step`` (``mask[::step, ::step]``; the polygon is in full-image pixels).
    The polygon is clipped to the image; one without area (under half a pixel) or without a
    pixel of ``path`` inside it agrees nowhere (0).
    """
    poly = np.asarray(surface.polygon, float)
    if poly.ndim != 2 or poly.shape[0] < 3 or not np.isfinite(poly).all():
        return 0.0
    if cv2.contourArea(poly.astype(np.float32)) < 0.5:
        return 0.0
    poly = poly / float(step)
    h, w = path.shape
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    x0, y0 = min(max(int(lo[0]), 0), w - 1), min(max(int(lo[1]), 0), h - 1)
    x1, y1 = min(max(int(hi[0]) + 1, 0), w - 1), min(max(int(hi[1]) + 1, 0), h - 1)
    inside = np.zeros((y1 - y0 + 1, x1 - x0 + 1), np.uint8)
    cv2.fillPoly(inside, [np.round(poly - (x0, y0)).astype(np.int32)], 1)
    area = cv2.countNonZero(inside)
    if area == 0:
        return 0.0
    frac = np.count_nonzero(path[y0:y1 + 1, x0:x1 + 1][inside.view(bool)]) / area
    return frac if surface.kind in PATH_KINDS else 1.0 - frac


def agreeing_surfaces(surfaces: tuple[Surface, ...], mask: np.ndarray, min_agreement: float
                      ) -> tuple[Surface, ...]:
    """Keep the surfaces whose polygon agrees with ``mask`` (labels) on ``min_agreement`` of it.

    The fused mask is the ``auto`` result's answer; a surface of a method that lost the
    vote there (the bending method's Manhattan floor band or Eq. 32 quad on a forest trail,
    the forest road where the plank path won) would otherwise be published beside a mask
    that contradicts it.  ``min_agreement`` 0 keeps every surface.
    """
    if min_agreement <= 0.0 or not surfaces:
        return tuple(surfaces)
    # on every AGREEMENT_STEP-th pixel: a fraction for a threshold, not an area measure
    path = _path8(mask[::AGREEMENT_STEP, ::AGREEMENT_STEP]).view(bool)
    return tuple(s for s in surfaces
                 if surface_agreement(s, path, AGREEMENT_STEP) >= min_agreement)


def fuse(forest: SceneUnderstanding | None, bending: SceneUnderstanding | None,
         config: FusionConfig | None = None) -> SceneUnderstanding:
    """Fuse a forest and a bending result of the same frame into the ``auto`` result.

    Parameters
    ----------
    forest, bending : SceneUnderstanding or None
        Results for the same image (equal ``image_shape``); at least one must be given.
    config : FusionConfig, optional

    Returns
    -------
    SceneUnderstanding
        ``method='auto'``; ``details['weights']`` holds ``(w_forest, w_bending)`` and
        ``details['agreement']`` the IoU of the two path masks (NaN when one is missing).

    Raises
    ------
    ValueError
        When both are None or their shapes differ.

    Examples
    --------
    >>> from bendpath_ros.core.types import SceneUnderstanding
    >>> a = np.zeros((2, 4), np.uint8); a[:, :2] = 1
    >>> b = np.zeros((2, 4), np.uint8); b[:, 1:3] = 2
    >>> f = SceneUnderstanding('forest', (2, 4), a, confidence=0.9)
    >>> g = SceneUnderstanding('bending', (2, 4), b, confidence=0.3)
    >>> fuse(f, g).mask[0].tolist()
    [1, 1, 0, 0]
    """
    cfg = config or FusionConfig()
    t0 = time.perf_counter()
    if forest is None and bending is None:
        raise ValueError('fuse needs at least one of forest and bending results')
    if forest is not None and bending is not None and tuple(forest.image_shape) != tuple(
            bending.image_shape):
        raise ValueError(f'fuse: image shapes differ, forest {forest.image_shape} vs '
                         f'bending {bending.image_shape}')
    wf = float(forest.confidence) if forest is not None else 0.0
    cb = 0.0
    if bending is not None:
        cb = float(bending.confidence)
        if bending.vanishing is not None:
            cb = max(cb, float(bending.vanishing.confidence))
    wb = cfg.bending_weight * cb
    base = forest if forest is not None else bending
    # Masks as 0/1 uint8 and OpenCV operations: numpy's boolean indexing cost ~4 ms per
    # 640x480 assignment on these machines, the whole fusion 8.4 ms; now 2.7 ms.
    # (cv2.bitwise_not of a 0/1 mask is 255/254: and-ed with a 0/1 mask it is its negation.)
    pf = _path8(forest.mask) if forest is not None else None
    pb = _path8(bending.mask) if bending is not None else None
    wf = wf if (pf is not None and wf >= cfg.min_confidence and cv2.countNonZero(pf)) else 0.0
    wb = wb if (pb is not None and cb >= cfg.min_confidence and cv2.countNonZero(pb)) else 0.0
    boards = bending is not None and bool(bending.details.get('board_planes'))
    if not boards and bending is not None and cfg.boardless_min_vp > 0.0 and (
            bending.vanishing is None
            or float(bending.vanishing.confidence) < cfg.boardless_min_vp):
        wb = 0.0
    if cfg.calibrated:
        # the weight of a method is the path IoU its masks reached at that confidence
        # (FusionConfig.forest_iou, board_iou, boardless_iou; measured: docs/experiments.md)
        wf = float(np.interp(wf, cfg.forest_iou_at, cfg.forest_iou)) if wf > 0.0 else 0.0
        wb = (cfg.board_iou if boards else cfg.boardless_iou) if wb > 0.0 else 0.0
    forest_road = pf is not None and forest.confidence > 0.0 and cv2.countNonZero(pf) > 0
    if (wf > 0.0 or (forest_road and cfg.boardless_vs_weak_forest)) and not boards:
        wb *= cfg.boardless_weight
    no_path = forest is not None and bool(forest.details.get('no_path')) and not boards
    if no_path:
        # the forest method's "no path here" (the ground itself was seeded) stands unless
        # the bending method traced the boards of a path
        wb = 0.0
    agreement = float('nan')
    if pf is not None and pb is not None:
        union = cv2.countNonZero(cv2.bitwise_or(pf, pb))
        agreement = float(cv2.countNonZero(cv2.bitwise_and(pf, pb)) / union) if union else 1.0
    if wf + wb <= 0.0:
        mask = base.mask.copy()
        confidence = 0.0
    else:
        # The vote w_f [forest] + w_b [bending] >= (w_f + w_b) / 2 (module docstring) is,
        # pixel by pixel: both say path -> path; one says path -> path when its weight is at
        # least the other's.  So the fused path is the heavier method's, the union on a tie.
        if wb <= 0.0 or (pf is not None and wf > wb):
            path = pf
        elif wf <= 0.0 or wb > wf:
            path = pb
        else:
            path = cv2.bitwise_or(pf, pb)
        mask = base.mask.copy()
        _set(mask, cv2.bitwise_and(_path8(mask), cv2.bitwise_not(path)), Label.UNCLASSIFIED)
        if pb is not None:
            only_b = cv2.bitwise_and(path, pb)
            if pf is not None:
                only_b = cv2.bitwise_and(only_b, cv2.bitwise_not(pf))
            cv2.copyTo(bending.mask, only_b, mask)
        if pf is not None:
            _set(mask, cv2.bitwise_and(path, pf), Label.PATH_FLOOR)
        far = bending.details.get('outline_surface') if bending is not None else None
        if far is not None and cfg.outline_far_plane and wb > 0:
            # the outline's far plane: a tracked path whose width profile decided the slope
            inside = np.zeros(mask.shape, np.uint8)
            cv2.fillPoly(inside, [np.round(far.polygon).astype(np.int32)], 1)
            _set(mask, cv2.bitwise_and(inside, pb), Label.BENDING_SURFACE)
        cf = float(forest.confidence) if forest is not None else 0.0
        confidence = (wf * cf + wb * cb) / (wf + wb)
        if wf > 0 and wb > 0:
            confidence *= 0.5 + 0.5 * agreement
    slope_src = bending if bending is not None else forest
    surfaces = tuple(forest.surfaces if forest is not None else ()) + tuple(
        bending.surfaces if bending is not None else ())
    surfaces = agreeing_surfaces(surfaces, mask, cfg.surface_min_agreement)
    timings = {}
    for r in (bending, forest):
        if r is not None:
            timings.update({f'{r.method}.{k}': v for k, v in r.timings_ms.items()})
    timings['fusion'] = (time.perf_counter() - t0) * 1000.0
    return SceneUnderstanding(
        method='auto', image_shape=tuple(base.image_shape), mask=mask, surfaces=surfaces,
        slope_rad=slope_src.slope_rad, motion=slope_src.motion,
        confidence=float(np.clip(confidence, 0.0, 1.0)), segments=base.segments,
        slope_confidence=slope_src.slope_confidence, slope_decision=slope_src.slope_decision,
        vanishing=(bending.vanishing if bending is not None else forest.vanishing),
        timings_ms=timings,
        details={'weights': (wf, wb), 'agreement': agreement, 'no_path': no_path,
                 'forest': forest.details if forest is not None else None,
                 'bending': bending.details if bending is not None else None})


def _configs(config) -> tuple[ForestConfig, FusionConfig]:
    """Forest and fusion configs carried by a pipeline config, or the defaults."""
    return (getattr(config, 'forest', None) or ForestConfig(),
            getattr(config, 'fusion', None) or FusionConfig())


def understand_forest_method(image: np.ndarray, config,
                             exclude: np.ndarray | None = None) -> SceneUnderstanding:
    """Run the ``'forest'`` method of :func:`bendpath_ros.core.pipeline.understand`.

    ``exclude``: (H, W) bool pixels never road nor seed (a static region of the stream).
    """
    return understand_forest(image, _configs(config)[0], exclude=exclude)


_POOL_LOCK = threading.Lock()
_POOL: tuple[int, ThreadPoolExecutor] | None = None


def _method_threads() -> ThreadPoolExecutor:
    """Return the process's thread pool for :attr:`FusionConfig.parallel_methods`.

    Made on first use and again in a forked child (a fork copies the pool object but not
    its threads, so the parent's would never run a job there).  Two threads, so two
    callers of :func:`understand_auto` in different threads do not wait for each other.
    """
    global _POOL
    with _POOL_LOCK:
        if _POOL is None or _POOL[0] != os.getpid():
            _POOL = (os.getpid(), ThreadPoolExecutor(2, thread_name_prefix='bendpath-forest'))
        return _POOL[1]


def slope_method(method: str, config) -> str:
    """Return the method that gives ``method``'s slope without the work only its mask needs.

    ``auto`` takes its slope, Table 3 motion and slope confidence from the bending method
    alone whenever that runs on every frame (``FusionConfig.bending_gate`` >= 1, the
    default; :func:`fuse` copies them from the bending result): the forest road, the vote
    and the outline's far plane shape only the mask and the surfaces.  A caller that
    publishes no mask -- a node nobody subscribes the mask of -- can run ``'bending'``
    instead and gets the same slope decision.  Every other method, and ``auto`` with a
    lower gate (whose bending run depends on the forest's confidence), is its own.

    >>> slope_method('auto', None), slope_method('forest', None)
    ('bending', 'forest')
    """
    if method != 'auto':
        return method
    return 'bending' if _configs(config)[1].bending_gate >= 1.0 else method


def understand_auto(image: np.ndarray, config,
                    exclude: np.ndarray | None = None) -> SceneUnderstanding:
    """Run the ``'auto'`` method: forest first, bending when needed, then :func:`fuse`.

    The forest pipeline runs first (it is the cheaper one on outdoor frames).  With
    ``FusionConfig.bending_gate`` below 1 and the forest confidence at or above it, the
    bending method cannot change the vote enough to matter for the mask and is skipped,
    which bounds the time of ``auto``; then ``slope_rad`` / ``motion`` are None.
    Otherwise (always with the default gate of 1) the bending method runs on the pipeline
    config and both are fused.  ``exclude`` (a static region of the stream) is kept out
    of the forest road and its seed and of the bending method's colour-seeded outline
    (:func:`~bendpath_ros.core.pipeline.understand` clears every path label there).
    With ``FusionConfig.parallel_methods`` (and the default gate) the forest method runs
    in a second thread while the bending method runs in the caller's: neither reads the
    other's result, so the outputs are those of the sequential run, and the frame takes
    about the longer of the two where a second core is free.

    Each method detects its own line segments at its own scale: the bending method on
    the frame (``config.lines``: its far, thin boards and rails need the resolution), the
    forest method on its small working image (its road edges and trunks are coarse-scale
    edges that the finer detection breaks into texture-sized pieces).  With
    ``FusionConfig.share_lines`` (and the default gate, so both run) the segments are
    detected once at the bending resolution and both read them: the forest method its
    view at its working resolution
    (:func:`~bendpath_ros.core.forest.understand.understand_forest`, ``segments=``), the
    bending method all of them; the detection's time is then ``timings_ms['lines']``.
    """
    fcfg, ucfg = _configs(config)
    segments = None
    line_cfg = getattr(config, 'lines', None)
    if (ucfg.share_lines and ucfg.bending_gate >= 1.0 and 'bending' in METHODS
            and line_cfg is not None and takes_segments(METHODS['bending'])):
        # Both methods run: the frame's segments are detected once, at the bending
        # method's resolution (its far, thin structures need it), and every stage of both
        # methods reads them (the forest method takes its view of them, filtered at its
        # working resolution).
        t0 = time.perf_counter()
        segments = detect_segments(image, line_cfg)
        lines_ms = (time.perf_counter() - t0) * 1000.0
    def run_bending_method() -> SceneUnderstanding:
        run = METHODS['bending']
        kwargs = {} if segments is None else {'segments': segments}
        if exclude is not None and takes_exclude(run):
            kwargs['exclude'] = exclude
        return run(image, config, **kwargs)

    bending = None
    if ucfg.parallel_methods and ucfg.bending_gate >= 1.0 and 'bending' in METHODS:
        # Both methods run whatever the forest finds: the forest method in a pool thread,
        # the bending method here; each reads only the image, so the results are those of
        # the sequential order.
        pending = _method_threads().submit(understand_forest, image, fcfg,
                                           segments=segments, exclude=exclude)
        try:
            bending = run_bending_method()
        finally:
            forest = pending.result()    # waits, also when the bending method raised
    else:
        forest = understand_forest(image, fcfg, segments=segments, exclude=exclude)
        run_bending = ucfg.bending_gate >= 1.0 or forest.confidence < ucfg.bending_gate
        if run_bending and 'bending' in METHODS:
            bending = run_bending_method()
    result = fuse(forest, bending, ucfg)
    if segments is None:
        return result
    return replace(result, timings_ms={'lines': lines_ms, **result.timings_ms})
