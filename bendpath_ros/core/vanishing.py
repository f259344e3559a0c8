"""Uncalibrated Manhattan vanishing points, LVP = [MVP; VP2; VP3] (Eq. 2, Section 3.1).

The paper cites a detector [8] without details; this module uses a training-free,
intrinsics-free estimator built from well-known pieces:

1. **Hypotheses** -- intersections of pairs of segments (Eq. 13, homogeneous, so parallel
   segments give points at infinity): every pair of the ``hyp_top_segments`` longest,
   plus ``hyp_random_pairs`` pairs drawn (seeded) with probability proportional to length.
2. **Consensus** -- each hypothesis is scored by the length-weighted support of the
   segments it explains, with an *angular* residual: the angle theta between a segment
   and the line from its midpoint to the hypothesis (independent of the distance of the
   point, so points at infinity are scored like finite ones).  Weight
   ``length * max(0, 1 - (sin theta / sin theta_t)^2)``.
3. **Distinct candidates** -- greedy suppression of hypotheses whose inliers overlap an
   already chosen one.
4. **Manhattan triplet** -- for every pair of candidates the orthogonality of their
   directions with the principal point at the image centre gives the focal length,
   ``f^2 = -(v1 - c) . (v2 - c)`` (w-weighted for homogeneous points); when a point is at
   (or near) infinity the pair does not determine f and the prior focal lengths
   ``focal_prior`` are tried instead, keeping those that leave the pair orthogonal within
   ``orthogonality_tol_deg``.  The third point is completed as ``d3 = d1 x d2`` and the
   triplet that explains the most segment length wins.  Triplets without a direction
   within ``max_vertical_tilt_deg`` of the image vertical are rejected (a ground robot's
   camera is not tilted by more than that) and the others are softly down-weighted by
   their tilt (``vertical_prior``), which keeps VP3 upright in scenes without Manhattan
   structure (forest frames) without costing accuracy on Manhattan ones.
5. **Refinement** -- each point is re-estimated by least squares on its inliers
   (homogeneous, smallest eigenvector of ``sum w l l^T`` with unit-normal lines and IRLS
   weights ``length / |m - v|^2`` so the residual is the sine of the angle), a few times;
   a point with too few inliers is re-completed from the other two.

No 1-D search over the focal length (principal point at the centre): the focal length
is not what limits the accuracy here, the precision of the segments is (hence the
sub-pixel re-fit in :mod:`.lines`; docs/experiments.md, "Moved from the code").

Roles: VP3 is the point whose direction (with the estimated focal length) is closest to
the image vertical, MVP the one of the other two closest to the image centre (with the
principal point at the centre this is the same as the smallest angle to the optical
axis), VP2 the remaining one.

Confidence: ``min(1, E / full_confidence_explained) * min(1, (n2 - min_inliers + 1) /
full_confidence_inliers)`` with E the fraction of segment length explained by the three
points and n2 the inlier count of the second best supported one (one supported direction
is not a Manhattan frame); when only one direction is found the frame is completed around
it with the median prior focal length and the confidence is at most 0.25.  With no
structure at all the result is the default guess (MVP at the image centre, VP2 horizontal
and VP3 vertical at infinity) with confidence 0.  Per-point support is
``np.bincount(segment_vp[segment_vp >= 0])``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from bendpath_ros.core.lines import normalize_points, segment_lengths
from bendpath_ros.core.types import VanishingPoints

__all__ = ['VanishingConfig', 'estimate_vanishing_points', 'angular_residuals',
           'default_vanishing_points', 'vp_directions']


@dataclass(frozen=True)
class VanishingConfig:
    """Parameters of :func:`estimate_vanishing_points` (tolerances in degrees)."""

    max_segments: int = field(default=300, metadata={
        'description': 'only the longest segments are used for estimation (time bound)',
        'range': (2, 5000)})
    score_segments: int = field(default=150, metadata={
        'description': 'hypotheses are scored on this many longest segments (time bound); '
                       'refinement and labels use all max_segments',
        'range': (2, 5000)})
    hyp_top_segments: int = field(default=24, metadata={
        'description': 'all pairs of this many longest segments become hypotheses',
        'range': (2, 200)})
    hyp_random_pairs: int = field(default=300, metadata={
        'description': 'extra hypotheses from length-weighted random pairs (seeded)',
        'range': (0, 5000)})
    seed: int = field(default=0, metadata={
        'description': 'seed of the random pair sampler (results are deterministic)',
        'range': (0, 2**31 - 1)})
    hypothesis_angle_deg: float = field(default=2.0, metadata={
        'description': 'angular residual theta_t of the consensus kernel, degrees',
        'range': (0.1, 20.0)})
    inlier_angle_deg: float = field(default=1.5, metadata={
        'description': 'a segment supports a vanishing point when the angle between it and '
                       'the line from its midpoint to the point is below this, degrees',
        'range': (0.1, 20.0)})
    max_candidates: int = field(default=12, metadata={
        'description': 'distinct hypotheses kept for the Manhattan triplet search',
        'range': (2, 64)})
    overlap_suppress: float = field(default=0.5, metadata={
        'description': 'a hypothesis is suppressed when this fraction of its inlier length '
                       'is shared with a stronger chosen one',
        'range': (0.0, 1.0)})
    focal_min: float = field(default=0.3, metadata={
        'description': 'smallest plausible focal length, in units of max(H, W)',
        'range': (0.05, 10.0)})
    focal_max: float = field(default=3.0, metadata={
        'description': 'largest plausible focal length, in units of max(H, W)',
        'range': (0.1, 50.0)})
    focal_prior: tuple[float, ...] = field(default=(0.7, 1.0, 1.4), metadata={
        'description': 'focal lengths (units of max(H, W)) tried when a pair of points does '
                       'not determine f (a point at infinity)'})
    orthogonality_tol_deg: float = field(default=5.0, metadata={
        'description': 'tolerance on 90 degrees between two directions under a prior focal',
        'range': (0.1, 45.0)})
    max_vertical_tilt_deg: float = field(default=40.0, metadata={
        'description': 'a Manhattan triplet needs a direction within this angle of the image '
                       'vertical (camera roll/pitch bound)',
        'range': (0.0, 90.0)})
    length_power: float = field(default=1.0, metadata={
        'description': 'least-squares weight of a segment is length**length_power (2 = '
                       'inverse angular variance of a segment with pixel-noise endpoints)',
        'range': (0.0, 3.0)})
    inlier_px: float = field(default=0.0, metadata={
        'description': 'refinement inliers also need the endpoint distance (length / 2) * '
                       'sin(theta) below this many pixels (0 = angle only); never tighter '
                       'than 0.25 degrees',
        'range': (0.0, 20.0)})
    vertical_prior: float = field(default=0.3, metadata={
        'description': 'soft preference for an upright camera: a triplet score is multiplied '
                       'by 1 - vertical_prior * (tilt / max_vertical_tilt_deg)^2',
        'range': (0.0, 1.0)})
    refine_iterations: int = field(default=2, metadata={
        'description': 'least-squares refinement rounds on the inliers',
        'range': (0, 20)})
    min_inliers: int = field(default=3, metadata={
        'description': 'a point with fewer inlier segments is completed from the other two',
        'range': (2, 100)})
    full_confidence_inliers: int = field(default=12, metadata={
        'description': 'inliers of the second best supported point for confidence 1',
        'range': (1, 1000)})
    full_confidence_explained: float = field(default=0.5, metadata={
        'description': 'fraction of segment length explained for confidence 1',
        'range': (0.01, 1.0)})
    max_extra_vps: int = field(default=3, metadata={
        'description': 'non-Manhattan vanishing points appended to vps (bending structures)',
        'range': (0, 16)})
    extra_min_inliers: int = field(default=5, metadata={
        'description': 'inliers needed by a non-Manhattan vanishing point',
        'range': (2, 1000)})

    def __post_init__(self) -> None:
        if not 0 < self.focal_min < self.focal_max:
            raise ValueError('need 0 < focal_min < focal_max')
        if not self.focal_prior or min(self.focal_prior) <= 0:
            raise ValueError('focal_prior must hold positive focal lengths')
        if self.max_segments < 2 or self.hyp_top_segments < 2 or self.max_candidates < 2:
            raise ValueError('max_segments, hyp_top_segments, max_candidates must be >= 2')


# --------------------------------------------------------------------------- helpers

def _check_shape(image_shape) -> tuple[int, int]:
    try:
        h, w = int(image_shape[0]), int(image_shape[1])
    except (TypeError, IndexError, ValueError) as exc:
        raise ValueError(f'image_shape must be (H, W[, C]), got {image_shape!r}') from exc
    if h <= 0 or w <= 0:
        raise ValueError(f'image_shape must be positive, got {image_shape!r}')
    return h, w


def _normaliser(h: int, w: int) -> np.ndarray:
    """Similarity T mapping pixels to centred coordinates in units of max(H, W)."""
    s = float(max(h, w))
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    return np.array([[1 / s, 0, -cx / s], [0, 1 / s, -cy / s], [0, 0, 1.0]])


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 0, v / np.where(n > 0, n, 1), v)


def angular_residuals(vps: np.ndarray, midpoints: np.ndarray,
                      directions: np.ndarray) -> np.ndarray:
    """Sine of the angle between each segment and the line from its midpoint to each point.

    Parameters
    ----------
    vps : (K, 3) homogeneous points (any scale, finite or at infinity)
    midpoints : (N, 2) segment midpoints, same coordinate frame
    directions : (N, 2) unit segment directions

    Returns
    -------
    (K, N) array in [0, 1]; 1 where the point coincides with the midpoint (undefined).
    """
    mid = np.asarray(midpoints, dtype=np.float64).reshape(-1, 2)
    u = np.asarray(directions, dtype=np.float64).reshape(-1, 2)
    lines = np.stack([-u[:, 1], u[:, 0], u[:, 1] * mid[:, 0] - u[:, 0] * mid[:, 1]], 1)
    return np.sqrt(_sin2(np.asarray(vps, dtype=np.float64).reshape(-1, 3), lines,
                         _mid_quadric(mid)))


def _mid_quadric(mid: np.ndarray) -> np.ndarray:
    """``(N, 4)`` rows ``[1, -2 m_x, -2 m_y, |m|^2]`` so that ``|v_xy - v_w m|^2`` is a dot."""
    return np.stack([np.ones(len(mid)), -2 * mid[:, 0], -2 * mid[:, 1],
                     mid[:, 0] ** 2 + mid[:, 1] ** 2], axis=1)


def _sin2(v: np.ndarray, lines: np.ndarray, mq: np.ndarray) -> np.ndarray:
    """Squared sine of the angular residual, ``(K, N)``, as two matrix products.

    With unit-normal lines ``l_i`` through the segments, ``l_i . v`` equals the cross
    product of the segment direction with ``v_xy - v_w m_i``, so ``sin^2 theta =
    (l_i . v)^2 / |v_xy - v_w m_i|^2``; both are BLAS products instead of broadcasts.
    """
    c = v @ lines.T
    vq = np.stack([v[:, 0] ** 2 + v[:, 1] ** 2, v[:, 0] * v[:, 2], v[:, 1] * v[:, 2],
                   v[:, 2] ** 2], axis=1)
    nt2 = vq @ mq.T
    ok = nt2 > 1e-18 * np.maximum(1.0, np.sum(v * v, axis=1))[:, None]
    with np.errstate(divide='ignore', invalid='ignore'):
        s2 = np.where(ok, c * c / np.where(ok, nt2, 1.0), 1.0)
    return np.minimum(s2, 1.0)


def vp_directions(vps: np.ndarray, focal: float) -> np.ndarray:
    """Return unit camera directions ``(x, y, f w)`` of centred, normalised points."""
    v = np.asarray(vps, dtype=np.float64).reshape(-1, 3)
    return _unit(np.stack([v[:, 0], v[:, 1], focal * v[:, 2]], axis=1))


def _from_directions(d: np.ndarray, focal: float) -> np.ndarray:
    """Inverse of :func:`vp_directions` (unit-norm homogeneous, centred coordinates)."""
    d = np.asarray(d, dtype=np.float64).reshape(-1, 3)
    return _unit(np.stack([d[:, 0], d[:, 1], d[:, 2] / focal], axis=1))


def _to_pixels(v_norm: np.ndarray, t: np.ndarray) -> np.ndarray:
    # inverse of the similarity of _normaliser: scale s, offset c
    v = np.asarray(v_norm, float).reshape(-1, 3)
    s = 1.0 / t[0, 0]
    px = np.stack([s * v[:, 0] - t[0, 2] * s * v[:, 2], s * v[:, 1] - t[1, 2] * s * v[:, 2],
                   v[:, 2]], axis=1)
    return normalize_points(px)


def default_vanishing_points(image_shape, n_segments: int = 0) -> VanishingPoints:
    """Return the "not enough evidence" guess: MVP at the centre, VP2 horizontal, VP3 vertical."""
    h, w = _check_shape(image_shape)
    mvp = np.array([(w - 1) / 2.0, (h - 1) / 2.0, 1.0])
    vp2 = np.array([1.0, 0.0, 0.0])
    vp3 = np.array([0.0, 1.0, 0.0])
    return VanishingPoints(mvp=mvp, vp2=vp2, vp3=vp3, vps=np.stack([mvp, vp2, vp3]),
                           segment_vp=np.full(n_segments, -1, dtype=np.int64),
                           confidence=0.0, focal_px=None)


def _consensus_kernel(v: np.ndarray, lines: np.ndarray, mq: np.ndarray, length: np.ndarray,
                      st2: float) -> np.ndarray:
    """``length * max(0, 1 - sin^2 theta / sin^2 theta_t)``, ``(K, N)``, computed in place.

    Same residual as :func:`_sin2`; a point exactly on a segment's midpoint (undefined
    angle) is not supported by it (``+1e-30`` keeps the ratio finite and large only when
    the line does not pass through the point).
    """
    c = v @ lines.T
    np.square(c, out=c)
    vq = np.stack([v[:, 0] ** 2 + v[:, 1] ** 2, v[:, 0] * v[:, 2], v[:, 1] * v[:, 2],
                   v[:, 2] ** 2], axis=1)
    den = vq @ mq.T
    den *= v.dtype.type(st2)
    den += v.dtype.type(1e-30)
    np.divide(c, den, out=c)
    np.subtract(v.dtype.type(1.0), c, out=c)
    np.maximum(c, 0, out=c)
    c *= length[None, :]
    return c


def _refit(lines: np.ndarray, mid: np.ndarray, length: np.ndarray, v0: np.ndarray,
           mask: np.ndarray, power: float = 1.0) -> np.ndarray:
    """IRLS least-squares re-estimate of several points at once.

    ``lines`` (N, 3) unit-normal lines, ``v0`` (K, 3) current points, ``mask`` (K, N)
    inliers.  Minimises ``sum_i w_i (l_i . v)^2`` with ``w_i = length_i / |v_xy - v_w m_i|^2``
    (so each term is the squared sine of the angular residual), over unit ``v``.
    """
    tx = v0[:, 0, None] - v0[:, 2, None] * mid[None, :, 0]
    ty = v0[:, 1, None] - v0[:, 2, None] * mid[None, :, 1]
    d2 = np.maximum(tx * tx + ty * ty, 1e-12)
    lw = length if power == 1.0 else length ** power
    wgt = np.where(mask, lw[None, :] / d2, 0.0)
    a = (lines.T[None, :, :] * wgt[:, None, :]) @ lines     # (K, 3, 3) = sum w l l^T
    _, vecs = np.linalg.eigh(a)
    v = vecs[:, :, 0]
    # keep the sign of the previous estimate (homogeneous points are sign-free anyway)
    return v * np.where(np.sum(v * v0, axis=1, keepdims=True) < 0, -1.0, 1.0)


def _focal_from_pair(va: np.ndarray, vb: np.ndarray) -> np.ndarray:
    """``f^2 = -(x_a x_b + y_a y_b) / (w_a w_b)`` (centred coordinates), NaN if undefined."""
    num = -(va[..., 0] * vb[..., 0] + va[..., 1] * vb[..., 1])
    den = va[..., 2] * vb[..., 2]
    with np.errstate(divide='ignore', invalid='ignore'):
        f2 = num / den
    return np.where((np.abs(den) > 1e-12) & (f2 > 0), np.sqrt(np.abs(f2)), np.nan)


def _complete_third(va: np.ndarray, vb: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Third Manhattan point ``d3 = d_a x d_b`` back in centred homogeneous coordinates."""
    f = np.asarray(f, dtype=np.float64)[..., None]
    da = np.concatenate([va[..., :2], f * va[..., 2:3]], axis=-1)
    db = np.concatenate([vb[..., :2], f * vb[..., 2:3]], axis=-1)
    d3 = np.cross(da, db)
    return _unit(np.concatenate([d3[..., :2], d3[..., 2:3] / f], axis=-1))


# --------------------------------------------------------------------------- main

def estimate_vanishing_points(segments: np.ndarray, image_shape,
                              config: VanishingConfig | None = None) -> VanishingPoints:
    """Estimate the layout vanishing points LVP = [MVP; VP2; VP3] (Eq. 2) without intrinsics.

    Parameters
    ----------
    segments : (N, 4) array
        Line segments ``[x1, y1, x2, y2]`` (Eq. 1), full-resolution pixels.
    image_shape : tuple
        ``(H, W)`` or ``(H, W, C)`` of the image the segments come from.
    config : VanishingConfig, optional

    Returns
    -------
    VanishingPoints
        ``vps[:3]`` are ``[MVP, VP2, VP3]`` (so ``segment_vp`` 0/1/2 mean MVP/VP2/VP3),
        followed by up to ``max_extra_vps`` non-Manhattan points; ``focal_px`` is the
        focal length implied by Manhattan orthogonality (principal point at the image
        centre) or None when no pair of finite points determined it.

    Raises
    ------
    ValueError
        If ``segments`` is not ``(N, 4)`` or ``image_shape`` is not a positive shape.

    Examples
    --------
    >>> seg = np.array([[0, 0, 40, 40], [100, 0, 60, 40], [0, 100, 10, 100.]])
    >>> vp = estimate_vanishing_points(seg, (100, 100))
    >>> vp.vps.shape[1]
    3
    """
    cfg = config or VanishingConfig()
    h, w = _check_shape(image_shape)
    seg_all = np.asarray(segments, dtype=np.float64)
    if seg_all.ndim != 2 or seg_all.shape[1] != 4:
        if seg_all.size == 0:
            seg_all = seg_all.reshape(0, 4)
        else:
            raise ValueError(f'segments must be (N, 4), got shape {seg_all.shape}')
    n_all = seg_all.shape[0]
    finite = np.all(np.isfinite(seg_all), axis=1)
    len_all = np.where(finite, segment_lengths(np.where(finite[:, None], seg_all, 0)), 0.0)
    usable = np.flatnonzero(len_all > 1e-6)
    if usable.size < 2:
        return default_vanishing_points((h, w), n_all)
    order = usable[np.argsort(-len_all[usable], kind='stable')][:cfg.max_segments]

    t = _normaliser(h, w)
    s = float(max(h, w))
    cxy = np.array([(w - 1) / 2.0, (h - 1) / 2.0])

    def prep(seg):
        p1 = (seg[:, 0:2] - cxy) / s
        p2 = (seg[:, 2:4] - cxy) / s
        d = p2 - p1
        ln = np.hypot(d[:, 0], d[:, 1])
        u = d / np.maximum(ln, 1e-12)[:, None]
        mid = 0.5 * (p1 + p2)
        lines = np.stack([-u[:, 1], u[:, 0], u[:, 1] * p1[:, 0] - u[:, 0] * p1[:, 1]], 1)
        return mid, u, ln, lines

    mid, u, ln, lines = prep(seg_all[order])
    n = len(order)

    # 1. hypotheses from pairs of segments (Eq. 13, homogeneous intersections)
    top = min(n, cfg.hyp_top_segments)
    ia, ib = _pairs(top)
    if cfg.hyp_random_pairs > 0 and n > top:
        rng = np.random.default_rng(cfg.seed)
        cdf = np.cumsum(ln)
        draws = rng.random((2, cfg.hyp_random_pairs)) * cdf[-1]
        ra, rb = np.minimum(np.searchsorted(cdf, draws), n - 1)
        keep = ra != rb
        ia = np.concatenate([ia, ra[keep]])
        ib = np.concatenate([ib, rb[keep]])
    hyp = _unit(np.cross(lines[ia], lines[ib]))
    hyp = hyp[np.linalg.norm(hyp, axis=1) > 0.5]
    if hyp.shape[0] == 0:
        return default_vanishing_points((h, w), n_all)

    # 2. length-weighted angular consensus (float32: the largest array of the frame)
    sin_t = math.sin(math.radians(cfg.hypothesis_angle_deg))
    sin_in = math.sin(math.radians(cfg.inlier_angle_deg))
    mq = _mid_quadric(mid)
    st2, si2 = sin_t ** 2, sin_in ** 2
    nsc = min(n, cfg.score_segments)
    lines_s, mq_s, ln_s = lines[:nsc], mq[:nsc], ln[:nsc]
    kern = _consensus_kernel(hyp.astype(np.float32), lines_s.astype(np.float32),
                             mq_s.astype(np.float32), ln_s.astype(np.float32), st2)
    score = kern.sum(axis=1)

    # 3. distinct candidates by greedy suppression: a hypothesis dies when more than
    # overlap_suppress of its (soft) support lies on the inliers of a stronger chosen one
    alive = score > 0
    limit = cfg.overlap_suppress * score
    cand = []
    for _ in range(cfg.max_candidates):
        if not alive.any():
            break
        best = int(np.argmax(np.where(alive, score, -1.0)))
        cand.append(best)
        alive &= kern @ (kern[best] > 0).astype(np.float32) <= limit
        alive[best] = False
    cand = np.array(cand, dtype=np.int64)
    cv = hyp[cand]
    ck = kern[cand].astype(np.float64)

    # 4. Manhattan triplets from pairs of candidates
    focal, v3s, pa, pb = _triplet_candidates(cv, cfg)
    tilt_cos = math.cos(math.radians(cfg.max_vertical_tilt_deg))
    best_trip = None
    if len(focal):
        k3 = _consensus_kernel(v3s, lines_s, mq_s, ln_s, st2)
        tscore = np.maximum(np.maximum(ck[pa], ck[pb]), k3).sum(axis=1)
        # |y| component of the camera directions (x, y, f w) under each focal
        vcos = np.maximum(np.maximum(_vertical_cos(cv[pa], focal), _vertical_cos(cv[pb], focal)),
                          _vertical_cos(v3s, focal))
        tilt = np.arccos(np.minimum(vcos, 1.0)) / math.radians(max(cfg.max_vertical_tilt_deg,
                                                                    1e-3))
        tscore = np.where(vcos >= tilt_cos, tscore * (1.0 - cfg.vertical_prior * tilt ** 2),
                          -1.0)
        j = int(np.argmax(tscore))
        if tscore[j] > 0:
            best_trip = (np.stack([cv[pa[j]], cv[pb[j]], v3s[j]]), float(focal[j]))

    if best_trip is None:
        r0 = _sin2(cv[:1], lines, mq)[0]
        return _single_point_result(cv[0], r0 < si2, order, n_all, ln, t, cfg)

    trip, f = best_trip
    # 5. least-squares refinement on inliers
    if cfg.inlier_px > 0:
        thr2 = np.clip((2.0 * cfg.inlier_px / s / ln) ** 2,
                       math.sin(math.radians(0.25)) ** 2, si2)
    else:
        thr2 = np.full(n, si2)
    for _ in range(cfg.refine_iterations):
        r3 = _sin2(trip, lines, mq)
        assign = np.argmin(r3, axis=0)
        mask = (np.arange(3)[:, None] == assign[None, :]) & (r3.min(axis=0) < thr2)
        counts = mask.sum(axis=1)
        refit = _refit(lines, mid, ln, trip, mask, cfg.length_power)
        good = counts >= cfg.min_inliers
        trip = np.where(good[:, None], refit, trip)
        f_new = _estimate_focal(trip, cfg)
        if f_new is not None:
            f = f_new
        if np.sum(good) == 2:
            k = int(np.flatnonzero(~good)[0])
            a, b = [i for i in range(3) if i != k]
            trip[k] = _complete_third(trip[a], trip[b], np.array(f))
    r3 = _sin2(trip, lines, mq)
    assign = np.argmin(r3, axis=0)
    inlier = r3.min(axis=0) < si2
    counts = np.array([np.sum(inlier & (assign == k)) for k in range(3)])
    explained = float(ln[inlier].sum() / ln.sum())
    f_est = _estimate_focal(trip, cfg)

    # roles: VP3 most vertical, MVP closest to the centre, VP2 the other
    dirs = vp_directions(trip, f)
    i3 = int(np.argmax(np.abs(dirs[:, 1])))
    rest = [i for i in range(3) if i != i3]
    im = rest[int(np.argmax(np.abs(dirs[rest, 2])))]
    i2 = rest[0] if rest[1] == im else rest[1]
    perm = [im, i2, i3]
    trip = trip[perm]
    counts = counts[perm]

    conf = _confidence(explained, counts, cfg)

    # extra non-Manhattan points among the candidates (e.g. bending structures)
    extra = _extra_points(cv, _sin2(cv, lines, mq), inlier, lines, mid, ln, mq, si2, cfg)
    all_norm = np.concatenate([trip, extra], axis=0)

    # segment assignment for every input segment (Manhattan first, then extras); the
    # residuals of the estimation set are reused, only segments beyond the cap are new
    seg_vp = np.full(n_all, -1, dtype=np.int64)
    r_est = np.concatenate([r3[perm], _sin2(extra, lines, mq)]) if len(extra) else r3[perm]
    seg_vp[order] = _labels(r_est, si2)
    ok = np.flatnonzero(finite & (len_all > 1e-6))
    rest_idx = np.setdiff1d(ok, order, assume_unique=True) if ok.size > n else ok[:0]
    if rest_idx.size:
        m2, u2, _, l2 = prep(seg_all[rest_idx])
        seg_vp[rest_idx] = _labels(_sin2(all_norm, l2, _mid_quadric(m2)), si2)

    vps_px = _to_pixels(all_norm, t)
    return VanishingPoints(mvp=vps_px[0], vp2=vps_px[1], vp3=vps_px[2], vps=vps_px,
                           segment_vp=seg_vp, confidence=conf,
                           focal_px=None if f_est is None else float(f_est * s))


def _labels(res2: np.ndarray, si2: float) -> np.ndarray:
    """Label each segment from squared residuals ``(K, N)``.

    The best of the three Manhattan points if it is an inlier, else the best extra point
    if that is, else -1.
    """
    rm = res2[:3]
    am = np.argmin(rm, axis=0)
    cols = np.arange(res2.shape[1])
    hit = rm[am, cols] < si2
    lab = np.where(hit, am, -1)
    if res2.shape[0] > 3:
        re = res2[3:]
        ae = np.argmin(re, axis=0)
        lab = np.where(~hit & (re[ae, cols] < si2), 3 + ae, lab)
    return lab


def _vertical_cos(v: np.ndarray, focal) -> np.ndarray:
    """``|cos|`` of the angle between the direction ``(x, y, f w)`` and the image y axis."""
    fw = focal * v[:, 2]
    return np.abs(v[:, 1]) / np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2 + fw * fw + 1e-300)


@functools.lru_cache(maxsize=64)
def _pairs(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the cached ``np.triu_indices(k, 1)`` (read-only)."""
    a, b = np.triu_indices(k, 1)
    a.flags.writeable = False
    b.flags.writeable = False
    return a, b


def _triplet_candidates(cv: np.ndarray, cfg: VanishingConfig):
    """All (pair, focal) combinations of candidate points and their completed third point."""
    k = cv.shape[0]
    pa, pb = _pairs(k)
    va, vb = cv[pa], cv[pb]
    f_pair = _focal_from_pair(va, vb)
    ok = np.isfinite(f_pair) & (f_pair >= cfg.focal_min) & (f_pair <= cfg.focal_max)
    fs = [f_pair[ok]]
    a_idx = [pa[ok]]
    b_idx = [pb[ok]]
    # pairs that do not determine f: try the prior focal lengths
    undet = ~ok
    cos_tol = math.sin(math.radians(cfg.orthogonality_tol_deg))
    for fp in cfg.focal_prior:
        da = vp_directions(va[undet], fp)
        db = vp_directions(vb[undet], fp)
        orth = np.abs(np.sum(da * db, axis=1)) < cos_tol
        fs.append(np.full(int(orth.sum()), fp))
        a_idx.append(pa[undet][orth])
        b_idx.append(pb[undet][orth])
    focal = np.concatenate(fs)
    ia = np.concatenate(a_idx)
    ib = np.concatenate(b_idx)
    v3 = _complete_third(cv[ia], cv[ib], focal) if len(focal) else np.zeros((0, 3))
    return focal, v3, ia, ib


def _estimate_focal(trip: np.ndarray, cfg: VanishingConfig) -> float | None:
    """Median focal length over the pairs of the triplet that determine one."""
    pa, pb = np.array([0, 0, 1]), np.array([1, 2, 2])
    f = _focal_from_pair(trip[pa], trip[pb])
    f = f[np.isfinite(f) & (f >= cfg.focal_min) & (f <= cfg.focal_max)]
    return float(np.median(f)) if f.size else None


def _confidence(explained: float, counts: np.ndarray, cfg: VanishingConfig) -> float:
    """Confidence = explained-length term times the support of the second best point."""
    second = float(np.sort(counts)[-2])
    c1 = min(1.0, explained / cfg.full_confidence_explained)
    c2 = min(1.0, max(0.0, second - cfg.min_inliers + 1) / cfg.full_confidence_inliers)
    return float(np.clip(c1 * c2, 0.0, 1.0))


def _extra_points(cv, res2_c, manhattan_inlier, lines, mid, ln, mq, si2, cfg):
    """Strongest remaining candidates with enough inliers outside the Manhattan ones."""
    if cfg.max_extra_vps <= 0:
        return np.zeros((0, 3))
    free = ~manhattan_inlier
    masks = (res2_c < si2) & free[None, :]
    ok = np.flatnonzero(masks.sum(axis=1) >= cfg.extra_min_inliers)
    if ok.size == 0:
        return np.zeros((0, 3))
    ok = ok[:2 * cfg.max_extra_vps]
    refit = _refit(lines, mid, ln, cv[ok], masks[ok])
    close = _sin2(refit, lines, mq) < si2
    out = []
    for k in range(len(ok)):  # greedy, strongest first: at most 2 * max_extra_vps rounds
        if len(out) >= cfg.max_extra_vps:
            break
        if np.sum(close[k] & free) < cfg.extra_min_inliers:
            continue
        out.append(refit[k])
        free &= ~close[k]
    return np.array(out).reshape(-1, 3)


def _single_point_result(v, inl, order, n_all, ln, t, cfg) -> VanishingPoints:
    """Only one direction is supported: complete a Manhattan frame around it (low conf)."""
    f = float(np.median(cfg.focal_prior))
    d1 = vp_directions(v[None], f)[0]
    up = np.array([0.0, 1.0, 0.0])
    if abs(d1[1]) > math.cos(math.radians(cfg.max_vertical_tilt_deg)):
        d3 = d1
        d1 = np.array([0.0, 0.0, 1.0]) - d3[2] * d3
        d1 /= np.linalg.norm(d1)
    else:
        d3 = up - d1[1] * d1
        d3 /= np.linalg.norm(d3)
    d2 = np.cross(d1, d3)
    trip = _from_directions(np.stack([d1, d2, d3]), f)
    vps_px = _to_pixels(trip, t)
    seg_vp = np.full(n_all, -1, dtype=np.int64)
    seg_vp[order[inl]] = 0 if abs(vp_directions(v[None], f)[0][1]) <= math.cos(
        math.radians(cfg.max_vertical_tilt_deg)) else 2
    conf = 0.25 * min(1.0, float(ln[inl].sum() / ln.sum()) / cfg.full_confidence_explained) \
        * min(1.0, max(0.0, inl.sum() - cfg.min_inliers + 1) / cfg.full_confidence_inliers)
    return VanishingPoints(mvp=vps_px[0], vp2=vps_px[1], vp3=vps_px[2], vps=vps_px,
                           segment_vp=seg_vp, confidence=float(conf), focal_px=None)
