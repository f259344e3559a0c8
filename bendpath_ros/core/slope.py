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
Candidate vanishing points are (a) the ``Psi`` of the bending surfaces (Eq. 32) and (b)
intersections of pairs of *free* receding segments (converging to no layout vanishing
point) from opposite sides of the MVP-VP3 vanishing line that meet on that line (the
orientation constraint Eq. 30: planes rotated about the VP2 axis have their vanishing
points on it).  (b) keeps the estimate alive where the bending angle projections are
hidden (a down-slope seen over its crest shows only its fence rails).  Every candidate
votes its ``G`` with its support (pixels of segment length; surfaces additionally weighted
by :attr:`SlopeConfig.surface_weight`), and the dominant slope is the centre of the
heaviest window of width :attr:`SlopeConfig.vote_window_rad` (support-weighted mode).
The frame counts as horizontal (``G = 0``) when that window holds less than
:attr:`SlopeConfig.min_support_px`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
    """Support-weighted mode of the candidates' slopes (see the module docstring).

    ``confidence = vp_confidence * s / (s + min_support_px)`` times the fraction of the
    vote in the winning window, ``s`` its support; a horizontal verdict for lack of
    sloped evidence gets half the VP confidence.
    """
    cfg = config or SlopeConfig()
    slope = np.asarray(candidates.slope, dtype=np.float64)
    weight = np.asarray(candidates.weight, dtype=np.float64)
    ok = np.isfinite(slope) & (np.abs(slope) <= cfg.max_abs_slope_rad) & (weight > 0)
    slope, weight = slope[ok], weight[ok]
    vp_conf = float(np.clip(vp_confidence, 0.0, 1.0))
    if slope.size == 0:
        return DominantSlope(0.0, motion_for_slope(0.0, cfg.dead_band_rad), 0.5 * vp_conf,
                             0.0, candidates)
    order = np.argsort(slope, kind='stable')
    s, wgt = slope[order], weight[order]
    csum = np.concatenate([[0.0], np.cumsum(wgt)])
    hi = np.searchsorted(s, s + cfg.vote_window_rad, side='right')
    win = csum[hi] - csum[np.arange(s.size)]
    best = int(np.argmax(win))
    return _finish(s, wgt, best, hi[best], float(win[best]), float(csum[-1]), vp_conf,
                   candidates, cfg)


def _finish(s, wgt, lo, hi, support, total, vp_conf, candidates, cfg) -> DominantSlope:
    if support < cfg.min_support_px:
        return DominantSlope(0.0, motion_for_slope(0.0, cfg.dead_band_rad), 0.5 * vp_conf,
                             support, candidates)
    g_hat = float(np.average(s[lo:hi], weights=wgt[lo:hi]))
    conf = vp_conf * support / (support + cfg.min_support_px) * support / max(total, 1e-9)
    return DominantSlope(g_hat, motion_for_slope(g_hat, cfg.dead_band_rad),
                         float(np.clip(conf, 0.0, 1.0)), support, candidates)
