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
   near it).  Without one, :func:`~bendpath_ros.core.slope_cues.verdict.vanishing_verdict`
   gives no verdict (no sloped vanishing point found is no evidence of a level world).
4. Texture gradient of the transverse boards (:func:`board_width_slope`, decides when it
   has evidence, :func:`with_board_width`): equal boards on one plane have an image width
   linear in their row that vanishes at that plane's horizon row, so the far boards'
   width line gives the far plane's ``Psi`` without its edges (which are the weak part:
   far kerbs and rails are seldom whole segments, ropes sag, bends shift them sideways).
   The band where the far boards are is re-detected at full resolution
   (:func:`far_band_segments`; they are 1-2 px thin).  A near plane that ends while its
   boards are still wide, with no far boards, ends at a crest: a hidden down-slope --
   unless the image shows the path continuing to the near plane's horizon
   (:func:`path_coverage`: path-coloured pixels across the width the near plane predicts
   there; far boards LSD misses do not hide the path's surface).  The far horizon row is
   turned into ``G`` with the focal prior (:attr:`SlopeConfig.width_focal_prior`).
5. Rise check (:func:`path_above_horizon`, :func:`without_unseen_rise`): a flat path ends
   at the near plane's vanishing row, a rising one continues above it (its vanishing line
   is higher, Eq. 30); an up-slope verdict with no path-coloured pixels above the near
   horizon becomes horizontal.

6. The path's outline (``core.path_outline``, beyond the paper) runs before step 4 and,
   where its width profile is clear, decides instead of steps 1-5.  Each step is a verdict
   of ``core.slope_cues``, where one arbitration makes the frame's decision.

The measurements behind these steps are in ``docs/experiments.md`` ("Eq. 32 consensus
and board widths").
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from bendpath_ros.core.bending import _geom as g
from bendpath_ros.core.lines import prepare_bgr
from bendpath_ros.core.types import (
    DEAD_BAND_RAD,
    MOTION_ACCELERATE,
    MOTION_BRAKE,
    MOTION_MAINTAIN,
)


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
    focal_px: float = field(default=0.0, metadata={
        'description': "the camera's focal length in pixels of the input image (fx of its "
                       'calibration, e.g. from camera_info); 0 = uncalibrated: estimated '
                       'from the vanishing points or the focal_frac prior',
        'range': (0.0, 1e5)})
    focal_frac: float = field(default=0.85, metadata={
        'description': 'focal length guess in units of max(H, W) when the vanishing points '
                       'do not determine it',
        'range': (0.1, 10.0)})
    dead_band_rad: float = field(default=DEAD_BAND_RAD, metadata={
        'description': "Table 3 'G -> 0': |G| below this (rad) is horizontal / maintain "
                       '(core.types.DEAD_BAND_RAD)',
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
    min_side_support_px: float = field(default=50.0, metadata={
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
    board_anchor: int = field(default=30, metadata={
        'description': 'the near board plane is hypothesised only from edge lines through '
                       'two of at most this many nearest board ends (0 = any pair)',
        'range': (0, 1000)})
    board_anchor_frac: float = field(default=0.5, metadata={
        'description': 'the nearest board ends for the near plane hypotheses are those in '
                       'the lower fraction of the rows all board ends span (0 = the '
                       'board_anchor nearest)',
        'range': (0.0, 1.0)})
    board_length_weighted: bool = field(default=True, metadata={
        'description': 'edge lines of the near board plane are scored by the summed length '
                       'of the boards whose ends they fit (near boards are long) instead of '
                       'their number'})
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
    far_lsd: bool = field(default=True, metadata={
        'description': "detect segments again at full resolution in the band of rows around "
                       "the near board plane's far end (far boards are 1-2 px thin)"})
    far_band_above_frac: float = field(default=0.15, metadata={
        'description': "far band: rows from this fraction of the height above the near "
                       "plane's vanishing point ...",
        'range': (0.0, 1.0)})
    far_band_below_frac: float = field(default=0.05, metadata={
        'description': '... to this fraction of the height below its farthest board',
        'range': (0.0, 1.0)})
    far_lsd_max_side: int = field(default=640, metadata={
        'description': 'far band: largest side (pixels) the band is detected at (larger '
                       'images are downscaled to it)',
        'range': (16, 8192)})
    width_min_px_frac: float = field(default=0.012, metadata={
        'description': 'board widths: least horizontal extent of a transverse segment, as a '
                       'fraction of the image width',
        'range': (0.0, 1.0)})
    width_row_tol_px: float = field(default=1.5, metadata={
        'description': 'board widths: transverse fragments whose rows differ by less than '
                       'this (pixels) are one board (merge_row_fragments)',
        'range': (0.0, 20.0)})
    width_min_cover: float = field(default=0.5, metadata={
        'description': 'board widths: merged fragments must cover this fraction of their '
                       'union extent',
        'range': (0.0, 1.0)})
    width_row_gap_px: float = field(default=2.0, metadata={
        'description': 'board widths: far boards lie at least this many rows above the near '
                       "plane's farthest board end",
        'range': (0.0, 1000.0)})
    width_max_ratio: float = field(default=0.95, metadata={
        'description': "board widths: far boards are narrower than this fraction of the near "
                       "plane's farthest board",
        'range': (0.1, 1.0)})
    width_lateral_frac: float = field(default=0.1, metadata={
        'description': "board widths: a far board's centre lies within half the anchor width "
                       "plus this fraction of the image width of the near path's centre "
                       '(bends shift the path sideways)',
        'range': (0.0, 2.0)})
    width_rel_tol: float = field(default=0.08, metadata={
        'description': "board widths: a far board supports a far plane's width line when "
                       'its width is within this relative tolerance (plus 1 px)',
        'range': (0.0, 1.0)})
    width_anchor_tol: float = field(default=0.3, metadata={
        'description': "board widths: the far width line meets the near plane's farthest "
                       'board width within this relative tolerance',
        'range': (0.0, 10.0)})
    width_min_support_px: float = field(default=250.0, metadata={
        'description': 'board widths: least length (pixels) of far boards voting in the '
                       'winning slope window',
        'range': (0.0, 1e5)})
    crest_min_width_frac: float = field(default=0.08, metadata={
        'description': 'crest: without far support, a near plane whose farthest board is '
                       'wider than this fraction of the image width ends at a crest '
                       '(hidden down-slope)',
        'range': (0.0, 1.0)})
    board_width_slopes: bool = field(default=False, metadata={
        'description': "board widths: a far plane's width line may decide a brake or "
                       'accelerate (off: the stage says level, after the Eq. 30 rise '
                       'check, or crest, or nothing)'})
    width_focal_prior: bool = field(default=True, metadata={
        'description': 'board widths: convert the far horizon row to G with the focal '
                       'prior focal_frac * max(H, W) instead of the vanishing-point focal '
                       'estimate (measured: smaller errors; the estimate is noisy)'})
    crest_probe_rows: tuple[float, float] = field(default=(0.2, 0.5), metadata={
        'description': "crest check: the rows probed for the path's continuation, as "
                       "fractions (lo, hi) of the way from the near plane's vanishing row "
                       'down to its farthest board'})
    crest_path_frac: float = field(default=0.8, metadata={
        'description': 'crest check: a crest is refuted when, in the probed rows, pixels '
                       'coloured like the near path (rather than like the ground beside it) '
                       'cover at least this fraction of the path width the near plane '
                       'predicts there (the path reaches its horizon: flat ahead); 0 = off',
        'range': (0.0, 10.0)})
    crest_min_contrast: float = field(default=12.0, metadata={
        'description': 'crest check: least colour distance (grey levels) between the near '
                       'path and the ground beside it for the check to decide',
        'range': (0.0, 255.0)})
    rise_probe_rows: tuple[float, float] = field(default=(0.1, 0.4), metadata={
        'description': "rise check: the rows probed above the near plane's vanishing row, "
                       'as fractions (lo, hi) of the distance from it down to its farthest '
                       'board'})
    rise_min_px: float = field(default=2.0, metadata={
        'description': 'rise check: an up-slope verdict is dropped (flat) when fewer '
                       'path-coloured pixels than this (median per probed row) lie above '
                       "the near plane's vanishing row near its column; 0 = off",
        'range': (0.0, 1e4)})


def motion_for_slope(slope_rad: float | None, dead_band_rad: float = DEAD_BAND_RAD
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
    """Focal length in pixels: the camera's, else a plausible estimate, else the prior.

    The camera's is ``SlopeConfig.focal_px`` when positive; the estimate is ``focal_px``
    (from the vanishing points) when within 0.2-10 x max(H, W); the prior is
    ``focal_frac * max(H, W)``.
    """
    cfg = config or SlopeConfig()
    if cfg.focal_px > 0:
        return float(cfg.focal_px)
    side = float(max(image_shape[0], image_shape[1], 1))
    if focal_px is not None and np.isfinite(focal_px) and 0.2 * side < focal_px < 10 * side:
        return float(focal_px)
    return cfg.focal_frac * side


def prior_focal(image_shape: tuple[int, int], config: SlopeConfig | None = None) -> float:
    """Focal length in pixels for stages that do not use the vanishing-point estimate.

    The camera's (``SlopeConfig.focal_px``) when it is known, else the uncalibrated prior
    ``focal_frac * max(H, W)``.

    >>> prior_focal((480, 640)), prior_focal((480, 640), SlopeConfig(focal_px=700.0))
    (544.0, 700.0)
    """
    cfg = config or SlopeConfig()
    if cfg.focal_px > 0:
        return float(cfg.focal_px)
    return cfg.focal_frac * float(max(image_shape[0], image_shape[1], 1))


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


def _fit_edge(points: np.ndarray, tol: float, min_inliers: int, anchor: int = 0,
              weights: np.ndarray | None = None) -> tuple[np.ndarray | None, np.ndarray]:
    """Robust line ``x = a y + b`` through ``(P, 2)`` points: best pair, then refit.

    ``anchor > 0``: only pairs of two of the first ``anchor`` points are hypotheses (the
    points come nearest first, and the near plane is the one the nearest boards lie on;
    many thin far boards, clustered in the image, must not capture it).  ``weights``
    ``(P,)``: the hypothesis score is the summed weight of its inliers (e.g. board
    lengths) instead of their count.  Returns the homogeneous line (or None) and the
    inlier mask.
    """
    n = points.shape[0]
    if n < min_inliers or n < 2:
        return None, np.zeros(n, bool)
    i, j = np.triu_indices(n, k=1)
    if anchor > 0:
        first = j < anchor
        i, j = i[first], j[first]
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
    wts = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    best = int(np.argmax(inl.astype(np.float64) @ wts))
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
                      config: SlopeConfig | None = None, max_planes: int = 2,
                      horizon_row: float | None = None) -> list[EdgePlane]:
    """Path planes from the ends of transverse boards (planks), nearest first.

    A plank path's boards are transverse segments (near-horizontal in the image: they
    converge to VP2) whose ends lie on the path's two edges; the edges of a plane
    converge to its vanishing point.  Where the edges themselves are ragged or faint
    (plank ends without kerb boards) they are no line segments, so the bending angle
    projections (board ``line_s`` + edge ``line_n``) are missing; the board ends still
    trace the edges.  Robust lines through the left ends and the right ends (best pair,
    then least squares) give one plane; the procedure repeats on the remaining ends
    farther up the image for the next (e.g. up-sloping) plane.

    ``horizon_row`` (e.g. the MVP's row of the vanishing point stage) bounds the rows from
    above for :attr:`SlopeConfig.board_anchor_frac` (clutter above the horizon would
    otherwise stretch the row range); without it the topmost board end does.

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
    blen = g.seg_len(t)
    tol = cfg.board_edge_tol_frac * w
    planes: list[EdgePlane] = []
    active = np.ones(t.shape[0], bool)
    for k in range(max_planes):
        idx = np.flatnonzero(active)
        # Farther planes show fewer, smaller boards: one end less, looser tolerance.
        need = cfg.board_min_inliers if k == 0 else max(cfg.board_min_inliers - 1, 2)
        tol_k = tol if k == 0 else 1.5 * tol
        anchor = cfg.board_anchor if k == 0 else 0
        if k == 0 and cfg.board_anchor_frac > 0:
            # Hypotheses from the nearest boards: those in the lower part of the rows the
            # board ends span (rows grow like 1 / depth, so the lower half is within about
            # twice the nearest board's depth, short of where a slope can start).
            rows = np.maximum(lefts[idx, 1], rights[idx, 1])
            top = rows.min()
            if horizon_row is not None and np.isfinite(horizon_row) and horizon_row < rows.max():
                top = max(top, float(horizon_row))
            cut = rows.max() - cfg.board_anchor_frac * (rows.max() - top)
            anchor = int(min(max(np.sum(rows >= cut), 2), cfg.board_anchor))
        wts = blen[idx] if cfg.board_length_weighted and k == 0 else None
        ll, lm = _fit_edge(lefts[idx], tol_k, need, anchor, wts)
        rl, rm = _fit_edge(rights[idx], tol_k, need, anchor, wts)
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



@dataclass(frozen=True)
class BoardWidthSlope:
    """The far plane's horizon from the widths of transverse boards (texture gradient).

    Attributes
    ----------
    slope_rad : float or None
        ``G`` of the far plane (rad, positive uphill), ``None`` without evidence.
    kind : str
        ``'far'`` (boards beyond the near plane voted), ``'crest'`` (the near plane ends
        wide and nothing continues: a down-slope hidden behind its crest; ``slope_rad`` is
        then the bound ``-delta``, the depression of the crest ray) or ``'none'``.
    horizon_row : float
        Row of the far plane's vanishing line (NaN for ``'crest'`` / ``'none'``).
    support : float
        Length (pixels) of the far boards voting within the winning window.
    crest_row, crest_width_px : float
        Row and image width of the near plane's farthest board (the anchor).
    """

    slope_rad: float | None
    kind: str
    horizon_row: float
    support: float
    crest_row: float
    crest_width_px: float


def _edge_x(line: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Column of the edge line ``(a, b, c)`` (``a x + b y + c = 0``) at rows ``y``."""
    return -(line[1] * y + line[2]) / (line[0] if abs(line[0]) > 1e-12 else 1e-12)


def merge_row_fragments(segments: np.ndarray, row_tol_px: float, min_cover: float
                        ) -> np.ndarray:
    """Merge transverse segments lying on one image row into whole boards.

    LSD breaks a board's gap line into fragments wherever the wood texture interrupts it,
    and a fragment is narrower than the board.  Segments are sorted by the row of their
    midpoint; consecutive ones less than ``row_tol_px`` apart that do not overlap in x by
    more than a quarter of the shorter one form one row group, whose
    union extent ``[min x, max x]`` is kept when the fragments cover at least ``min_cover``
    of it (two unrelated structures on one row leave a wide gap) and overlap little (at
    most 1.25 x the extent: overlapping fragments are different boards on neighbouring
    rows); any other group keeps its longest fragment.

    Parameters
    ----------
    segments : (N, 4) float array of near-horizontal segments.
    row_tol_px : float
    min_cover : float in [0, 1]

    Returns
    -------
    (M, 3) array of ``(row, x_left, x_right)``, M <= N.
    """
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    if seg.shape[0] == 0:
        return np.zeros((0, 3))
    y = 0.5 * (seg[:, 1] + seg[:, 3])
    x0 = np.minimum(seg[:, 0], seg[:, 2])
    x1 = np.maximum(seg[:, 0], seg[:, 2])
    order = np.argsort(y, kind='stable')
    y, x0, x1 = y[order], x0[order], x1[order]
    # A new group starts at a row jump or where a fragment overlaps its predecessor in x
    # (fragments of one board follow each other along the row; overlapping ones are
    # different boards on neighbouring rows or both edges of one gap).
    overlap = np.minimum(x1[1:], x1[:-1]) - np.maximum(x0[1:], x0[:-1])
    shorter = np.minimum(x1[1:] - x0[1:], x1[:-1] - x0[:-1])
    brk = (np.diff(y) > row_tol_px) | (overlap > 0.25 * shorter)
    start = np.concatenate([[0], np.flatnonzero(brk) + 1])
    lo = np.minimum.reduceat(x0, start)
    hi = np.maximum.reduceat(x1, start)
    cover = np.add.reduceat(x1 - x0, start)
    n = np.diff(np.concatenate([start, [y.size]]))
    row = np.add.reduceat(y * (x1 - x0), start) / np.maximum(cover, 1e-9)
    # Fragments of one board leave gaps but hardly overlap; overlapping ones are
    # different boards (or both edges of one gap) seen on neighbouring rows.
    whole = (cover >= min_cover * (hi - lo)) & (cover <= 1.25 * (hi - lo))
    # Rejected groups keep their longest fragment (the loop-free way: per-group argmax).
    out = np.stack([row, lo, hi], axis=1)
    if not whole.all():
        gid = np.repeat(np.arange(start.size), n)
        length = x1 - x0
        best = np.zeros(start.size, np.int64)
        rank = np.lexsort((length, gid))            # by group, then length
        last = np.concatenate([start[1:], [y.size]]) - 1
        best = rank[last]
        out[~whole] = np.stack([y[best], x0[best], x1[best]], axis=1)[~whole]
    return out


def _far_width_line(yf: np.ndarray, wf: np.ndarray, y_a: float, w_a: float,
                    cfg: SlopeConfig) -> tuple[float, float] | None:
    """Robust line ``w = a (y - y_h)`` through far boards ``(y_i, w_i)``: its horizon row.

    Hypotheses are the lines through pairs of far boards and through the anchor
    ``(y_a, w_a)`` (the near plane's farthest board, close to the crease) and one far board;
    a board supports a line when its width is within :attr:`SlopeConfig.width_rel_tol` of
    it (relative) plus one pixel.  The line must meet the near plane's width at the anchor
    row within :attr:`SlopeConfig.width_anchor_tol` (relative; the planes share the crease,
    the anchor is near it but may hold a few far boards already) and slope
    the right way (narrower farther).  The best-supported line is refitted by least squares
    on its supporters.  Returns ``(y_h, support_px)`` or None when the support is below
    :attr:`SlopeConfig.width_min_support_px`.
    """
    py = np.concatenate([[y_a], yf])
    pw = np.concatenate([[w_a], wf])
    n = py.size
    i, j = np.triu_indices(n, k=1)
    dy = py[j] - py[i]
    ok = np.abs(dy) > 1.0
    i, j, dy = i[ok], j[ok], dy[ok]
    if i.size == 0:
        return None
    a = (pw[j] - pw[i]) / dy
    b = pw[i] - a * py[i]
    at_anchor = a * y_a + b
    ok = (a > 0) & (np.abs(at_anchor - w_a) <= cfg.width_anchor_tol * w_a)
    a, b = a[ok], b[ok]
    if a.size == 0:
        return None
    pred = a[:, None] * yf[None, :] + b[:, None]
    inl = np.abs(wf[None, :] - pred) <= cfg.width_rel_tol * wf[None, :] + 1.0
    score = inl.astype(np.float64) @ wf
    best = int(np.argmax(score))
    if score[best] < cfg.width_min_support_px:
        return None
    m = inl[best]
    if m.sum() >= 2 and np.ptp(yf[m]) > 1.0:
        a1, b1 = np.polyfit(yf[m], wf[m], 1, w=np.sqrt(wf[m]))
    else:
        a1, b1 = a[best], b[best]
    if not a1 > 0:
        a1, b1 = a[best], b[best]
    return float(-b1 / a1), float(score[best])


def board_width_slope(segments: np.ndarray, near: EdgePlane, vp3: np.ndarray,
                      vp2: np.ndarray, image_shape: tuple[int, int],
                      focal_px: float | None, config: SlopeConfig | None = None,
                      image: np.ndarray | None = None) -> BoardWidthSlope:
    """Slope of the path ahead from the image widths of its transverse boards.

    Boards of equal physical width ``W_b`` lying on one plane ``n . X = d`` have image width
    ``w = f W_b / Z`` and ``1 / Z`` is affine in the image point, zero on the plane's
    vanishing line: for boards along the camera's x axis (VP2 at infinity) ``w(y)`` is
    linear in the board's row ``y`` and vanishes at the plane's horizon row.  Transverse
    segments are merged per row into whole boards (:func:`merge_row_fragments`, LSD breaks
    them).  The near plane's width at its farthest board ``(y_a, w_a)`` comes from its
    edges (``near``, :func:`board_edge_planes`), scaled by the median ratio of its own
    boards' widths to the edge distance (board ends jitter, kerbs).  The far plane shares
    the crease with it: the boards above ``y_a`` (narrower than ``width_max_ratio * w_a``,
    centred within ``w_a / 2 + width_lateral_frac * W`` of the near path's centre, at most
    ``far_band_above_frac * H`` above the near vanishing point: canopy edges and the
    treeline are higher) get a
    robust line :func:`_far_width_line` whose zero is the far plane's horizon row; the
    point of that row on the MVP-VP3 line is its ``Psi`` (Eq. 30, 32) and ``G`` follows
    from :func:`surface_slopes` against the near plane's vanishing point.

    Without such a line, a near plane whose farthest board is still wider than
    :attr:`SlopeConfig.crest_min_width_frac` of the image width ends at a crest: a
    down-slope steeper than the depression ``delta`` of the crest ray below the near plane
    hides itself, so ``G = -delta`` (a bound, ``kind = 'crest'``) -- unless ``image`` is
    given and the path visibly continues to the near plane's horizon
    (:func:`path_coverage` >= :attr:`SlopeConfig.crest_path_frac`: flat ahead, its far
    boards merely too thin for LSD).  Otherwise ``kind = 'none'`` (no evidence).
    ``G`` uses the focal prior ``focal_frac * max(H, W)`` when
    :attr:`SlopeConfig.width_focal_prior` (the default; measured more accurate than the
    vanishing-point estimate on the generated scenes).

    Parameters
    ----------
    segments : (N, 4) float array
    near : EdgePlane, the near board plane.
    vp3, vp2 : (3,) homogeneous vertical and transverse vanishing points.
    image_shape : (H, W)
    focal_px : estimated focal length or None (:func:`focal_length`).
    config : SlopeConfig, optional
    image : (H, W) or (H, W, C) array, optional
        The frame, for the crest check (without it a crest is never refuted).

    Returns
    -------
    BoardWidthSlope
    """
    cfg = config or SlopeConfig()
    w = image_shape[1]
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    mvp = np.asarray(near.vp, dtype=np.float64)
    y_hn = float(mvp[1] / mvp[2])
    y_a = float(near.y_range[0])
    none = BoardWidthSlope(None, 'none', float('nan'), 0.0, y_a, 0.0)
    if seg.shape[0] == 0 or not y_a > y_hn:
        return none
    ang = np.arctan2(seg[:, 3] - seg[:, 1], seg[:, 2] - seg[:, 0]) % np.pi
    tilt = np.minimum(ang, np.pi - ang)
    boards = merge_row_fragments(seg[tilt < cfg.board_max_tilt_rad], cfg.width_row_tol_px,
                                 cfg.width_min_cover)
    wb = boards[:, 2] - boards[:, 1]
    boards = boards[wb >= cfg.width_min_px_frac * w]
    yb, wb, xb = boards[:, 0], boards[:, 2] - boards[:, 1], 0.5 * (boards[:, 1] + boards[:, 2])
    vline = np.cross(mvp, np.asarray(vp3, float))
    wn = _edge_x(near.right, yb) - _edge_x(near.left, yb)
    in_near = (yb >= y_a) & (yb <= near.y_range[1]) & (wn > 0)
    ratio = wb[in_near] / np.maximum(wn[in_near], 1e-9)
    ratio = ratio[(ratio > 0.6) & (ratio < 1.4)]
    k = float(np.median(ratio)) if ratio.size else 1.0
    w_a = k * float(_edge_x(near.right, np.array([y_a]))[0]
                    - _edge_x(near.left, np.array([y_a]))[0])
    if not w_a > 0:
        return none
    x_a = 0.5 * float(_edge_x(near.right, np.array([y_a]))[0]
                      + _edge_x(near.left, np.array([y_a]))[0])
    no_far = BoardWidthSlope(None, 'none', float('nan'), 0.0, y_a, w_a)
    # Far boards lie in the far band (rows above the near vanishing point by at most
    # far_band_above_frac of the height: canopy edges and the treeline are higher up).
    far = ((yb < y_a - cfg.width_row_gap_px) & (wb < cfg.width_max_ratio * w_a)
           & (yb > y_hn - cfg.far_band_above_frac * image_shape[0])
           & (np.abs(xb - x_a) <= 0.5 * w_a + cfg.width_lateral_frac * w))
    yf, wf = yb[far], wb[far]
    f = focal_length(image_shape, None if cfg.width_focal_prior else focal_px, cfg)

    def _slopes(rows: np.ndarray) -> np.ndarray:
        horiz = np.stack([np.zeros_like(rows), np.ones_like(rows), -rows], axis=1)
        psi = np.cross(vline[None, :], horiz)
        return surface_slopes(psi, mvp, vp2, image_shape, f, cfg)

    if yf.size:
        order = np.argsort(-wf, kind='stable')[:cfg.max_boards]
        fit = _far_width_line(yf[order], wf[order], y_a, w_a, cfg)
        if fit is not None:
            row, support = fit
            g_hat = float(_slopes(np.array([row]))[0])
            if np.isfinite(g_hat) and abs(g_hat) <= cfg.max_abs_slope_rad:
                return BoardWidthSlope(g_hat, 'far', row, support, y_a, w_a)
    if w_a >= cfg.crest_min_width_frac * w:
        delta = float(_slopes(np.array([y_a]))[0])
        if delta < -cfg.dead_band_rad:
            if image is not None and cfg.crest_path_frac > 0:
                cov = path_coverage(image, near, y_a, cfg)
                if cov is not None and cov >= cfg.crest_path_frac:
                    return no_far       # the path reaches its horizon: no crest
            return BoardWidthSlope(delta, 'crest', float('nan'), 0.0, y_a, w_a)
    return no_far


def _path_colours(image: np.ndarray, near: EdgePlane, y_a: float, cfg: SlopeConfig
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Image as float BGR ``(H, W, 3)`` and the near path's and the ground's mean colours.

    Any image the pipeline takes (grey, BGRA, uint16; :func:`~.lines.prepare_bgr`).
    Path: between the near plane's edges (inner 80 %), the rows from its farthest board
    ``y_a`` a quarter of the way down to the image bottom; ground: 0.1 to 0.6 path widths
    outside each edge on the same rows.  None when degenerate or when the two differ by
    less than :attr:`SlopeConfig.crest_min_contrast`.
    """
    # as BGR: a grey frame and the same frame with three equal channels are one image
    # (the colour distance of one channel would be sqrt(3) smaller)
    img = prepare_bgr(image)[0].astype(np.float32)
    h, w = img.shape[0], img.shape[1]
    ref1 = int(min(h, np.ceil(y_a + 0.25 * (h - y_a))))
    if not (0 <= y_a < h - 2 and ref1 > int(np.ceil(y_a)) + 1):
        return None
    cols = np.arange(w, dtype=np.float64)
    yr = np.arange(int(np.ceil(y_a)), ref1, dtype=np.float64)
    xl, xr = _edge_x(near.left, yr), _edge_x(near.right, yr)
    pw = xr - xl
    inner = ((cols[None, :] > xl[:, None] + 0.1 * pw[:, None])
             & (cols[None, :] < xr[:, None] - 0.1 * pw[:, None]))
    side = (((cols[None, :] < xl[:, None] - 0.1 * pw[:, None])
             & (cols[None, :] > xl[:, None] - 0.6 * pw[:, None]))
            | ((cols[None, :] > xr[:, None] + 0.1 * pw[:, None])
               & (cols[None, :] < xr[:, None] + 0.6 * pw[:, None])))
    if inner.sum() < 4 or side.sum() < 4:
        return None
    band = img[yr.astype(np.int64)]
    c_path = band[inner].mean(axis=0)
    c_ground = band[side].mean(axis=0)
    if float(np.linalg.norm(c_path - c_ground)) < cfg.crest_min_contrast:
        return None
    return img, c_path, c_ground


def _path_like_rows(image: np.ndarray, near: EdgePlane, y_a: float,
                    fracs: tuple[float, float], cfg: SlopeConfig
                    ) -> tuple[np.ndarray, np.ndarray] | None:
    """Which pixels of the rows ``y_h + f (y_a - y_h)``, ``f`` in ``fracs``, look like path.

    ``y_h`` is the near plane's vanishing row; a pixel is path-like when it is nearer the
    path colour of :func:`_path_colours` than the ground colour.  Returns ``(like, rows)``
    (``(R, W)`` bool, ``(R,)`` int) or None without colour contrast or when the rows fall
    outside the image.
    """
    ref = _path_colours(image, near, y_a, cfg)
    if ref is None:
        return None
    img, c_path, c_ground = ref
    y_h = float(near.vp[1] / near.vp[2])
    r0 = int(np.ceil(y_h + fracs[0] * (y_a - y_h)))
    r1 = int(np.floor(y_h + fracs[1] * (y_a - y_h)))
    if not 0 <= r0 <= r1 < img.shape[0]:
        return None
    probe = img[r0:r1 + 1]
    like = np.linalg.norm(probe - c_path, axis=2) < np.linalg.norm(probe - c_ground, axis=2)
    return like, np.arange(r0, r1 + 1)


def path_above_horizon(image: np.ndarray, near: EdgePlane, y_a: float,
                       config: SlopeConfig | None = None) -> float | None:
    """Path-coloured pixels per row just above the near plane's vanishing row.

    A flat path ends at the near plane's vanishing row ``y_h`` and a down-slope below it;
    only a path rising ahead (its vanishing line is higher, Eq. 30) shows its surface above
    ``y_h``.  Probed: the rows :attr:`SlopeConfig.rise_probe_rows` of the distance
    ``y_a - y_h`` above ``y_h``, columns within :attr:`SlopeConfig.width_lateral_frac` of
    the image width of the vanishing point's column; path-like as in
    :func:`path_coverage` (colours from :func:`_path_colours`).

    Rows that are path-like also beyond twice that window (haze, a treeline band of the
    path's colour) are background and left out.

    Returns
    -------
    float or None
        Median over the probed rows of the number of path-like pixels; None without
        contrast or rows, or when over half the rows are background (no evidence).
    """
    cfg = config or SlopeConfig()
    lo, hi = cfg.rise_probe_rows
    probed = _path_like_rows(image, near, y_a, (-hi, -lo), cfg)
    if probed is None:
        return None
    like, _ = probed
    w = like.shape[1]
    dx = np.abs(np.arange(w, dtype=np.float64) - float(near.vp[0] / near.vp[2]))
    win = dx <= cfg.width_lateral_frac * w
    out = dx > 2.0 * cfg.width_lateral_frac * w
    # A row coloured like the path far outside the window too is background (haze, a
    # treeline band), not the path: such rows are no evidence either way.
    local = like[:, out].mean(axis=1) < 0.5 if out.any() else np.ones(like.shape[0], bool)
    if local.sum() < 0.5 * like.shape[0]:
        return None
    return float(np.median(like[local][:, win].sum(axis=1)))


def without_unseen_rise(dom: DominantSlope, above_px: float | None,
                        config: SlopeConfig | None = None) -> DominantSlope:
    """Drop an up-slope verdict when no path is seen above the near horizon.

    ``above_px`` from :func:`path_above_horizon`; below :attr:`SlopeConfig.rise_min_px`
    an up-slope ``dom`` becomes horizontal (``maintain``, same confidence); anything else
    (None: no evidence, down-slopes, flat) is returned unchanged.
    """
    cfg = config or SlopeConfig()
    if (dom.slope_rad is None or dom.slope_rad <= cfg.dead_band_rad or above_px is None
            or cfg.rise_min_px <= 0 or above_px >= cfg.rise_min_px):
        return dom
    return replace(dom, slope_rad=0.0, motion=motion_for_slope(0.0, cfg.dead_band_rad))


def path_coverage(image: np.ndarray, near: EdgePlane, y_a: float,
                  config: SlopeConfig | None = None) -> float | None:
    """How much of the path the near plane predicts above its farthest board looks like path.

    On a flat path the surface continues up to the near plane's vanishing row ``y_h``: at a
    row ``y`` between ``y_h`` and the farthest board row ``y_a`` the path is about
    ``w_a (y - y_h) / (y_a - y_h)`` wide even where its boards are too thin for LSD.  Over a
    crest the ground beyond is hidden below the line of sight (a visible down-slope ends at
    its own, lower, vanishing row), so those rows show what lies behind.  The reference
    colours are the near path's (between its edges, the rows from ``y_a`` a quarter of the
    way down to the image bottom, inner 80 %) and the ground's beside it (from 0.1 to 0.6
    path widths outside each edge, same rows); a probed pixel is path-like when it is
    nearer the path colour.  Probed: the rows :attr:`SlopeConfig.crest_probe_rows` of the
    way from ``y_h`` down to ``y_a``, columns within half the predicted width plus
    :attr:`SlopeConfig.width_lateral_frac` of the image width of the path centre (a bend
    shifts the path sideways).

    Parameters
    ----------
    image : (H, W) or (H, W, C) array.
    near : EdgePlane, the near board plane.
    y_a : float, row of its farthest board.
    config : SlopeConfig, optional

    Returns
    -------
    float or None
        Median over the probed rows of (path-like pixels / predicted path width); None
        when the reference colours differ by less than
        :attr:`SlopeConfig.crest_min_contrast` or the rows are degenerate (no evidence).
    """
    cfg = config or SlopeConfig()
    probed = _path_like_rows(image, near, y_a, cfg.crest_probe_rows, cfg)
    if probed is None:
        return None
    like, rows = probed
    w = like.shape[1]
    cols = np.arange(w, dtype=np.float64)
    # Probed rows above y_a: the predicted path and the lateral window around it.
    yp = rows.astype(np.float64)
    xl, xr = _edge_x(near.left, yp), _edge_x(near.right, yp)
    pw = np.maximum(xr - xl, 1.0)
    half = 0.5 * pw + cfg.width_lateral_frac * w
    xc = 0.5 * (xl + xr)
    win = np.abs(cols[None, :] - xc[:, None]) <= half[:, None]
    return float(np.median((like & win).sum(axis=1) / pw))


def far_band_segments(image: np.ndarray, near: EdgePlane, config: SlopeConfig | None = None
                      ) -> np.ndarray:
    """Segments ``(N, 4)`` (full-image coordinates) of the band where the path ahead is seen.

    The pipeline's line detection works on a subsampled image (LSD scale < 1); the boards
    of the path beyond the near plane are 1-2 pixels thin there and vanish.  The band from
    :attr:`SlopeConfig.far_band_above_frac` of the height above the near plane's vanishing
    row down to :attr:`SlopeConfig.far_band_below_frac` below its farthest board is
    detected again with LSD at scale 1 (no refinement), downscaled to at most
    :attr:`SlopeConfig.far_lsd_max_side`.  Returns ``(0, 4)`` when disabled or degenerate.
    """
    from bendpath_ros.core.lines import LineConfig, detect_segments

    cfg = config or SlopeConfig()
    h = int(image.shape[0])
    if not cfg.far_lsd or h < 8:
        return np.zeros((0, 4))
    y_vp = float(near.vp[1] / near.vp[2])
    y0 = int(np.clip(np.floor(y_vp - cfg.far_band_above_frac * h), 0, h - 1))
    y1 = int(np.clip(np.ceil(near.y_range[0] + cfg.far_band_below_frac * h), y0 + 8, h))
    crop = image[y0:y1]
    if crop.shape[0] < 8 or crop.shape[1] < 8:
        return np.zeros((0, 4))
    side = int(np.clip(max(crop.shape[0], crop.shape[1]), 32, cfg.far_lsd_max_side))
    seg = detect_segments(np.ascontiguousarray(crop),
                          LineConfig(max_side=side, lsd_scale=1.0, min_length=4.0,
                                     lsd_refine=False, refine_segments=0))
    seg = seg.copy()
    seg[:, [1, 3]] += y0
    return seg


def with_board_width(dom: DominantSlope, bw: BoardWidthSlope, vp_confidence: float,
                     config: SlopeConfig | None = None) -> DominantSlope:
    """Let the board-width cue decide when it has evidence, else keep ``dom``.

    ``'far'``: ``G`` of the far boards' horizon, confidence
    ``vp_confidence * s / (s + width_min_support_px)``; ``'crest'``: the bound ``-delta``
    with half the VP confidence; ``'none'``: ``dom`` unchanged (Eq. 32 consensus).
    """
    cfg = config or SlopeConfig()
    if bw.kind == 'none' or bw.slope_rad is None:
        return dom
    vp_conf = float(np.clip(vp_confidence, 0.0, 1.0))
    if bw.kind == 'far':
        conf = vp_conf * bw.support / (bw.support + max(cfg.width_min_support_px, 1e-9))
    else:
        conf = 0.5 * vp_conf
    g_hat = float(bw.slope_rad)
    if abs(g_hat) <= cfg.dead_band_rad:
        g_hat = 0.0
    return DominantSlope(g_hat, motion_for_slope(g_hat, cfg.dead_band_rad),
                         float(np.clip(conf, 0.0, 1.0)), float(bw.support), dom.candidates)
