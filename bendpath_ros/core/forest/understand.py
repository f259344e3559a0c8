"""The forest-road pipeline: image in, :class:`SceneUnderstanding` out.

Stages (forest-road paper, Sec. 3, plus the training-free cues marked "beyond"):

1. segments (shared core, :func:`~bendpath_ros.core.lines.detect_segments`, Eq. 1);
2. P1: the road's vanishing point (beyond, :mod:`.road_vp`) or the Manhattan MVP of
   :func:`~bendpath_ros.core.vanishing.estimate_vanishing_points` (Eq. 2, the paper);
   the horizon is the row of P1 clamped to ``horizon_band``;
3. trunk texture projections and clusters (Eq. 3-6, :mod:`.trunks`);
4. contour layout lines Psi^1, Psi^2 (Eq. 7-11, :mod:`.contour`);
5. evidence lines (Eq. 12-15, :mod:`.evidence`);
6. road surfaces S^j and their union (Eq. 16, :mod:`.road`);
7. colour consistency (beyond, :mod:`.colour`): the road colour model is seeded in the
   least green box of the bottom seed rows and grown below the horizon; this colour road
   is the road.  With ``use_geometry`` it is also cut to the geometric corridor (the
   geometric road dilated by ``corridor_px``) when the geometry is confident; the ablation
   shows that this hard cut costs IoU on off-road data, so it is off by default.  Without
   colour (grey input, ``use_colour=False``) the geometric road is the road.  A colour
   road that is widest far from the camera (:func:`.colour.widest_row` below
   ``ColourConfig.reseed_widest``) grew from a seed that missed the near path -- a
   horizon voted too high, e.g. a frame whose bottom (a hood) is cut away, puts the seed
   band on the far scene -- so the model is seeded once more on the nearer
   ``reseed_rows`` and the road widest nearer the camera is kept (docs/experiments.md,
   "Hood cut on slope-dev (session 12)").

Confidence (0..1): with colour, the seed consistency times the agreement term
``min(1, IoU(colour road, geometric road) / full_agreement)`` times the contrast term
``min(1, contrast / full_contrast)`` (:class:`.colour.ColourRoad`) times the size term
``min(1, road share / min_road_fraction)`` -- the two papers' cues must agree on a road of
plausible size; on the development frames the agreement IoU is the cue that best predicts
the per-frame IoU (correlation 0.43).  Without colour it is the geometric confidence:
road-VP confidence times the mean of "a trunk cluster on each side" and "evidence lines
on each side" (``full_evidence`` per side count fully).

Everything runs on a copy downscaled to ``work_width`` pixels; the label mask is scaled
back with nearest-neighbour interpolation and polygons with the scale factor.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from bendpath_ros.core.appearance import features, geometric_seed
from bendpath_ros.core.forest.colour import (
    ColourConfig,
    ColourRoad,
    choose_seed,
    colour_road,
    seed_mask,
    visible_ground,
    widest_row,
)
from bendpath_ros.core.forest.contour import ContourConfig, contour_lines
from bendpath_ros.core.forest.evidence import EvidenceConfig, find_evidence
from bendpath_ros.core.forest.road import (
    HORIZONTAL_P2,
    RoadConfig,
    label_mask,
    rasterise,
    surface_polygons,
    wedge_polygon,
)
from bendpath_ros.core.forest.road_vp import RoadVPConfig, road_vanishing_point
from bendpath_ros.core.forest.trunks import TrunkConfig, find_trunk_pairs
from bendpath_ros.core.lines import LineConfig, detect_segments, filter_segments, prepare_bgr
from bendpath_ros.core.types import Label, SceneUnderstanding, Surface, VanishingPoints
from bendpath_ros.core.vanishing import VanishingConfig, estimate_vanishing_points


@dataclass(frozen=True)
class ForestConfig:
    """Configuration of the forest-road pipeline (aggregates the per-stage configs)."""

    work_width: int = field(default=256, metadata={
        'description': 'width of the downscaled working image (px)', 'range': (32, 4096)})
    smooth_upscale: bool = field(default=True, metadata={
        'description': 'scale the road outline up bilinearly instead of nearest-neighbour'})
    vp_source: str = field(default='road', metadata={
        'description': "P1: 'road' (texture vote, beyond the paper) or 'manhattan' (MVP)"})
    use_colour: bool = field(default=True, metadata={
        'description': 'grow the road by log-chromaticity consistency (beyond the paper)'})
    use_geometry: bool = field(default=False, metadata={
        'description': 'restrict the colour road to the geometric corridor when confident'})
    horizon_band: tuple[float, float] = field(default=(0.25, 0.5), metadata={
        'description': 'the horizon (row of P1) is clamped to this band of the height'})
    corridor_px: int = field(default=9, metadata={
        'description': 'dilation of the geometric road into the colour corridor (work px)',
        'range': (0, 255)})
    full_agreement: float = field(default=0.5, metadata={
        'description': 'IoU of the colour road and the geometric road (wedge and S^j) at '
                       'which the agreement term of the confidence reaches 1',
        'range': (1e-3, 1.0)})
    full_contrast: float = field(default=0.3, metadata={
        'description': 'colour contrast (ColourRoad.contrast) at which the contrast term of '
                       'the confidence reaches 1', 'range': (1e-3, 1.0)})
    min_road_fraction: float = field(default=0.05, metadata={
        'description': 'road share of the image below which the confidence falls '
                       'proportionally', 'range': (1e-4, 1.0)})
    full_evidence: int = field(default=3, metadata={
        'description': 'evidence lines per contour line at which the evidence term of the '
                       'geometric confidence reaches 1', 'range': (1, 1000)})
    min_geometry_confidence: float = field(default=0.3, metadata={
        'description': 'geometric road confidence needed to constrain the colour road',
        'range': (0.0, 1.0)})
    no_path: bool = field(default=False, metadata={
        'description': 'answer "no path here" (empty road, confidence 0) when the colour '
                       'road is vegetation-green, hardly less green than the ground beside '
                       'it and its colour does not stand out (see no_path_*); off: on '
                       'held-out sequences it flagged 9% of the trail frames (is_no_path)'})
    no_path_green: float = field(default=0.02, metadata={
        'description': 'no path: median greenness (excess_green) of the colour road above '
                       'this', 'range': (-1.0, 1.0)})
    no_path_green_gap: float = field(default=0.045, metadata={
        'description': 'no path: the ground beside the colour road (below the horizon) is '
                       'less than this much greener than the road', 'range': (-1.0, 1.0)})
    no_path_contrast: float = field(default=0.3, metadata={
        'description': 'no path: colour contrast (ColourRoad.contrast) below this',
        'range': (0.0, 1.0)})
    lines: LineConfig = field(default_factory=lambda: LineConfig(max_side=256), metadata={
        'description': 'segment detection (shared core)'})
    vanishing: VanishingConfig = field(default_factory=VanishingConfig, metadata={
        'description': 'Manhattan vanishing points (shared core), for vp_source=manhattan'})
    road_vp: RoadVPConfig = field(default_factory=RoadVPConfig, metadata={
        'description': 'road vanishing point vote'})
    trunks: TrunkConfig = field(default_factory=TrunkConfig, metadata={
        'description': 'trunk texture projections (Eq. 3-6)'})
    contour: ContourConfig = field(default_factory=ContourConfig, metadata={
        'description': 'contour layout lines (Eq. 7-11)'})
    evidence: EvidenceConfig = field(default_factory=EvidenceConfig, metadata={
        'description': 'evidence lines (Eq. 12-15)'})
    road: RoadConfig = field(default_factory=RoadConfig, metadata={
        'description': 'road surfaces (Eq. 16)'})
    colour: ColourConfig = field(default_factory=ColourConfig, metadata={
        'description': 'log-chromaticity road model'})

    def __post_init__(self) -> None:
        if self.vp_source not in ('road', 'manhattan'):
            raise ValueError(f"vp_source must be 'road' or 'manhattan', not {self.vp_source!r}")
        lo, hi = self.horizon_band
        if not 0.0 <= lo <= hi <= 1.0:
            raise ValueError(f'horizon_band must satisfy 0 <= lo <= hi <= 1, got '
                             f'{self.horizon_band}')


def _manhattan_p1(segments: np.ndarray, shape: tuple[int, int],
                  config: VanishingConfig) -> tuple[np.ndarray, float, VanishingPoints]:
    vps = estimate_vanishing_points(segments, shape, config)
    mvp = np.asarray(vps.mvp, float)
    if abs(mvp[2]) > 1e-9:
        p = mvp[:2] / mvp[2]
        if np.all(np.isfinite(p)):
            return p, float(vps.confidence), vps
    return np.array([shape[1] / 2.0, shape[0] / 2.0]), 0.0, vps


class _Clock:
    """Per-stage wall time in milliseconds, in stage order."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.ms[name] = (now - self._t) * 1000.0
        self._t = now


def _largest_contour(mask: np.ndarray) -> np.ndarray:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return np.zeros((0, 2))
    c = max(contours, key=cv2.contourArea)
    return c.reshape(-1, 2).astype(float)


def is_no_path(col: ColourRoad, allowed: np.ndarray, config: ForestConfig) -> bool:
    """Whether the colour road is the ground itself, not a path on it ("no path here").

    A meadow, a field of low plants or a view away from the track seeds the model on
    vegetation: the colour road is then green (``no_path_green``), the ground beside it
    below the horizon is hardly greener (``no_path_green_gap``; a bare trail is less green
    than its verges in 97% of the ycor-dev frames) and the model rejects little of that
    ground (``contrast < no_path_contrast``).  All three must hold.

    Off by default (``ForestConfig.no_path``): the rule did not hold on held-out
    sequences (greenness is not a camera-free cue for vegetation; docs/experiments.md,
    "Path masks (issue 19)", "No-path rule").
    """
    g = col.green
    if g is None or not col.mask.any():
        return False
    road_g = float(np.median(g[col.mask]))
    rest = allowed & ~col.mask
    rest_g = float(np.median(g[rest])) if rest.any() else road_g
    return (road_g > config.no_path_green and rest_g - road_g < config.no_path_green_gap
            and col.contrast < config.no_path_contrast)


def _reseed_nearer(small: np.ndarray, seed: np.ndarray, col: ColourRoad,
                   allowed: np.ndarray, horizon_y: float, feat, near_seed_of,
                   cfg: ColourConfig) -> tuple[np.ndarray, ColourRoad, float, bool]:
    """Seed the colour road again nearer the camera when it is widest far from it.

    A path seen from a camera on it is widest near the camera; a road widest above
    ``cfg.reseed_widest`` of the ground rows grew from a seed that missed the near path (a
    horizon voted too high puts the seed band on the far scene).  ``near_seed_of()`` gives
    the seed on ``cfg.reseed_rows``; the road that is widest nearer the camera is kept.
    The visible ground ends where the excluded region (a hood) takes most of a row.
    Return ``(seed, road, widest row share, reseeded)``.
    """
    ground = visible_ground(allowed)
    bottom = allowed.shape[0] if ground is None else ground[1]
    widest = widest_row(col.mask, horizon_y, bottom)
    if widest >= cfg.reseed_widest:
        return seed, col, widest, False
    near_seed = near_seed_of()
    near = colour_road(small, near_seed, allowed, cfg, feat)
    near_widest = widest_row(near.mask, horizon_y, bottom)
    if near_widest > widest:
        return near_seed, near, near_widest, True
    return seed, col, widest, False


def understand_forest(image: np.ndarray, config: ForestConfig | None = None,
                      segments: np.ndarray | None = None,
                      exclude: np.ndarray | None = None) -> SceneUnderstanding:
    """Understand a forest road in one image (forest-road paper, Sec. 3, + cues).

    Parameters
    ----------
    image : (H, W) grey or (H, W, 3) BGR array, uint8 or uint16
    config : ForestConfig, optional
    segments : (N, 4) float array, optional
        Segments already detected on this image (full-resolution pixels, e.g. by the
        bending method in ``auto``); detected with ``config.lines`` when None.
    exclude : (H, W) bool, optional
        Pixels that are never road nor seed, e.g. the static region of a stream
        (:class:`~bendpath_ros.core.appearance.StaticRegion`: a vehicle hood).  Segments
        whose middle lies in it or on its rim do not vote (its outline is no scene line).

    Returns
    -------
    SceneUnderstanding
        ``method='forest'``; ``mask`` (H, W) uint8 with 1 road, 3 / 4 sides, 5 overhead;
        one ``'road'`` surface (the outline of the largest road region, full-resolution
        pixels); ``confidence`` 0 when nothing supports a road.  ``details`` holds the
        intermediate results at work resolution (``scale`` maps them back):
        ``p1``, ``trunk_pairs``, ``contour``, ``evidence``, ``surfaces_sj``,
        ``geometric_road``, ``colour_road``, ``horizon_y``, ``geometry_confidence``,
        ``colour_confidence``, ``widest_row`` (:func:`.colour.widest_row` of the colour
        road; NaN without it) and ``reseeded`` (the colour road grew from the second,
        nearer seed).

    Raises
    ------
    ValueError
        When ``image`` is not an image array.
    """
    cfg = config or ForestConfig()
    clock = _Clock()
    tick = clock.lap

    bgr, has_colour = prepare_bgr(image)
    big_h, big_w = bgr.shape[:2]
    scale = min(1.0, cfg.work_width / big_w)
    w = max(8, int(round(big_w * scale)))
    h = max(8, int(round(big_h * scale)))
    sx, sy = big_w / w, big_h / h
    small = cv2.resize(bgr, (w, h), interpolation=cv2.INTER_AREA)
    tick('resize')

    if segments is None:
        # LSD on the working image (its time is then bounded by work_width), unless the
        # line config asks for more resolution than that.
        if cfg.lines.max_side > max(h, w):
            segments_full = detect_segments(bgr, cfg.lines)
            seg = segments_full / np.array([sx, sy, sx, sy])
        else:
            seg = detect_segments(small, cfg.lines)
            segments_full = seg * np.array([sx, sy, sx, sy])
        if not len(seg):
            seg, segments_full = np.zeros((0, 4)), np.zeros((0, 4))
    else:
        # A detection shared with the other stages of the frame (full resolution, e.g. the
        # bending method's in ``auto``; usually finer than the working image).  Mapped to
        # work pixels (pixel-centre convention, as detect_segments maps a resized image)
        # and filtered as a detection of the working image would be (``cfg.lines``:
        # min_length in work pixels, lambda_l, max_segments): the short segments that
        # only the finer detection resolves are texture at this scale.
        full = np.asarray(segments, float).reshape(-1, 4)
        full = full[np.all(np.isfinite(full), axis=1)]
        s = np.array([sx, sy, sx, sy])
        seg = filter_segments((full + 0.5) / s - 0.5, cfg.lines)
        segments_full = (seg + 0.5) * s - 0.5
    static = None
    if exclude is not None:
        static = cv2.resize(np.asarray(exclude, np.uint8), (w, h),
                            interpolation=cv2.INTER_NEAREST).astype(bool)
        if len(seg) and static.any():
            # the outline of a vehicle part is no line of the scene: segments whose middle
            # lies in the region or on its rim (3 work pixels) vote for nothing
            rim = cv2.dilate(static.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
            mid = np.round((seg[:, :2] + seg[:, 2:]) / 2.0).astype(int)
            mx, my = np.clip(mid[:, 0], 0, w - 1), np.clip(mid[:, 1], 0, h - 1)
            keep = ~rim[my, mx]
            seg, segments_full = seg[keep], segments_full[keep]
    tick('segments')

    vanishing = None
    if cfg.vp_source == 'road':
        rvp = road_vanishing_point(seg, (h, w), cfg.road_vp)
        p1, p1_conf = rvp.point, rvp.confidence
    else:
        p1, p1_conf, vanishing = _manhattan_p1(seg, (h, w), cfg.vanishing)
    lo, hi = cfg.horizon_band
    p1 = np.array([np.clip(p1[0], 0.0, w - 1.0), np.clip(p1[1], lo * h, hi * h)])
    horizon_y = float(p1[1])
    tick('vanishing')

    trunks = find_trunk_pairs(seg, float(p1[0]), float(w), cfg.trunks)
    contour = contour_lines(seg, trunks, p1, (h, w), cfg.contour)
    evidence = find_evidence(seg, contour, float(w), cfg.evidence)
    sj = surface_polygons(seg, evidence, contour, HORIZONTAL_P2, cfg.road)
    geo = rasterise(sj, (h, w))
    if cfg.road.fill_wedge:
        geo |= rasterise(wedge_polygon(contour)[None], (h, w))
    geo[:int(np.ceil(horizon_y))] = False
    tick('geometry')

    n_trunk_sides = int(contour.from_trunks.sum())
    n_evidence = np.array([np.sum(evidence.side == 1), np.sum(evidence.side == 2)])
    geo_conf = float(p1_conf * (0.5 * n_trunk_sides / 2.0 + 0.5 * np.mean(
        np.minimum(n_evidence / cfg.full_evidence, 1.0))))

    if static is not None:
        geo &= ~static
    seed = seed_mask((h, w), cfg.colour)
    col = None
    widest, reseeded = float('nan'), False
    if cfg.use_colour and has_colour:
        feat = features(small, cfg.colour)
        geometric = cfg.colour.seed_source == 'geometry'

        def wedge_seed(rows: tuple[float, float]) -> np.ndarray:
            return geometric_seed((h, w), wedge_polygon(contour), horizon_y, rows,
                                  cfg.colour.seed_core, static, feat.green,
                                  cfg.colour.seed_candidates, cfg.colour.centre_penalty,
                                  cfg.colour.seed_reach)

        if geometric:
            seed = wedge_seed(cfg.colour.seed_rows)
        else:
            seed = choose_seed(small, cfg.colour)
            if static is not None:
                seed &= ~static
        allowed = np.zeros((h, w), bool)
        allowed[int(np.ceil(horizon_y)):] = True
        if static is not None:
            allowed &= ~static
        col = colour_road(small, seed, allowed, cfg.colour, feat)
        if geometric and cfg.colour.reseed_widest > 0:
            seed, col, widest, reseeded = _reseed_nearer(
                small, seed, col, allowed, horizon_y, feat,
                lambda: wedge_seed(cfg.colour.reseed_rows), cfg.colour)
    tick('colour')

    no_path = bool(cfg.no_path and col is not None and col.mask.any()
                   and is_no_path(col, allowed, cfg))
    if no_path:
        road = np.zeros((h, w), bool)
        agreement = float('nan')
        confidence = 0.0
    elif col is not None and col.confidence > 0 and col.mask.any():
        road = col.mask
        if cfg.use_geometry and geo_conf >= cfg.min_geometry_confidence and geo.any():
            k = 2 * int(cfg.corridor_px) + 1
            corridor = cv2.dilate(geo.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
            road = road & corridor
        union = np.logical_or(col.mask, geo).sum()
        agreement = float(np.logical_and(col.mask, geo).sum() / union) if union else 0.0
        confidence = float(col.confidence * min(1.0, agreement / cfg.full_agreement)
                           * min(1.0, col.contrast / cfg.full_contrast)
                           * min(1.0, float(road.mean()) / cfg.min_road_fraction))
    else:
        road = geo
        agreement = float('nan')
        confidence = geo_conf if road.any() else 0.0

    labels = label_mask(road, contour)
    mask = cv2.resize(labels, (big_w, big_h), interpolation=cv2.INTER_NEAREST)
    if cfg.smooth_upscale and (big_w, big_h) != (w, h):
        # The road outline is scaled up bilinearly (smooth, sub-cell edges); the thin strip
        # it gives up stays unclassified.
        smooth = cv2.resize(road.astype(np.float32), (big_w, big_h),
                            interpolation=cv2.INTER_LINEAR) >= 0.5
        mask[smooth] = Label.PATH_FLOOR
        mask[~smooth & (mask == Label.PATH_FLOOR)] = Label.UNCLASSIFIED
    outline = _largest_contour(road) * np.array([sx, sy])
    surfaces = ()
    if len(outline) >= 3:
        surfaces = (Surface(kind='road', label=Label.PATH_FLOOR, polygon=outline,
                            support=float(road.sum() * sx * sy), confidence=confidence),)
    tick('labels')
    details = {
        'scale': (sx, sy), 'work_shape': (h, w), 'p1': p1, 'p1_confidence': p1_conf,
        'horizon_y': horizon_y, 'trunk_pairs': trunks, 'contour': contour,
        'evidence': evidence, 'surfaces_sj': sj, 'geometric_road': geo,
        'colour_road': None if col is None else col.mask,
        'geometry_confidence': geo_conf,
        'colour_confidence': 0.0 if col is None else col.confidence,
        'colour_contrast': 0.0 if col is None else col.contrast,
        'road_fraction': float(road.mean()), 'agreement': agreement,
        'no_path': no_path, 'widest_row': widest, 'reseeded': reseeded,
    }
    return SceneUnderstanding(method='forest', image_shape=(big_h, big_w), mask=mask,
                              surfaces=surfaces, confidence=confidence,
                              segments=segments_full, vanishing=vanishing,
                              timings_ms=clock.ms, details=details)
