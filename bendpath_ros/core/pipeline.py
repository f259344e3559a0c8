"""Entry point of the core: one image in, one :class:`SceneUnderstanding` out.

``understand(image, method, config)`` runs the stages of the bending-path paper (000):
line segments (Eq. 1), layout vanishing points (Eq. 2), angle projections (Eq. 3-8),
bending clusters (Table 1), sub-clusters (Table 2), sub-cluster-pairs (Eq. 16-24),
combinations (Eq. 25-30), Manhattan surfaces, sloping gradient (Eq. 31-33, Table 3) and
the 3D reconstruction (Eq. 34-53), then paints the label mask of ``design.md``.

Beyond the paper (documented where they are made): the floor is bounded by the path edges
that the ends of the transverse boards trace (T-junctions of boards and edges are no
angle projections), a farther board plane becomes a bending surface, side walls are the
wedges from the MVP between the floor edge and the outermost rail, and without any floor
evidence the floor wedge comes from the receding MVP segments below the MVP.

Methods are looked up in :data:`~bendpath_ros.core.methods.METHODS` (``name ->
callable(image, config)``, a registry of its own, so ``core.fusion`` needs no import of this
module); this module registers ``'bending'``, ``'forest'`` and ``'auto'``.  Until an
``'auto'`` method is registered, ``'auto'`` runs ``'bending'``.

No image can make :func:`understand` raise or run unbounded: the segment detector
downsizes to ``LineConfig.max_side`` and every later stage is capped; empty, tiny,
constant and noise images give a result with low confidence.  Only a non-image argument
(wrong number of dimensions or channels) or an unknown method is a ``ValueError``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from bendpath_ros.core.angle_projections import (
    AngleProjectionConfig,
    assign_lvp,
    find_angle_projections,
)
from bendpath_ros.core.bending import _geom as g
from bendpath_ros.core.bending.clusters import ClusterConfig, classify_bending
from bendpath_ros.core.bending.manhattan import (
    KIND_LABEL,
    ManhattanConfig,
    clip_polygon,
    manhattan_surfaces,
    paint,
    ray_polygon,
)
from bendpath_ros.core.bending.pairs import PairConfig, build_pairs
from bendpath_ros.core.bending.subclusters import SubClusterConfig, assign_subclusters
from bendpath_ros.core.bending.surfaces import SurfaceConfig, combine
from bendpath_ros.core.exposure import ExposureConfig, normalise_exposure
from bendpath_ros.core.fence_posts import (
    PostConfig,
    PostSlope,
    detect_posts,
    post_height_slope,
    posts_say_level,
)
from bendpath_ros.core.forest import ForestConfig
from bendpath_ros.core.fusion import FusionConfig, understand_auto, understand_forest_method
from bendpath_ros.core.lines import LineConfig, detect_segments
from bendpath_ros.core.methods import METHODS, register_method, takes_exclude
from bendpath_ros.core.path_outline import (
    OutlineConfig,
    OutlineSlope,
    far_section_polygon,
    is_monochrome,
    outline_decides,
    outline_slope,
    seeded_outline,
)
from bendpath_ros.core.reconstruction import (
    ReconstructionInput,
    bending_quads,
    manhattan_quad,
    tilt_quad,
)
from bendpath_ros.core.roll import (
    RollConfig,
    level_rotation,
    map_back,
    roll_to_correct,
    rotate_image,
    rotate_segments,
)
from bendpath_ros.core.skyline import SkylineConfig, SkylineSlope, skyline_slope
from bendpath_ros.core.slope import (
    EdgePlane,
    SlopeCandidates,
    SlopeConfig,
    board_edge_planes,
    board_width_slope,
    consensus,
    dominant_slope,
    far_band_segments,
    focal_length,
    path_above_horizon,
    prior_focal,
    refine_mvp,
    sloped_vp_candidates,
    surface_slopes,
)
from bendpath_ros.core.slope_cues.arbitrate import DecisionConfig, arbitrate, choose_verdict
from bendpath_ros.core.slope_cues.verdict import (
    SlopeVerdict,
    board_width_verdict,
    level_without_rise,
    outline_verdict,
    post_verdict,
    skyline_verdict,
    vanishing_verdict,
)
from bendpath_ros.core.types import (
    PATH_LABELS,
    Label,
    SceneUnderstanding,
    Surface,
    VanishingPoints,
)
from bendpath_ros.core.vanishing import (
    VanishingConfig,
    default_vanishing_points,
    estimate_vanishing_points,
)
from bendpath_ros.core.working_size import WorkingSizeConfig, to_camera, to_working, working_scale

__all__ = ['PipelineConfig', 'BendingConfig', 'understand', 'register_method', 'METHODS',
           'validate_image']


@dataclass(frozen=True)
class BendingConfig:
    """Pipeline-level choices of the bending method."""

    max_surfaces: int = field(default=12, metadata={
        'description': 'bending surfaces reported (best supported first)',
        'range': (0, 1000)})
    keep_single_pairs: bool = field(default=True, metadata={
        'description': 'also report sub-cluster-pairs that are in no combination C^{i,j} '
                       '(lower confidence); False = only combinations, as the paper does'})
    single_pair_confidence: float = field(default=0.3, metadata={
        'description': 'confidence factor of a surface that is in no combination',
        'range': (0.0, 1.0)})
    receding_floor_fallback: bool = field(default=True, metadata={
        'description': 'without board planes or MVP-VP2 floor corners, take the floor wedge '
                       'from the end points of MVP segments below the MVP (the receding '
                       'floor edges of Manhattan floor projections whose VP2 line is missing)'})
    overlap_iou: float = field(default=0.5, metadata={
        'description': 'a surface whose bounding box overlaps a better one by more than '
                       'this IoU is dropped',
        'range': (0.0, 1.0)})


@dataclass(frozen=True)
class PipelineConfig:
    """All stage configurations of the bending pipeline (frozen, nested).

    Each nested dataclass carries ``metadata={'description', 'range'}`` on its fields, so
    ROS parameters can be declared from it (``lines.max_segments`` etc.).

    ``lines`` defaults to a finer working resolution than :class:`LineConfig` itself
    (``max_side=640``, ``lsd_scale=0.8`` instead of 256 / 0.4): the bending stages live on
    far, thin structures (boards and edges of a sloped section, fence rails beyond a
    crest), which the coarser default loses (docs/experiments.md, "Moved from the code").
    """

    lines: LineConfig = field(default_factory=lambda: LineConfig(max_side=640, lsd_scale=0.8),
                              metadata={'description': 'line segment detection (Eq. 1)'})
    vanishing: VanishingConfig = field(default_factory=VanishingConfig, metadata={
        'description': 'layout vanishing points (Eq. 2)'})
    angles: AngleProjectionConfig = field(default_factory=AngleProjectionConfig, metadata={
        'description': 'angle projections (Eq. 3-8)'})
    clusters: ClusterConfig = field(default_factory=ClusterConfig, metadata={
        'description': 'bending clusters (Eq. 9-11, Table 1)'})
    subclusters: SubClusterConfig = field(default_factory=SubClusterConfig, metadata={
        'description': 'sub-clusters (Eq. 14-15, Table 2)'})
    pairs: PairConfig = field(default_factory=PairConfig, metadata={
        'description': 'sub-cluster-pairs (Eq. 16-24)'})
    surfaces: SurfaceConfig = field(default_factory=SurfaceConfig, metadata={
        'description': 'combinations of bending surfaces (Eq. 25-30)'})
    manhattan: ManhattanConfig = field(default_factory=ManhattanConfig, metadata={
        'description': 'Manhattan floor / side / overhead surfaces'})
    slope: SlopeConfig = field(default_factory=SlopeConfig, metadata={
        'description': 'sloping gradient and Table 3 motion (Eq. 31-33)'})
    outline: OutlineConfig = field(default_factory=OutlineConfig, metadata={
        'description': 'slope from the path outline (width profile; beyond the paper)'})
    posts: PostConfig = field(default_factory=PostConfig, metadata={
        'description': 'slope from the heights of fence posts (beyond the paper)'})
    skyline: SkylineConfig = field(default_factory=SkylineConfig, metadata={
        'description': 'slope from the terrain skyline against the near horizon (beyond the '
                       'paper)'})
    decision: DecisionConfig = field(default_factory=DecisionConfig, metadata={
        'description': 'the slope decision over all cues (core.slope_cues)'})
    bending: BendingConfig = field(default_factory=BendingConfig, metadata={
        'description': 'bending method choices'})
    exposure: ExposureConfig = field(default_factory=ExposureConfig, metadata={
        'description': 'an under-exposed frame brought to a normal exposure before every '
                       'method (beyond the papers)'})
    working_size: WorkingSizeConfig = field(default_factory=WorkingSizeConfig, metadata={
        'description': 'a soft frame processed at the resolution its detail has (beyond the '
                       'papers)'})
    forest: ForestConfig = field(default_factory=ForestConfig, metadata={
        'description': 'forest road method (seed 001: trunks, contour and evidence lines)'})
    roll: RollConfig = field(default_factory=RollConfig, metadata={
        'description': 'bending method: level a rolled frame (core/roll.py)'})
    fusion: FusionConfig = field(default_factory=FusionConfig, metadata={
        'description': 'auto method: confidence-weighted fusion of bending and forest'})


def validate_image(image) -> np.ndarray:
    """Return ``image`` as an ndarray of an image shape or raise ``ValueError``.

    Accepted: ``(H, W)``, ``(H, W, 1)``, ``(H, W, 3)`` BGR and ``(H, W, 4)`` BGRA arrays of
    any numeric dtype and any size, including empty ones.
    """
    if image is None:
        raise ValueError('image is None')
    img = np.asarray(image)
    if img.dtype == object or not (np.issubdtype(img.dtype, np.number)
                                   or img.dtype == np.bool_):
        raise ValueError(f'image must be a numeric array, got dtype {img.dtype}')
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3, 4)):
        raise ValueError(f'expected an HxW, HxWx1, HxWx3 or HxWx4 image, got shape '
                         f'{img.shape}')
    return img


def understand(image: np.ndarray, method: str = 'auto',
               config: PipelineConfig | None = None,
               exclude: np.ndarray | None = None) -> SceneUnderstanding:
    """Understand one frame: label mask, surfaces, dominant slope and Table 3 motion.

    Parameters
    ----------
    image : (H, W) grey or (H, W, 3) BGR array, uint8 or uint16 (any numeric dtype)
    method : str
        A key of :data:`METHODS`: ``'bending'`` (this paper), plus whatever other modules
        registered (``'forest'``, ``'auto'``).  ``'auto'`` falls back to ``'bending'``
        while no ``'auto'`` method is registered.
    config : PipelineConfig, optional
    exclude : (H, W) bool array, optional
        Pixels that are never path: a static region of the stream (a vehicle hood,
        :class:`~bendpath_ros.core.appearance.StaticRegion`, found by
        :class:`~bendpath_ros.core.session.PerceptionSession`).  Methods that grow the path
        from a seed keep it out of the seed; the path labels of every method's mask are
        cleared there.  None (a single image): nothing excluded.

    An under-exposed frame is first brought to a normal exposure
    (:mod:`~bendpath_ros.core.exposure`), and a soft frame of 1280 px or more whose finest
    octave holds no detail is processed at half its size
    (:mod:`~bendpath_ros.core.working_size`; ``details['work_scale']``, the stage drawings
    of ``details`` then in those pixels, ``timings_ms['working_size']``); the result is in
    the input's pixels either way.

    Returns
    -------
    SceneUnderstanding
        ``mask`` has the image's ``(H, W)``; ``timings_ms`` per stage; ``details`` holds
        the intermediate results (angle projections by cluster, pairs, combinations,
        slope candidates).

    Raises
    ------
    ValueError
        Not an image array, or an unknown ``method``.
    """
    img = validate_image(image)
    cfg = config or PipelineConfig()
    img = normalise_exposure(img, getattr(cfg, 'exposure', None))
    name = method
    if name == 'auto' and 'auto' not in METHODS:
        name = 'bending'
    if name not in METHODS:
        raise ValueError(f'unknown method {method!r}; known: {sorted(METHODS)}')
    if exclude is not None:
        exclude = np.asarray(exclude, bool)
        if exclude.shape != img.shape[:2]:
            raise ValueError(f'exclude has shape {exclude.shape}, the image {img.shape[:2]}')
    shape = (int(img.shape[0]), int(img.shape[1]))
    t0 = time.perf_counter()
    scale = working_scale(img, getattr(cfg, 'working_size', None))
    if scale == (1.0, 1.0):
        result = _run_method(name, img, cfg, exclude)
    else:
        small, small_exclude, focal = to_working(img, exclude, cfg.slope.focal_px, scale)
        cfg = replace(cfg, slope=replace(cfg.slope, focal_px=focal))
        scale_ms = (time.perf_counter() - t0) * 1e3
        result = _run_method(name, small, cfg, small_exclude)
        t0 = time.perf_counter()
        result = to_camera(result, shape, scale)
        scale_ms += (time.perf_counter() - t0) * 1e3
        result = replace(result, timings_ms={'working_size': scale_ms, **result.timings_ms})
    if method == 'auto' and name != 'auto':
        result = replace(result, details={**result.details, 'auto_fallback': name})
    return result


def _run_method(name: str, img: np.ndarray, cfg: PipelineConfig,
                exclude: np.ndarray | None) -> SceneUnderstanding:
    """Run the registered method ``name``; clear the path labels of ``exclude`` pixels."""
    run = METHODS[name]
    if exclude is None:
        return run(img, cfg)
    result = run(img, cfg, exclude=exclude) if takes_exclude(run) else run(img, cfg)
    path = np.isin(result.mask, PATH_LABELS) & exclude
    if path.any():
        mask = result.mask.copy()
        mask[path] = Label.UNCLASSIFIED
        result = replace(result, mask=mask)
    return result


class _Timer:
    def __init__(self):
        self.ms: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        t = time.perf_counter()
        self.ms[name] = (t - self._t) * 1e3
        self._t = t


def _box_nms(polys: list[np.ndarray], order: np.ndarray, iou: float) -> list[int]:
    """Return indices (in ``order``) of polygons whose bounding boxes do not overlap a kept one."""
    if not polys:
        return []
    boxes = np.array([[p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()]
                      for p in polys])
    area = np.maximum(boxes[:, 2] - boxes[:, 0], 0) * np.maximum(boxes[:, 3] - boxes[:, 1], 0)
    kept: list[int] = []
    for i in order:
        if kept:
            k = np.array(kept)
            ix = np.maximum(0, np.minimum(boxes[k, 2], boxes[i, 2])
                            - np.maximum(boxes[k, 0], boxes[i, 0]))
            iy = np.maximum(0, np.minimum(boxes[k, 3], boxes[i, 3])
                            - np.maximum(boxes[k, 1], boxes[i, 1]))
            inter = ix * iy
            union = area[k] + area[i] - inter
            if np.any(inter > iou * np.maximum(union, 1e-9)):
                continue
        kept.append(int(i))
    return kept


def _transverse_ends(seg: np.ndarray, seg_vp: np.ndarray, van) -> np.ndarray:
    """Return end points ``(K, 2)`` of VP2 segments crossing the MVP-VP3 line below the MVP."""
    t = seg[seg_vp == 1]
    if t.shape[0] == 0 or abs(van.mvp[2]) < 1e-12:
        return np.zeros((0, 2))
    vline = np.cross(van.mvp, van.vp3)
    if np.linalg.norm(vline[:2]) < 1e-12:
        return np.zeros((0, 2))
    a = t[:, 0:2] @ vline[:2] + vline[2]
    b = t[:, 2:4] @ vline[:2] + vline[2]
    mvp_y = van.mvp[1] / van.mvp[2]
    ok = (a * b < 0) & (0.5 * (t[:, 1] + t[:, 3]) > mvp_y)
    return np.concatenate([t[ok, 0:2], t[ok, 2:4]])


def _receding_ends(seg: np.ndarray, seg_vp: np.ndarray, van) -> np.ndarray:
    """Return end points ``(K, 2)`` of MVP segments below the MVP (receding floor edges)."""
    t = seg[seg_vp == 0]
    if t.shape[0] == 0 or abs(van.mvp[2]) < 1e-12:
        return np.zeros((0, 2))
    mvp_y = van.mvp[1] / van.mvp[2]
    t = t[np.minimum(t[:, 1], t[:, 3]) > mvp_y]
    return np.concatenate([t[:, 0:2], t[:, 2:4]])


def _rail_walls(surfaces: list[Surface], seg: np.ndarray, seg_vp: np.ndarray, van,
                shape: tuple[int, int], mcfg: ManhattanConfig) -> list[Surface]:
    """Side walls as wedges from the MVP between the floor edge and the outermost rail.

    A fence or wall beside the path is a vertical Manhattan plane whose horizontal
    members (rails, ropes, wall courses) converge to the MVP.  Seen from the MVP, the left
    wall spans the directions from the floor's left edge to the outermost MVP segment on
    the left (the :attr:`ManhattanConfig.quantile` extreme of their end point
    directions), the right wall likewise.  Walls of MVP-VP3 corners are replaced; needs a
    floor and :attr:`ManhattanConfig.min_corners` MVP segments on the side.
    """
    floor = next((s for s in surfaces if s.kind == 'floor'), None)
    if floor is None or abs(van.mvp[2]) < 1e-12:
        return surfaces
    apex = van.mvp[:2] / van.mvp[2]
    fp = np.asarray(floor.polygon, dtype=np.float64)
    fa = np.arctan2(fp[:, 1] - apex[1], fp[:, 0] - apex[0])
    far = np.linalg.norm(fp - apex, axis=1) > 1.0
    if far.sum() < 2:
        return surfaces
    a_right_edge, a_left_edge = float(fa[far].min()), float(fa[far].max())
    t = seg[seg_vp == 0]
    if t.shape[0] == 0:
        return surfaces
    ends = np.concatenate([t[:, 0:2], t[:, 2:4]])
    ang = np.arctan2(ends[:, 1] - apex[1], ends[:, 0] - apex[0])
    out = [s for s in surfaces if s.kind not in ('left', 'right')]
    left = ends[:, 0] < apex[0]
    for kind, sel in (('left', left), ('right', ~left)):
        if sel.sum() < 2 * mcfg.min_corners:
            continue
        if kind == 'left':
            a = np.mod(ang[sel], 2 * np.pi)                # around pi
            a0 = np.mod(a_left_edge, 2 * np.pi)
            a1 = float(np.quantile(a, 1 - mcfg.quantile))
        else:
            a = ang[sel]                                   # around 0
            a1 = a_right_edge
            a0 = float(np.quantile(a, mcfg.quantile))
        if a1 - a0 < np.deg2rad(1.0):
            continue
        poly = clip_polygon(ray_polygon(apex, a0, a1, shape), shape)
        if poly.shape[0] >= 3:
            out.append(Surface(kind=kind, label=KIND_LABEL[kind], polygon=poly,
                               support=float(g.seg_len(t).sum()),
                               confidence=float(min(1.0, sel.sum() / (4 * mcfg.min_corners)))))
    return out


def _edge_x(line: np.ndarray, y: float) -> float:
    return float(-(line[1] * y + line[2]) / line[0])


def _quad(s: Surface, mvp: np.ndarray, shape: tuple[int, int], depth_d: float
          ) -> np.ndarray | None:
    q = manhattan_quad(s.kind, s.polygon, mvp, shape, depth_d)
    if q is not None and s.kind == 'bending' and s.slope_rad is not None:
        q = tilt_quad(q, s.slope_rad)
    return q


def _outline_surface(outline, decision, mvp: np.ndarray, shape: tuple[int, int], depth_d: float,
                     config: OutlineConfig) -> list[Surface]:
    """Return the far plane of a deciding path outline as a bending surface (0 or 1).

    Beyond the paper: where the outline's width profile decides the frame's slope
    (``core.path_outline``), its far plane -- the tracked path above the profile's break
    row -- is the sloped surface ahead, so it is reported as a ``'bending'`` surface
    (label 2) with the outline's G and the 3D quad of :func:`_quad` (the floor-like quad of
    its polygon tilted by G, Eq. 49-53), painted over the other surfaces; the published
    surfaces then carry the slope that the advice comes from.  Crests and undecided
    profiles add none (:func:`far_section_polygon`).
    """
    poly = far_section_polygon(outline, config)
    if poly is None:
        return []
    h, w = shape
    # The strip's vertices are track points (one pair per row, inside the image up to the
    # sub-pixel edge); they are clamped to the image and simplified to within 0.75 px.
    poly = np.clip(poly, [0.0, 0.0], [w - 1.0, h - 1.0]).astype(np.float32)
    poly = cv2.approxPolyDP(poly.reshape(-1, 1, 2), 0.75, True).reshape(-1, 2)
    if poly.shape[0] < 3:
        return []
    s = Surface(kind='bending', label=Label.BENDING_SURFACE, polygon=poly.astype(np.float64),
                slope_rad=float(outline.slope_rad), support=float(outline.support),
                confidence=float(decision.confidence))
    return [replace(s, quad_3d=_quad(s, mvp, shape, depth_d))]


def _board_floor(surfaces: list[Surface], planes: list, shape: tuple[int, int],
                 far_slopes: np.ndarray) -> list[Surface]:
    """Floor (and farther board planes) from the path edges traced by board ends.

    The near board plane (:func:`~bendpath_ros.core.slope.board_edge_planes`) bounds the
    floor by its two edges from the image bottom up to its vanishing point (up to its
    farthest board when a farther plane follows); a farther plane becomes a bending
    surface between its edges over its rows.  They replace the floor wedge of the
    Manhattan corners, whose angular extent only spans the corners found.
    """
    if not planes:
        return surfaces
    h, w = shape
    near = planes[0]
    bottom = h - 0.5
    top = near.y_range[0] if len(planes) > 1 else float(near.vp[1])
    top = min(max(top, -0.5), bottom)
    poly = np.array([[_edge_x(near.left, bottom), bottom], [_edge_x(near.left, top), top],
                     [_edge_x(near.right, top), top], [_edge_x(near.right, bottom), bottom]])
    out = [s for s in surfaces if s.kind != 'floor']
    n = min(near.n_left, near.n_right)
    out.append(Surface(kind='floor', label=Label.PATH_FLOOR, polygon=poly,
                       support=float(near.n_left + near.n_right),
                       confidence=float(min(1.0, n / 12.0))))
    for far, slope in zip(planes[1:], far_slopes, strict=True):
        y0, y1 = max(far.y_range[0], float(far.vp[1])), far.y_range[1]
        if y1 - y0 < 2:
            continue
        poly = np.array([[_edge_x(far.left, y1), y1], [_edge_x(far.left, y0), y0],
                         [_edge_x(far.right, y0), y0], [_edge_x(far.right, y1), y1]])
        out.append(Surface(kind='bending', label=Label.BENDING_SURFACE, polygon=poly,
                           slope_rad=float(slope), support=float(far.n_left + far.n_right),
                           confidence=float(min(1.0, min(far.n_left, far.n_right) / 12.0))))
    return out


def _empty_result(method: str, shape: tuple[int, int], timer: _Timer, reason: str
                  ) -> SceneUnderstanding:
    return SceneUnderstanding(method=method, image_shape=shape,
                              mask=np.zeros(shape, dtype=np.uint8), slope_rad=None,
                              motion=None, confidence=0.0,
                              vanishing=default_vanishing_points((max(shape[0], 1),
                                                                  max(shape[1], 1))),
                              timings_ms=dict(timer.ms), details={'reason': reason})


def slope_source(result: SceneUnderstanding) -> str:
    """Name the cue that decided a frame's slope (for diagnostics and reports).

    The deciding verdict's ``source`` of the frame's
    :class:`~bendpath_ros.core.slope_cues.SlopeDecision`: ``'outline profile'`` /
    ``'outline crest'`` / ``'horizontal (weak outline)'`` (core.path_outline),
    ``'board width far'`` / ``'board width crest'`` (core.slope's texture gradient),
    ``'fence posts'`` / ``'fence posts level'`` (core.fence_posts), ``'skyline crest'`` /
    ``'skyline rise'`` / ``'skyline level'`` (core.skyline), ``'vanishing points'`` (the
    Eq. 32 consensus) or ``'none'`` (no cue spoke).  A decision that abstained (its
    calibrated confidence too low) still names the cue it rested on, with the suffix
    ``' (abstained)'``.
    """
    d = result.slope_decision
    if d is None:
        return 'none'
    return f'{d.source} (abstained)' if d.abstained else d.source


def _agreed_horizon_row(near: EdgePlane, outline: OutlineSlope | None, tol_px: float
                        ) -> float | None:
    """Return the near horizon row where the outline and the board plane agree on it.

    The row is the vanishing row of the outline's near width line (image rows); the board
    plane's vanishing point row must lie within ``tol_px`` of it.  None without an outline
    profile, a finite board vanishing point, or agreement.
    """
    if outline is None or outline.profile is None or abs(near.vp[2]) < 1e-12:
        return None
    near_row = float(outline.profile.near_row) / outline.scale
    if not abs(near_row - float(near.vp[1] / near.vp[2])) <= tol_px:
        return None
    return near_row


def _post_slope(image: np.ndarray, near: EdgePlane, outline: OutlineSlope | None,
                cfg: PipelineConfig) -> PostSlope | None:
    """Run the fence-post stage (core.fence_posts) against the near plane's horizon row.

    The post ratios are only as good as the horizon row they are measured from.  Two
    estimates of it must agree: the vanishing row of the outline's near width line (many
    rows, but with a long tail of errors) and the board plane's vanishing point row.
    Without an outline profile, or when they differ by more than
    ``PostConfig.horizon_agree_frac`` of the image height, there is no verdict (where the
    two disagree, the posts broke flat frames; docs/experiments.md, "Moved from the
    code").  The focal length is the outline's prior.
    """
    h, w = int(image.shape[0]), int(image.shape[1])
    near_row = _agreed_horizon_row(near, outline, cfg.posts.horizon_agree_frac * h)
    if near_row is None:
        return None
    return post_height_slope(detect_posts(image, cfg.posts), near_row,
                             prior_focal((h, w), cfg.slope), (h - 1) / 2.0, cfg.posts,
                             cfg.slope.dead_band_rad, cfg.slope.max_abs_slope_rad)


def _skyline(image: np.ndarray, near: EdgePlane, outline: OutlineSlope | None,
             cfg: PipelineConfig) -> SkylineSlope | None:
    """Run the skyline stage (core.skyline) against the near plane's horizon row.

    The horizon is the vanishing row of the outline's near width line at the board plane's
    vanishing column; the board plane's vanishing point row must agree with it within
    ``SkylineConfig.horizon_agree_frac`` of the image height (as for the posts; a wrong
    horizon moves a level skyline into a crest or a rise).  The focal length is the
    outline's prior.  None when there is no such horizon.
    """
    h, w = image.shape[:2]
    near_row = _agreed_horizon_row(near, outline, cfg.skyline.horizon_agree_frac * h)
    if near_row is None:
        return None
    return skyline_slope(image, near_row, float(near.vp[0] / near.vp[2]),
                         prior_focal((h, w), cfg.slope), cfg.skyline, cfg.slope.dead_band_rad)


def _rise_checked(verdicts: dict, image: np.ndarray, near: EdgePlane, scfg: SlopeConfig
                 ) -> dict:
    """Apply the Eq. 30 rise check to the board-width and vanishing-point verdicts.

    An up-slope must show its path above the near horizon
    (:func:`~bendpath_ros.core.slope.path_above_horizon`, measured once, only when one of
    them reads an up-slope); :func:`~bendpath_ros.core.slope_cues.verdict.level_without_rise`.
    """
    up = [c for c in ('board_width', 'vanishing') if c in verdicts
          and verdicts[c].kind == 'slope' and verdicts[c].slope_rad > scfg.dead_band_rad]
    if not up:
        return verdicts
    above = path_above_horizon(image, near, near.y_range[0], scfg)
    return {**verdicts, **{c: level_without_rise(verdicts[c], above, scfg) for c in up}}


def _board_slope_allowed(verdict: SlopeVerdict, scfg: SlopeConfig) -> SlopeVerdict:
    """Return the board-width verdict, or no verdict in place of its slope unless allowed.

    A far plane's width line decides a brake / accelerate only with
    :attr:`~bendpath_ros.core.slope.SlopeConfig.board_width_slopes`: its slopes were
    wrong on most of the independent renderer's frames they decided (docs/experiments.md,
    "Board-width slopes off"), so by default the stage speaks only of a level path (a rise
    that Eq. 30 refutes) and of a crest.
    """
    if scfg.board_width_slopes or verdict.kind != 'slope':
        return verdict
    return replace(verdict, kind='none', slope_rad=None, source='none',
                   reason='a far board-width slope is not evidence (slope.board_width_slopes)')


def _crest_allowed(verdict: SlopeVerdict, image: np.ndarray, ocfg: OutlineConfig
                   ) -> SlopeVerdict:
    """Return the outline's verdict, or no verdict in place of its crest on a grey frame.

    A crest is the path ending while still wide: the path / ground model no longer finds
    the path above some row.  On a monochrome frame (:func:`~bendpath_ros.core.path_outline.
    is_monochrome`) that model has lightness alone, and a verge or a shadow of the path's
    grey ends the path as well: on grey copies of the slope sets most confident crests were
    wrong (docs/experiments.md, "Monochrome frames").  Unless
    :attr:`~bendpath_ros.core.path_outline.OutlineConfig.monochrome_crests`, such a crest
    is no verdict; profiles (the width along the rows) still speak.
    """
    if ocfg.monochrome_crests or verdict.kind != 'crest' or not is_monochrome(image):
        return verdict
    return replace(verdict, kind='none', slope_rad=None, source='none',
                   reason='an outline crest on a monochrome frame is not evidence '
                          '(outline.monochrome_crests)')


def understand_bending(image: np.ndarray, config: PipelineConfig,
                       segments: np.ndarray | None = None,
                       exclude: np.ndarray | None = None) -> SceneUnderstanding:
    """Run the bending method of the paper (Sec. 3); see :func:`understand`.

    Where the frame's Manhattan vanishing points show the camera rolled
    (:mod:`bendpath_ros.core.roll`, :attr:`PipelineConfig.roll`), the method runs on the
    frame levelled by that roll and its result is mapped back to the camera's frame: the
    row-based slope stages need image rows across the path.  The roll needs only the
    frame's segments and vanishing points (:func:`_frame_start`), so the stages after them
    run once, on the frame they answer for, and the levelled frame's segments are the
    rolled frame's turned with it (:func:`_levelled_start`), not a second detection.
    ``details['roll_deg']`` then holds the roll and ``timings_ms['roll']`` the segments
    and vanishing points of the rolled frame (with the rotations).
    """
    timer = _Timer()
    start = _frame_start(image, config, segments, timer)
    roll = None if start is None or start.vanishing is None else roll_to_correct(
        start.vanishing, start.segments, start.shape, config.roll)
    if roll is None:
        return _bending_frame(image, config, exclude=exclude, start=start, timer=timer)
    first_ms = float(sum(timer.ms.values()))
    timer = _Timer()
    level = level_rotation(start.shape, roll)
    levelled_image = rotate_image(image, level)
    levelled_exclude = None if exclude is None else rotate_image(
        np.asarray(exclude, np.uint8), level, nearest=True).astype(bool)
    timer.lap('rotate')
    level_timer = _Timer()
    levelled = _bending_frame(levelled_image, config, exclude=levelled_exclude,
                              start=_levelled_start(start, level, config, level_timer),
                              timer=level_timer)
    timer.lap('levelled')
    out = map_back(levelled, cv2.invertAffineTransform(level), roll)
    timer.lap('map_back')
    extra = timer.ms['rotate'] + timer.ms['map_back']   # the levelled pass has its own
    return replace(out, timings_ms={'roll': first_ms + extra, **levelled.timings_ms})


@dataclass(frozen=True)
class _FrameStart:
    """A frame's line segments (Eq. 1) and Manhattan vanishing points (Eq. 2).

    ``vanishing`` is None when fewer than two segments were found (the frame has no
    result beyond its segments).
    """

    shape: tuple[int, int]
    segments: np.ndarray
    vanishing: VanishingPoints | None


def _frame_start(image: np.ndarray, config: PipelineConfig, segments: np.ndarray | None,
                 timer: _Timer) -> _FrameStart | None:
    """Detect the segments (unless given) and the vanishing points; None below 4x4 pixels.

    ``segments``: the frame's segments when a caller already detected them with
    ``config.lines`` (the ``auto`` method can share one detection with the forest method).
    """
    shape = (int(image.shape[0]), int(image.shape[1]))
    if shape[0] < 4 or shape[1] < 4:
        return None
    seg = detect_segments(image, config.lines) if segments is None else segments
    timer.lap('lines')
    return _with_vanishing(shape, seg, config, timer)


def _with_vanishing(shape: tuple[int, int], seg: np.ndarray, config: PipelineConfig,
                    timer: _Timer) -> _FrameStart:
    """Return the frame start of ``seg`` with its vanishing points (none below two segments)."""
    if seg.shape[0] < 2:
        return _FrameStart(shape, seg, None)
    van = estimate_vanishing_points(seg, shape, config.vanishing)
    timer.lap('vanishing')
    return _FrameStart(shape, seg, van)


def _levelled_start(start: _FrameStart, level: np.ndarray, config: PipelineConfig,
                    timer: _Timer) -> _FrameStart:
    """Return the levelled frame's segments and vanishing points from the rolled frame's.

    The segments are turned with the frame and clipped to it
    (:func:`~bendpath_ros.core.roll.rotate_segments`; timed as ``lines``) instead of
    detected again on the resampled image; the vanishing points are estimated again on
    them, since the estimator's preference for an upright VP3 and its roles (VP3 the most
    vertical, MVP the closest to the centre) are those of the levelled frame.
    """
    seg = rotate_segments(start.segments, level, start.shape, config.lines.min_length)
    timer.lap('lines')
    return _with_vanishing(start.shape, seg, config, timer)


def _bending_frame(image: np.ndarray, config: PipelineConfig,
                   exclude: np.ndarray | None = None, start: _FrameStart | None = None,
                   timer: _Timer | None = None) -> SceneUnderstanding:
    """Run the bending method on the frame as given (:func:`understand_bending`).

    ``start``: the frame's segments and vanishing points (:func:`_frame_start`, timed by
    ``timer``) when the caller has them; found here when None.  ``exclude`` (H, W) bool, a
    static region of the stream (a vehicle hood): the outline seeded from the colour in
    front of the camera (:func:`~bendpath_ros.core.path_outline.seeded_outline`) takes its
    colour and its near edges from the visible ground above it, never from it.
    """
    timer = timer or _Timer()
    if start is None:               # (also an image below 4x4 pixels: None again, at once)
        start = _frame_start(image, config, None, timer)
    shape = (int(image.shape[0]), int(image.shape[1]))
    if start is None:
        return _empty_result('bending', shape, timer, 'image smaller than 4x4')
    cfg = config
    seg, van = start.segments, start.vanishing
    if van is None:
        res = _empty_result('bending', shape, timer, 'fewer than 2 line segments')
        return replace(res, segments=seg)
    ap = find_angle_projections(seg, van, cfg.angles)
    seg_vp = assign_lvp(seg, van, cfg.angles.vp_angle_tol_deg)
    timer.lap('angle_projections')
    clusters = classify_bending(seg, ap.first, ap.second, ap.corner, ap.manhattan, seg_vp,
                                van.mvp, van.vp2, van.vp3, cfg.clusters)
    timer.lap('clusters')
    subs = assign_subclusters(seg, clusters, van.vp2, cfg.subclusters)
    timer.lap('subclusters')
    pairs = build_pairs(seg, clusters, subs, shape, cfg.pairs)
    timer.lap('pairs')
    combos = combine(pairs, van.vp3, shape, cfg.surfaces)
    timer.lap('combinations')

    # Bending surfaces: pairs in a combination, optionally also the other pairs.
    bcfg = cfg.bending
    f = focal_length(shape, van.focal_px, cfg.slope)
    depth_d = cfg.slope.depth_d_frac * max(shape) if cfg.slope.depth_d_frac > 0 else f
    p_slope = surface_slopes(pairs.psi, van.mvp, van.vp2, shape, van.focal_px, cfg.slope)
    use = combos.in_combination.copy()
    if bcfg.keep_single_pairs:
        use[:] = True
    cand = np.flatnonzero(use & np.isfinite(p_slope)
                          & (np.abs(p_slope) <= cfg.slope.max_abs_slope_rad))
    score = pairs.support[cand] * np.where(combos.in_combination[cand], 1.0,
                                           bcfg.single_pair_confidence)
    order = np.argsort(-score, kind='stable')
    polys = [pairs.vertices[i] for i in cand]
    kept = _box_nms(polys, order, bcfg.overlap_iou)[:bcfg.max_surfaces]
    bending: list[Surface] = []
    for k in kept:
        i = int(cand[k])
        a, b = pairs.proj[i]
        inp = ReconstructionInput(
            corner=clusters.corner[[a, b]], seg_s=seg[clusters.line_s[[a, b]]],
            seg_n=seg[clusters.line_n[[a, b]]], psi=pairs.psi[i],
            cluster=int(pairs.cluster[i]), slope_rad=float(p_slope[i]))
        quads, _ = bending_quads(inp, van.vp2, van.mvp, shape, depth_d)
        conf = (1.0 if combos.in_combination[i] else bcfg.single_pair_confidence)
        bending.append(Surface(kind='bending', label=Label.BENDING_SURFACE,
                               polygon=pairs.vertices[i].copy(), slope_rad=float(p_slope[i]),
                               quad_3d=quads.mean(axis=0), support=float(pairs.support[i]),
                               confidence=float(conf * van.confidence)))
    timer.lap('bending_surfaces')

    support_ap = np.zeros(len(ap))
    if len(ap):
        support_ap = g.seg_len(seg)[ap.first] + g.seg_len(seg)[ap.second]
    manh = manhattan_surfaces(ap.corner, ap.first_vp, ap.second_vp, ap.manhattan, van.mvp,
                              van.vp2, van.vp3, shape, support_ap, cfg.manhattan,
                              floor_points=_transverse_ends(seg, seg_vp, van))
    planes = board_edge_planes(seg, shape, cfg.slope,
                               horizon_row=float(van.mvp[1] / van.mvp[2])
                               if abs(van.mvp[2]) > 1e-12 else None)
    far_slopes = surface_slopes(np.array([p.vp for p in planes[1:]]).reshape(-1, 3),
                                planes[0].vp if planes else van.mvp, van.vp2, shape,
                                van.focal_px, cfg.slope)
    manh = _board_floor(manh, planes, shape, far_slopes)
    manh = _rail_walls(manh, seg, seg_vp, van, shape, cfg.manhattan)
    if cfg.bending.receding_floor_fallback and not any(s.kind == 'floor' for s in manh):
        rec = _receding_ends(seg, seg_vp, van)
        manh += [s for s in manhattan_surfaces(
            np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0, np.int64),
            np.zeros(0, bool), van.mvp, van.vp2, van.vp3, shape, None, cfg.manhattan,
            floor_points=rec) if s.kind == 'floor']
    manh = [replace(s, quad_3d=_quad(s, van.mvp, shape, depth_d),
                    slope_rad=(s.slope_rad if s.kind == 'bending'
                               else 0.0 if s.kind == 'floor' else None)) for s in manh]
    timer.lap('manhattan')

    # Dominant slope: consensus vanishing points of sloped planes (free segment pairs and
    # the Eq. 32 Psi of the bending surfaces) against the refined MVP of the near plane.
    if planes:
        mvp_ref, mvp_support = planes[0].vp, float(min(planes[0].n_left, planes[0].n_right))
    else:
        mvp_ref, mvp_support = refine_mvp(seg, van.mvp, van.vp3, cfg.slope)
    free = (seg_vp != 1) & (seg_vp != 2)
    if planes and cfg.slope.far_band_factor > 0:
        # A sloped section starts where the near plane's boards end: its structures are at
        # least that deep, so they lie near the vanishing point's row (rope sags and near
        # rails elsewhere in the image only mimic a slope).
        y0 = float(planes[0].vp[1])
        band = cfg.slope.far_band_factor * (planes[0].y_range[0] - y0) + 0.02 * shape[0]
        free &= np.abs(g.seg_mid(seg)[:, 1] - y0) <= band
    psi, sl, score = sloped_vp_candidates(seg, free, mvp_ref, van.vp2, van.vp3, shape,
                                          van.focal_px, cfg.slope)
    s_psi = np.array([pairs.psi[int(cand[k])] for k in kept]).reshape(-1, 3)
    if s_psi.shape[0]:
        s_sl = surface_slopes(s_psi, mvp_ref, van.vp2, shape, van.focal_px, cfg.slope)
        seg_free = seg[free]
        vline = np.cross(mvp_ref, van.vp3)
        side = np.sign(g.seg_mid(seg_free) @ vline[:2] + vline[2])
        left, right = consensus(s_psi, seg_free, side, cfg.slope.consensus_tol_rad,
                                rival_h=mvp_ref, rival_margin_rad=cfg.slope.rival_margin_rad)
        s_score = np.minimum(left, right) * cfg.slope.surface_weight
        s_score[np.abs(s_sl) <= cfg.slope.dead_band_rad] = 0.0
        bending = [replace(b, slope_rad=float(x)) for b, x in zip(bending, s_sl, strict=True)]
    else:
        s_sl = s_score = np.zeros(0)
    b_psi = np.array([p.vp for p in planes[1:]]).reshape(-1, 3)
    b_sl = surface_slopes(b_psi, mvp_ref, van.vp2, shape, van.focal_px, cfg.slope)
    b_score = np.array([min(p.n_left, p.n_right) * cfg.slope.board_end_weight_px
                        for p in planes[1:]]).reshape(-1)
    b_score[np.abs(b_sl) <= cfg.slope.dead_band_rad] = 0.0
    cands = SlopeCandidates(psi=np.concatenate([s_psi, b_psi, psi]),
                            slope=np.concatenate([s_sl, b_sl, sl]),
                            weight=np.concatenate([s_score, b_score, score]),
                            source=np.concatenate([np.zeros(len(s_sl), np.int64),
                                                   np.full(len(b_sl), 2, np.int64),
                                                   np.ones(len(sl), np.int64)]))
    db = cfg.slope.dead_band_rad
    verdicts = {'vanishing': vanishing_verdict(dominant_slope(cands, van.confidence, cfg.slope),
                                               cfg.slope)}
    board_width = None
    outline = None
    if planes and cfg.outline.enabled:
        # The path's outline (width profile per row, core.path_outline); where it decides,
        # the board-width stage below is not needed.
        outline = outline_slope(image, planes[0], van.vp2, cfg.outline, cfg.slope)
    if (cfg.outline.enabled and cfg.outline.seed_fallback
            and (outline is None or outline.profile is None)):
        # No board plane, or no outline from it: the outline seeded from the colour in
        # front of the camera; only a kept one (path_outline.seeded_outline_kept) is used.
        outline = seeded_outline(image, van.vp2, cfg.outline, cfg.slope,
                                 exclude=exclude) or outline
    verdicts['outline'] = _crest_allowed(outline_verdict(outline, cfg.outline, cfg.slope),
                                         image, cfg.outline)
    if planes and not outline_decides(outline, cfg.outline):
        # Texture gradient of the transverse boards (slope.board_width_slope); the far band
        # is re-detected at full resolution.
        far_seg = far_band_segments(image, planes[0], cfg.slope)
        board_width = board_width_slope(np.concatenate([seg, far_seg]), planes[0], van.vp3,
                                        van.vp2, shape, van.focal_px, cfg.slope,
                                        image=image)
        verdicts['board_width'] = board_width_verdict(board_width, cfg.slope)
        verdicts = _rise_checked(verdicts, image, planes[0], cfg.slope)
        verdicts['board_width'] = _board_slope_allowed(verdicts['board_width'], cfg.slope)
    posts, level = None, False
    chosen = choose_verdict(verdicts)
    board_slope = chosen.cue == 'board_width' and chosen.kind == 'slope'
    if planes and cfg.posts.enabled and not outline_decides(outline, cfg.outline) and (
            not chosen.non_level or board_slope):
        posts = _post_slope(image, planes[0], outline, cfg)
        level = board_slope and posts is not None and posts_say_level(posts, cfg.posts, db)
        verdicts['posts'] = post_verdict(posts, level, cfg.slope)
    sky = None
    if planes and cfg.skyline.enabled and not choose_verdict(verdicts).non_level:
        sky = _skyline(image, planes[0], outline, cfg)
        verdicts['skyline'] = skyline_verdict(sky, cfg.skyline.bands)
    decision = arbitrate(verdicts, van.confidence, db, cfg.decision)
    timer.lap('slope')

    # the outline's far plane is published only where the outline decided the frame
    far = _outline_surface(outline, decision, van.mvp, shape, depth_d, cfg.outline) \
        if decision.verdict.cue == 'outline' else []
    surfaces = tuple(sorted(manh, key=lambda s: s.kind != 'overhead') + bending + far)
    mask = paint(surfaces, shape)
    timer.lap('mask')
    path_conf = max([s.confidence for s in surfaces if s.kind in ('floor', 'bending')],
                    default=0.0)
    confidence = float(np.clip(max(decision.confidence, 0.5 * path_conf * van.confidence),
                               0.0, 1.0))
    by_cluster = {int(k): clusters.index[clusters.cluster == k] for k in (1, 2, 3, 4)}
    details = {
        'angle_projections': ap,
        'bending_clusters': clusters,
        'subclusters': subs,
        'angle_projections_by_cluster': by_cluster,
        'pairs': pairs,
        'combinations': combos,
        'slope_candidates': cands,
        'board_width_slope': board_width,
        'outline_slope': outline,
        'outline_surface': far[0] if far else None,
        'post_slope': posts,
        'posts_level': level,
        'skyline_slope': sky,
        'mvp_refined': mvp_ref,
        'mvp_refined_support': mvp_support,
        'board_planes': planes,
        'focal_px_used': f,
        'depth_d': depth_d,
    }
    return SceneUnderstanding(method='bending', image_shape=shape, mask=mask,
                              surfaces=surfaces, slope_rad=decision.slope_rad,
                              motion=decision.motion, confidence=confidence, segments=seg,
                              vanishing=van, slope_confidence=decision.confidence,
                              slope_decision=decision,
                              timings_ms=dict(timer.ms), details=details)


register_method('bending', understand_bending)
register_method('forest', understand_forest_method)  # forest-road paper (core/forest/)
register_method('auto', understand_auto)  # confidence-weighted fusion (core/fusion.py)
