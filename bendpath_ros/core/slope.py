"""Sloping gradient of bending surfaces and the Table 3 motion (Sec. 3.6, Eq. 31-33).

Each bending surface ``Pi^{B_k}`` has a vanishing point ``Psi = Gamma(line_n^1, line_n^2)``
(Eq. 32): where its two receding edges meet.  Its sloping gradient ``G`` is the angle by
which the surface's receding direction rises above the surface the robot stands on, whose
receding direction has the vanishing point MVP.

Two estimators of ``G`` from ``Psi`` are provided:

- :func:`slope_eq33`, the paper's Eq. 33 taken literally,
  ``G = atan(y_Psi / sqrt(D^2 + x_Psi^2)) - atan(y_M / sqrt(D^2 + x_Psi^2))``.  The paper
  does not give the origin or the y direction of the image coordinates; we read them as
  centred on the principal point (image centre) with y pointing up, so that ``G > 0`` is
  up-sloping as Table 3 requires, and ``D`` (the "maximum depth") plays the role of the
  distance of the image plane, i.e. the focal length in pixels.
- :func:`slope_rays` (default): the geometrically exact angle for a pinhole camera with
  focal length ``f`` and principal point ``c``.  With rays ``d = K^-1 p``, the robot's
  plane is spanned by the MVP direction ``d_M`` and the VP2 direction ``d_2`` (the bending
  surface is that plane rotated about ``d_2``, Sec. 3.2); with its unit normal ``n``
  pointing up, ``G = asin(d_Psi . n)`` for the unit ray ``d_Psi`` oriented forward
  (``d_Psi . d_M > 0``).  Unlike Eq. 33 it stays right under camera pitch and roll and for
  ``Psi`` off the image centre column (bends); it equals Eq. 33 for an upright camera
  with ``Psi`` straight ahead.

The focal length comes from :attr:`VanishingPoints.focal_px` when the vanishing point
stage could determine it, else ``SlopeConfig.focal_frac * max(H, W)``.

Dominant slope of a frame
-------------------------
1. The near plane.  The MVP of the vanishing point stage is fitted to every structure of
   the scene; the slope is relative to the surface the robot stands on.  Its vanishing
   point is taken from the path edges traced by the ends of the transverse boards
   (:func:`board_edge_planes`), else from the segments nearly converging to the MVP
   (:func:`refine_mvp`).
2. Candidates for sloped planes, each with a support in pixels of segment length:
   (a) the ``Psi`` of the bending surfaces (Eq. 32, weight x
   :attr:`SlopeConfig.surface_weight`); (b) a farther board plane (its board ends x
   :attr:`SlopeConfig.board_end_weight_px`); (c) intersections of pairs of free receding
   segments from opposite sides of the MVP-VP3 vanishing line whose ray lies near the
   plane of the MVP and VP3 rays (Eq. 30: planes rotated about the VP2 axis have their
   vanishing points there) — these keep the estimate alive where the bending angle
   projections are hidden (a down-slope seen over its crest shows only its fence rails).
   (a) and (c) are scored by :func:`consensus`: ``min(left, right)`` support of the free
   segments that fit the candidate and miss the near plane's vanishing point by
   :attr:`SlopeConfig.rival_margin_rad`.  Candidates within the dead band are dropped.
3. :func:`dominant_slope`: the best-supported candidate wins when its support reaches
   :attr:`SlopeConfig.min_side_support_px` (G = support-weighted mean of the candidates
   near it); otherwise the frame is horizontal (``G = 0``, ``maintain``).

Measured (``python -m bendpath_ros.evaluation.bending_slope``): the two estimators of G
agree to a few hundredths of a degree on the generated scenes (Psi lies near the image
centre column, the pitch is small), so Eq. 33 with ``D = f`` is not what limits the
slope accuracy; finding ``Psi`` is.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from bendpath_ros.core.bending import _geom as g
from bendpath_ros.core.types import MOTION_ACCELERATE, MOTION_BRAKE, MOTION_MAINTAIN


@dataclass(frozen=True)
class SlopeConfig:
    """Parameters of the sloping gradient (Eq. 32-33) and of the dominant slope rule."""

    method: str = field(default='rays', metadata={
        'description': "G from Psi: 'rays' (exact pinhole geometry, default) or 'eq33' "
                       "(the paper's Eq. 33)"})
    depth_d_frac: float = field(default=0.0, metadata={
        'description': 'maximum depth D of Eq. 33 and 48 in units of max(H, W) (the image '
                       'plane distance); 0 = use the focal length',
        'range': (0.0, 20.0)})
    focal_frac: float = field(default=0.85, metadata={
        'description': 'focal length guess in units of max(H, W) when the vanishing points '
                       'do not determine it',
        'range': (0.1, 10.0)})
    dead_band_rad: float = field(default=float(np.deg2rad(2.0)), metadata={
        'description': "Table 3 'G -> 0': |G| below this (rad) is horizontal / maintain",
        'range': (0.0, 0.5)})
    max_abs_slope_rad: float = field(default=float(np.deg2rad(35.0)), metadata={
        'description': 'candidate slopes steeper than this (rad) are ignored',
        'range': (0.0, 1.5)})
    vp_line_tol_rad: float = field(default=float(np.deg2rad(3.0)), metadata={
        'description': "Eq. 30 '-> VP3' for free segment pairs: largest angle (rad) between "
                       'the ray of their intersection and the MVP-VP3 vanishing plane',
        'range': (0.0, 0.5)})
    free_min_angle_rad: float = field(default=float(np.deg2rad(8.0)), metadata={
        'description': 'free receding segments must be at least this far (rad) from '
                       'horizontal and from vertical in the image',
        'range': (0.0, 0.7)})
    max_free_segments: int = field(default=80, metadata={
        'description': 'longest free segments used for the pair vote (pairs <= square/2)',
        'range': (0, 1000)})
    surface_weight: float = field(default=2.0, metadata={
        'description': 'vote weight multiplier of a bending surface (Eq. 32 Psi) over a '
                       'free segment pair',
        'range': (0.0, 100.0)})
    vote_window_rad: float = field(default=float(np.deg2rad(1.5)), metadata={
        'description': 'width (rad) of the window of the support-weighted slope mode',
        'range': (0.001, 0.5)})
    consensus_tol_rad: float = field(default=float(np.deg2rad(1.0)), metadata={
        'description': 'angular residual (rad) of the consensus kernel: a segment supports '
                       'a vanishing point when the angle between it and the line from its '
                       'midpoint to the point is below this',
        'range': (0.0, 0.2)})
    mvp_refine_rad: float = field(default=float(np.deg2rad(6.0)), metadata={
        'description': 'segments within this angular residual (rad) of the MVP take part in '
                       'its refinement (0 = keep the MVP as estimated)',
        'range': (0.0, 0.5)})
    rival_margin_rad: float = field(default=float(np.deg2rad(2.5)), metadata={
        'description': 'a segment supports a sloped vanishing point only when it misses the '
                       'MVP by at least this angular residual (rad)',
        'range': (0.0, 0.5)})
    min_side_support_px: float = field(default=40.0, metadata={
        'description': 'least consensus support (pixels of segment length) on EACH side '
                       'of the MVP-VP3 vanishing line for a sloped surface vanishing point',
        'range': (0.0, 1e5)})
    board_max_tilt_rad: float = field(default=float(np.deg2rad(8.0)), metadata={
        'description': 'transverse boards: segments within this angle (rad) of the image '
                       'horizontal',
        'range': (0.0, 0.5)})
    board_min_length_frac: float = field(default=0.04, metadata={
        'description': 'transverse boards: least length as a fraction of the image width',
        'range': (0.0, 1.0)})
    board_edge_tol_frac: float = field(default=0.006, metadata={
        'description': 'a board end lies on a path edge within this fraction of the image '
                       'width (pixels / W)',
        'range': (0.0, 0.2)})
    board_min_inliers: int = field(default=4, metadata={
        'description': 'board ends needed on each edge of a plane', 'range': (2, 1000)})
    board_vp_x_tol_frac: float = field(default=0.03, metadata={
        'description': 'a farther board plane is accepted when its vanishing point is within '
                       'this fraction of the width of the vertical through the near one '
                       '(Eq. 30)',
        'range': (0.0, 1.0)})
    far_band_factor: float = field(default=1.5, metadata={
        'description': 'with a near board plane, only free segments whose rows lie within '
                       'this multiple of the distance from its vanishing point row to its '
                       'farthest board (plus 2 % of the height) vote for sloped planes; '
                       '0 = no restriction',
        'range': (0.0, 100.0)})
    board_end_weight_px: float = field(default=20.0, metadata={
        'description': 'vote weight (pixels) per board end of a farther board plane',
        'range': (0.0, 1000.0)})
    max_boards: int = field(default=120, metadata={
        'description': 'nearest transverse boards used (pairs <= square / 2)',
        'range': (2, 1000)})
    min_support_px: float = field(default=60.0, metadata={
        'description': 'least support (pixels of segment length) in the winning window for '
                       'a non-horizontal slope',
        'range': (0.0, 1e5)})


def motion_for_slope(slope_rad: float | None, dead_band_rad: float = float(np.deg2rad(2.0))
                     ) -> str | None:
    """Table 3: posture and motion of a sloping gradient.

    ``G < -dead_band`` is down-sloping (``'brake'``), ``G > dead_band`` up-sloping
    (``'accelerate'``), anything within the dead band horizontal (``'maintain'``).
    ``None`` (no estimate) or NaN gives ``None``.

    >>> motion_for_slope(0.1), motion_for_slope(-0.1), motion_for_slope(0.01)
    ('accelerate', 'brake', 'maintain')
    """
    if slope_rad is None or not np.isfinite(slope_rad):
        return None
    if slope_rad > dead_band_rad:
        return MOTION_ACCELERATE
    if slope_rad < -dead_band_rad:
        return MOTION_BRAKE
    return MOTION_MAINTAIN


def focal_length(image_shape: tuple[int, int], focal_px: float | None,
                 config: SlopeConfig | None = None) -> float:
    """Focal length in pixels: the estimated one when plausible, else the configured guess."""
    cfg = config or SlopeConfig()
    side = float(max(image_shape[0], image_shape[1], 1))
    if focal_px is not None and np.isfinite(focal_px) and 0.2 * side < focal_px < 10 * side:
        return float(focal_px)
    return cfg.focal_frac * side


def _rays(points_h: np.ndarray, f: float, c: np.ndarray) -> np.ndarray:
    """Return unit camera rays ``(N, 3)`` (x right, y down, z forward) of homogeneous points."""
    p = np.asarray(points_h, dtype=np.float64).reshape(-1, 3)
    r = np.stack([(p[:, 0] - c[0] * p[:, 2]) / f, (p[:, 1] - c[1] * p[:, 2]) / f, p[:, 2]],
                 axis=1)
    return r / np.maximum(np.linalg.norm(r, axis=1, keepdims=True), 1e-300)


def robot_plane_normal(mvp: np.ndarray, vp2: np.ndarray, f: float, c: np.ndarray
                       ) -> np.ndarray:
    """Return the unit normal ``(3,)`` of the plane spanned by the MVP and VP2 rays, pointing up.

    Falls back to the camera's up axis ``(0, -1, 0)`` projected orthogonal to the MVP ray
    when the two rays are (nearly) parallel.
    """
    dm = _rays(mvp, f, c)[0]
    dm = dm if dm[2] >= 0 else -dm
    d2 = _rays(vp2, f, c)[0]
    n = np.cross(d2, dm)
    if np.linalg.norm(n) < 1e-3:
        up = np.array([0.0, -1.0, 0.0])
        n = up - np.dot(up, dm) * dm
    n = n / max(float(np.linalg.norm(n)), 1e-300)
    return -n if n[1] > 0 else n


def slope_rays(psi: np.ndarray, mvp: np.ndarray, vp2: np.ndarray, f: float,
               principal: np.ndarray) -> np.ndarray:
    """Exact sloping gradient ``(N,)`` of surface vanishing points ``psi`` ``(N, 3)``.

    ``G = asin(d_Psi . n)`` with ``n`` from :func:`robot_plane_normal` and ``d_Psi`` the
    forward unit ray of ``Psi`` (see the module docstring).  Radians, positive uphill.
    """
    c = np.asarray(principal, dtype=np.float64)
    n = robot_plane_normal(np.asarray(mvp, float), np.asarray(vp2, float), f, c)
    dm = _rays(mvp, f, c)[0]
    dm = dm if dm[2] >= 0 else -dm
    d = _rays(psi, f, c)
    d = np.where((d @ dm)[:, None] < 0, -d, d)
    return np.arcsin(np.clip(d @ n, -1.0, 1.0))


def slope_eq33(psi: np.ndarray, mvp: np.ndarray, depth_d: float, principal: np.ndarray
               ) -> np.ndarray:
    """Eq. 33 of the paper, ``(N,)`` radians, for surface vanishing points ``psi`` ``(N, 3)``.

    Coordinates relative to ``principal`` with y up; ``depth_d`` is the paper's ``D``
    (pixels).  A ``Psi`` at infinity is placed far out along its direction.
    """
    c = np.asarray(principal, dtype=np.float64)
    p = g.dehom(np.asarray(psi, dtype=np.float64).reshape(-1, 3), far=1e7)
    m = g.dehom(np.asarray(mvp, dtype=np.float64).reshape(1, 3), far=1e7)[0]
    x_psi = p[:, 0] - c[0]
    y_psi = c[1] - p[:, 1]
    y_m = c[1] - m[1]
    den = np.sqrt(depth_d ** 2 + x_psi ** 2)
    return np.arctan(y_psi / den) - np.arctan(y_m / den)


def surface_slopes(psi: np.ndarray, mvp: np.ndarray, vp2: np.ndarray,
                   image_shape: tuple[int, int], focal_px: float | None,
                   config: SlopeConfig | None = None) -> np.ndarray:
    """Sloping gradient ``G`` ``(N,)`` of each vanishing point, by the configured method."""
    cfg = config or SlopeConfig()
    psi = np.asarray(psi, dtype=np.float64).reshape(-1, 3)
    if psi.shape[0] == 0:
        return np.zeros(0)
    h, w = image_shape[0], image_shape[1]
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    f = focal_length(image_shape, focal_px, cfg)
    if cfg.method == 'eq33':
        d = cfg.depth_d_frac * max(h, w) if cfg.depth_d_frac > 0 else f
        return slope_eq33(psi, mvp, d, c)
    if cfg.method != 'rays':
        raise ValueError(f"SlopeConfig.method must be 'rays' or 'eq33', got {cfg.method!r}")
    return slope_rays(psi, mvp, vp2, f, c)


@dataclass(frozen=True)
class SlopeCandidates:
    """Vanishing points voting for the frame's slope.

    Attributes
    ----------
    psi : (C, 3) homogeneous points.
    slope : (C,) their G, rad.
    weight : (C,) vote weight (pixels).
    source : (C,) int, 0 = bending surface (Eq. 32), 1 = free segment pair.
    """

    psi: np.ndarray
    slope: np.ndarray
    weight: np.ndarray
    source: np.ndarray


def free_pair_candidates(segments: np.ndarray, free: np.ndarray, mvp: np.ndarray,
                         vp3: np.ndarray, image_shape: tuple[int, int],
                         focal_px: float | None, config: SlopeConfig | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Psi candidates from pairs of free receding segments meeting on the MVP-VP3 line.

    Parameters
    ----------
    segments : (N, 4) float array
    free : (N,) bool, segments converging to no layout vanishing point.
    mvp, vp3 : (3,) homogeneous.
    image_shape : (H, W)
    focal_px : estimated focal length or None.
    config : SlopeConfig, optional

    Returns
    -------
    psi : (C, 3) homogeneous intersections, C <= max_free_segments^2 / 4.
    weight : (C,) ``min`` of the two segment lengths.

    Notes
    -----
    The two segments must lie on opposite sides of the vanishing line through MVP and VP3
    and lean towards each other (both converge towards that line), and their
    intersection's ray must be within ``vp_line_tol_rad`` of the plane of the MVP and VP3
    rays (Eq. 30).
    """
    cfg = config or SlopeConfig()
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    idx = np.flatnonzero(np.asarray(free, bool))
    empty = (np.zeros((0, 3)), np.zeros(0))
    if idx.size < 2 or cfg.max_free_segments < 2:
        return empty
    seg = segments[idx]
    ang = np.arctan2(seg[:, 3] - seg[:, 1], seg[:, 2] - seg[:, 0]) % np.pi
    off = np.minimum(np.minimum(ang, np.pi - ang), np.abs(ang - np.pi / 2))
    length = g.seg_len(seg)
    keep = off >= cfg.free_min_angle_rad
    idx, seg, length = idx[keep], seg[keep], length[keep]
    if idx.size < 2:
        return empty
    order = np.argsort(-length, kind='stable')[:cfg.max_free_segments]
    seg, length = seg[order], length[order]
    h, w = image_shape[0], image_shape[1]
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    f = focal_length(image_shape, focal_px, cfg)
    vline = np.cross(np.asarray(mvp, float), np.asarray(vp3, float))
    if np.linalg.norm(vline[:2]) < 1e-12:
        return empty
    mid = g.seg_mid(seg)
    side = np.sign(mid @ vline[:2] + vline[2])
    i, j = np.triu_indices(seg.shape[0], k=1)
    ok = side[i] * side[j] < 0
    i, j = i[ok], j[ok]
    if i.size == 0:
        return empty
    lines = g.seg_lines(seg)
    psi = g.meet(lines[i], lines[j])
    # The plane of the MVP and VP3 rays: normal = d_M x d_3.
    dm = _rays(mvp, f, c)[0]
    d3 = _rays(vp3, f, c)[0]
    nv = np.cross(dm, d3)
    nv = nv / max(float(np.linalg.norm(nv)), 1e-300)
    dp = _rays(psi, f, c)
    near_plane = np.abs(dp @ nv) < np.sin(cfg.vp_line_tol_rad)
    # Lean towards each other: each segment's far end (the one nearer the vanishing line)
    # must be on its own side, i.e. the intersection lies beyond the segments.
    pxy = g.dehom(psi, far=1e7)
    di = np.sum((pxy - mid[i]) * _dir_to_line(seg[i], vline), axis=1)
    dj = np.sum((pxy - mid[j]) * _dir_to_line(seg[j], vline), axis=1)
    ok = near_plane & (di > 0) & (dj > 0)
    return psi[ok], np.minimum(length[i[ok]], length[j[ok]])


def _dir_to_line(seg: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Return unit segment directions ``(N, 2)`` oriented towards the side where ``line`` is."""
    d = seg[:, 2:4] - seg[:, 0:2]
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    a = seg[:, 0:2] @ line[:2] + line[2]
    b = seg[:, 2:4] @ line[:2] + line[2]
    # Moving from end 1 to end 2 brings the point closer to the line when |b| < |a|.
    flip = np.abs(b) > np.abs(a)
    return np.where(flip[:, None], -d, d)


@dataclass(frozen=True)
class DominantSlope:
    """The frame's dominant sloping gradient.

    Attributes
    ----------
    slope_rad : float or None
        None when there is no evidence at all (no layout vanishing points).
    motion : str or None
        Table 3 motion of ``slope_rad``.
    confidence : float
        0..1.
    support : float
        Vote weight in the winning window, pixels.
    candidates : SlopeCandidates
    """

    slope_rad: float | None
    motion: str | None
    confidence: float
    support: float
    candidates: SlopeCandidates


def dominant_slope(candidates: SlopeCandidates, vp_confidence: float,
                   config: SlopeConfig | None = None) -> DominantSlope:
    """Return the frame's slope: the best-supported sloped vanishing point, or flat.

    ``candidates.weight`` is each candidate's ``min(left, right)`` consensus support.  The
    best candidate wins when its support reaches :attr:`SlopeConfig.min_side_support_px`;
    ``G`` is then the support-weighted mean of the candidates within
    ``vote_window_rad / 2`` of it holding at least half its support.  Otherwise the frame
    is horizontal (``G = 0``): the near plane continues ahead.
    ``confidence = vp_confidence * s / (s + min_side_support_px)`` for the winning support
    ``s``; a horizontal verdict gets half the VP confidence.
    """
    cfg = config or SlopeConfig()
    slope = np.asarray(candidates.slope, dtype=np.float64)
    weight = np.asarray(candidates.weight, dtype=np.float64)
    ok = np.isfinite(slope) & (np.abs(slope) <= cfg.max_abs_slope_rad) & (weight > 0)
    vp_conf = float(np.clip(vp_confidence, 0.0, 1.0))
    flat = DominantSlope(0.0, motion_for_slope(0.0, cfg.dead_band_rad), 0.5 * vp_conf,
                         0.0, candidates)
    if not ok.any():
        return flat
    slope, weight = slope[ok], weight[ok]
    best = int(np.argmax(weight))
    support = float(weight[best])
    if support < cfg.min_side_support_px:
        return replace(flat, support=support)
    near = (np.abs(slope - slope[best]) <= cfg.vote_window_rad / 2) & (weight >= 0.5 * support)
    g_hat = float(np.average(slope[near], weights=weight[near]))
    conf = vp_conf * support / (support + cfg.min_side_support_px)
    return DominantSlope(g_hat, motion_for_slope(g_hat, cfg.dead_band_rad),
                         float(np.clip(conf, 0.0, 1.0)), support, candidates)


def _seg_dirs(seg: np.ndarray) -> np.ndarray:
    d = seg[:, 2:4] - seg[:, 0:2]
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)


def consensus(points_h: np.ndarray, segments: np.ndarray, side: np.ndarray,
              tol_rad: float, rival_h: np.ndarray | None = None,
              rival_margin_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Length-weighted support of candidate vanishing points on each side of a line.

    Parameters
    ----------
    points_h : (C, 3) homogeneous candidates.
    segments : (F, 4)
    side : (F,) +1 / -1, the side of each segment (e.g. of the MVP-VP3 line).
    tol_rad : kernel width; weight ``length * max(0, 1 - (sin r / sin tol)^2)``.
    rival_h : (3,) optional point; a segment only supports a candidate it fits better
        than ``rival_h`` and misses ``rival_h`` by at least ``rival_margin_rad`` (keeps
        the flat plane's segments out of a slope's support).

    Returns
    -------
    left, right : (C,) supports (pixels) of the ``side < 0`` and ``side > 0`` segments.
    """
    from bendpath_ros.core.vanishing import angular_residuals

    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    pts = np.asarray(points_h, dtype=np.float64).reshape(-1, 3)
    if seg.shape[0] == 0 or pts.shape[0] == 0:
        return np.zeros(pts.shape[0]), np.zeros(pts.shape[0])
    mid, u, length = g.seg_mid(seg), _seg_dirs(seg), g.seg_len(seg)
    r = angular_residuals(pts, mid, u)
    st = max(np.sin(tol_rad), 1e-9)
    wgt = length[None, :] * np.clip(1.0 - (r / st) ** 2, 0.0, None)
    if rival_h is not None:
        rr = angular_residuals(np.asarray(rival_h, float).reshape(1, 3), mid, u)
        wgt = np.where((r < rr) & (rr > np.sin(rival_margin_rad)), wgt, 0.0)
    return wgt[:, side < 0].sum(axis=1), wgt[:, side > 0].sum(axis=1)


def _side_of(seg: np.ndarray, vline: np.ndarray) -> np.ndarray:
    mid = g.seg_mid(seg)
    return np.sign(mid @ vline[:2] + vline[2])


def _pair_points(seg: np.ndarray, side: np.ndarray, cap: int) -> np.ndarray:
    """Intersections ``(P, 3)`` of the ``cap`` longest segments taken from opposite sides."""
    length = g.seg_len(seg)
    order = np.argsort(-length, kind='stable')[:cap]
    i, j = np.triu_indices(order.size, k=1)
    i, j = order[i], order[j]
    ok = side[i] * side[j] < 0
    lines = g.seg_lines(seg)
    return g.meet(lines[i[ok]], lines[j[ok]])


def refine_mvp(segments: np.ndarray, mvp: np.ndarray, vp3: np.ndarray,
               config: SlopeConfig | None = None) -> tuple[np.ndarray, float]:
    """Re-locate the MVP on the receding segments that nearly converge to it.

    The MVP of the vanishing point stage is fitted to every structure in the scene; the
    slope only means something relative to the plane the robot stands on, whose
    receding edges (path edges, kerbs, the near rails) meet on both sides of the
    vertical vanishing line.  Among the pairwise intersections of the segments within
    :attr:`SlopeConfig.mvp_refine_rad` of the MVP (taken from opposite sides) the one with
    the largest ``min(left, right)`` consensus support wins, if it beats the MVP itself.

    Returns
    -------
    mvp : (3,) homogeneous (finite, ``w = 1`` when the input was).
    support : float, its ``min(left, right)`` support in pixels.
    """
    from bendpath_ros.core.vanishing import angular_residuals

    cfg = config or SlopeConfig()
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    mvp = np.asarray(mvp, dtype=np.float64)
    if seg.shape[0] < 2 or cfg.mvp_refine_rad <= 0 or abs(mvp[2]) < 1e-12:
        return mvp, 0.0
    vline = np.cross(mvp, np.asarray(vp3, float))
    if np.linalg.norm(vline[:2]) < 1e-12:
        return mvp, 0.0
    ang = np.arctan2(seg[:, 3] - seg[:, 1], seg[:, 2] - seg[:, 0]) % np.pi
    off = np.minimum(np.minimum(ang, np.pi - ang), np.abs(ang - np.pi / 2))
    r = angular_residuals(mvp.reshape(1, 3), g.seg_mid(seg), _seg_dirs(seg))[0]
    use = (r < np.sin(cfg.mvp_refine_rad)) & (off >= cfg.free_min_angle_rad)
    seg = seg[use]
    side = _side_of(seg, vline)
    if seg.shape[0] < 2 or np.all(side >= 0) or np.all(side <= 0):
        return mvp, 0.0
    cand = _pair_points(seg, side, cfg.max_free_segments)
    cand = cand[np.abs(cand[:, 2]) > 1e-12]
    cand = np.concatenate([mvp.reshape(1, 3), cand / cand[:, 2:3]], axis=0)
    left, right = consensus(cand, seg, side, cfg.consensus_tol_rad)
    score = np.minimum(left, right)
    best = int(np.argmax(score))
    return cand[best], float(score[best])


def sloped_vp_candidates(segments: np.ndarray, free: np.ndarray, mvp: np.ndarray,
                         vp2: np.ndarray, vp3: np.ndarray, image_shape: tuple[int, int],
                         focal_px: float | None, config: SlopeConfig | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Consensus vanishing points of sloped planes (Eq. 32 by voting, Eq. 30 constraint).

    Candidates are :func:`free_pair_candidates`; each is scored by the
    :func:`consensus` support of the free segments on each side of the MVP-VP3 line
    that fit it better than they fit the MVP, and its score is ``min(left, right)``
    (a plane's two receding edges are on both sides).  Candidates within the dead band
    of the flat plane are dropped.

    Returns
    -------
    psi : (C, 3), slope : (C,) rad, score : (C,) pixels.
    """
    cfg = config or SlopeConfig()
    psi, _ = free_pair_candidates(segments, free, mvp, vp3, image_shape, focal_px, cfg)
    if psi.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    slope = surface_slopes(psi, mvp, vp2, image_shape, focal_px, cfg)
    keep = (np.abs(slope) > cfg.dead_band_rad) & (np.abs(slope) <= cfg.max_abs_slope_rad)
    psi, slope = psi[keep], slope[keep]
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)[np.asarray(free, bool)]
    vline = np.cross(np.asarray(mvp, float), np.asarray(vp3, float))
    if psi.shape[0] == 0 or seg.shape[0] == 0 or np.linalg.norm(vline[:2]) < 1e-12:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    left, right = consensus(psi, seg, _side_of(seg, vline), cfg.consensus_tol_rad,
                            rival_h=mvp, rival_margin_rad=cfg.rival_margin_rad)
    return psi, slope, np.minimum(left, right)


@dataclass(frozen=True)
class EdgePlane:
    """A path plane recovered from the ends of its transverse boards.

    Attributes
    ----------
    vp : (3,) homogeneous vanishing point of the plane's receding edges (Eq. 32 with the
        edges ``line_n`` rebuilt from board ends).
    left, right : (3,) homogeneous left and right edge lines.
    n_left, n_right : int, inlier board ends on each edge.
    y_range : (2,) image rows of the inlier board ends (min, max).
    """

    vp: np.ndarray
    left: np.ndarray
    right: np.ndarray
    n_left: int
    n_right: int
    y_range: tuple[float, float]


def _fit_edge(points: np.ndarray, tol: float, min_inliers: int
              ) -> tuple[np.ndarray | None, np.ndarray]:
    """Robust line ``x = a y + b`` through ``(P, 2)`` points: best pair, then refit.

    Returns the homogeneous line (or None) and the inlier mask.
    """
    n = points.shape[0]
    if n < min_inliers or n < 2:
        return None, np.zeros(n, bool)
    i, j = np.triu_indices(n, k=1)
    p, q = points[i], points[j]
    dy = q[:, 1] - p[:, 1]
    ok = np.abs(dy) > 2.0
    i, j, p, q, dy = i[ok], j[ok], p[ok], q[ok], dy[ok]
    if i.size == 0:
        return None, np.zeros(n, bool)
    a = (q[:, 0] - p[:, 0]) / dy
    b = p[:, 0] - a * p[:, 1]
    res = np.abs(points[None, :, 0] - (a[:, None] * points[None, :, 1] + b[:, None]))
    inl = res < tol
    best = int(np.argmax(inl.sum(axis=1)))
    mask = inl[best]
    if mask.sum() < min_inliers:
        return None, mask
    for _ in range(2):
        design = np.stack([points[mask, 1], np.ones(int(mask.sum()))], axis=1)
        a1, b1 = np.linalg.lstsq(design, points[mask, 0], rcond=None)[0]
        mask = np.abs(points[:, 0] - (a1 * points[:, 1] + b1)) < tol
        if mask.sum() < min_inliers:
            return None, mask
    # x - a y - b = 0  ->  (1, -a, -b)
    return np.array([1.0, -a1, -b1]), mask


def board_edge_planes(segments: np.ndarray, image_shape: tuple[int, int],
                      config: SlopeConfig | None = None, max_planes: int = 2
                      ) -> list[EdgePlane]:
    """Path planes from the ends of transverse boards (planks), nearest first.

    A plank path's boards are transverse segments (near-horizontal in the image: they
    converge to VP2) whose ends lie on the path's two edges; the edges of a plane
    converge to its vanishing point.  Where the edges themselves are ragged or faint
    (plank ends without kerb boards) they are no line segments, so the bending angle
    projections (board ``line_s`` + edge ``line_n``) are missing; the board ends still
    trace the edges.  Robust lines through the left ends and the right ends (best pair,
    then least squares) give one plane; the procedure repeats on the remaining ends
    farther up the image for the next (e.g. up-sloping) plane.

    Returns
    -------
    list of EdgePlane
        The nearest plane first.  Planes need :attr:`SlopeConfig.board_min_inliers`
        ends on each edge and their vanishing point above the ends.
    """
    cfg = config or SlopeConfig()
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    w = image_shape[1]
    if seg.shape[0] < 2:
        return []
    ang = np.arctan2(seg[:, 3] - seg[:, 1], seg[:, 2] - seg[:, 0]) % np.pi
    tilt = np.minimum(ang, np.pi - ang)
    length = g.seg_len(seg)
    t = seg[(tilt < cfg.board_max_tilt_rad) & (length >= cfg.board_min_length_frac * w)]
    if t.shape[0] < cfg.board_min_inliers:
        return []
    t = t[np.argsort(-t[:, 1] - t[:, 3], kind='stable')][:cfg.max_boards]   # nearest first
    left_first = t[:, 0] <= t[:, 2]
    lefts = np.where(left_first[:, None], t[:, 0:2], t[:, 2:4])
    rights = np.where(left_first[:, None], t[:, 2:4], t[:, 0:2])
    tol = cfg.board_edge_tol_frac * w
    planes: list[EdgePlane] = []
    active = np.ones(t.shape[0], bool)
    for k in range(max_planes):
        idx = np.flatnonzero(active)
        # Farther planes show fewer, smaller boards: one end less, looser tolerance.
        need = cfg.board_min_inliers if k == 0 else max(cfg.board_min_inliers - 1, 2)
        tol_k = tol if k == 0 else 1.5 * tol
        ll, lm = _fit_edge(lefts[idx], tol_k, need)
        rl, rm = _fit_edge(rights[idx], tol_k, need)
        if ll is None or rl is None:
            break
        vp = np.cross(ll, rl)
        if abs(vp[2]) < 1e-12:
            break
        vp = vp / vp[2]
        # Ends on the edges' extensions beyond the vanishing point belong to no plane.
        lm &= lefts[idx, 1] > vp[1]
        rm &= rights[idx, 1] > vp[1]
        if min(lm.sum(), rm.sum()) < need or not (-w < vp[0] < 2 * w):
            break
        if planes and abs(vp[0] - planes[0].vp[0]) > cfg.board_vp_x_tol_frac * w:
            break       # Eq. 30: a rotated plane's vanishing point is above / below
        ys = np.concatenate([lefts[idx[lm], 1], rights[idx[rm], 1]])
        planes.append(EdgePlane(vp=vp, left=ll, right=rl, n_left=int(lm.sum()),
                                n_right=int(rm.sum()),
                                y_range=(float(ys.min()), float(ys.max()))))
        used = idx[lm | rm]
        active[used] = False
        # The next plane lies farther away: only boards above this plane's farthest end.
        active &= np.minimum(lefts[:, 1], rights[:, 1]) < ys.min() + tol
        if active.sum() < 2:
            break
    return planes

