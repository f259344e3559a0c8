"""Bending surfaces: combinations ``C^{i,j}`` of sub-cluster-pairs, Eq. 25-30.

A bending surface is two rectangular planes (sub-cluster-pairs ``Pi(B_i)`` and
``Pi(B_j)``) that meet edge to edge (integrity, Eq. 28-29) and whose vanishing points lie
on one line through VP3 (orientation, Eq. 30).

Readings chosen
---------------
- Integrity.  Eq. 28 pairs ``p_E1`` of ``Pi(B_i)`` with ``p_E2`` of ``Pi(B_j)``; read
  literally, Eq. 29 would then pair ``p_E3^{B_i}`` (bottom-right of i) with
  ``p_E4^{B_j}`` (top-right of j), which no two convex quads with a shared edge can
  satisfy together with Eq. 28.  We take the geometric meaning stated next to the
  equations ("two adjacent rectangular surfaces"): the top edge ``[p_E1, p_E4]`` of the
  nearer plane ``i`` is the bottom edge ``[p_E2, p_E3]`` of the farther plane ``j``, i.e.
  ``D(p_E1^i, p_E2^j) -> 0`` and ``D(p_E4^i, p_E3^j) -> 0``, each below
  :attr:`SurfaceConfig.integrity_tol_frac` of the image diagonal.
- Orientation.  ``Gamma(iota_{E1,E2}, iota_{E3,E4})`` is the intersection of a plane's
  two receding edges, i.e. its vanishing point Psi (Eq. 32).  Planes rotated about the
  VP2 direction have their Psi on the vanishing line through VP3, so Eq. 30
  "``iota -> VP3``" is: the angle between the line ``[Psi_i, Psi_j]`` and the direction
  to VP3 seen from that line's point nearest to the image centre is below
  :attr:`SurfaceConfig.vp3_tol_rad`.  When the two Psi (nearly) coincide — two planes of
  the same slope, a straight continuation — the line is undefined and the constraint is
  taken as met (angle between the rays of the two Psi, with a pseudo focal length of one
  image diagonal, below :attr:`SurfaceConfig.same_vp_tol_rad`).
- ``i == j`` (two planes of the same cluster) is allowed: Eq. 25 lets i, j range over
  1..4 without excluding it.
- The same pair may take part in several combinations; each pair that is part of at
  least one combination is one bending surface, scored by its support plus that of its
  best partner.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendpath_ros.core.bending import _geom as g
from bendpath_ros.core.bending.pairs import SubClusterPairs


@dataclass(frozen=True)
class SurfaceConfig:
    """Tolerances of the combination constraints (Eq. 28-30) and caps."""

    integrity_tol_frac: float = field(default=0.03, metadata={
        'description': "Eq. 28-29 'D -> 0': largest vertex distance as a fraction of the "
                       'image diagonal',
        'range': (0.0, 1.0)})
    vp3_tol_rad: float = field(default=float(np.deg2rad(6.0)), metadata={
        'description': "Eq. 30 '-> VP3': largest angle (rad) between the line through the "
                       'two surface vanishing points and the direction to VP3',
        'range': (0.0, 1.5)})
    same_vp_tol_rad: float = field(default=float(np.deg2rad(1.0)), metadata={
        'description': 'two surface vanishing points closer than this (rad, rays with a '
                       'pseudo focal length of one image diagonal) count as one, Eq. 30 met',
        'range': (0.0, 0.5)})
    max_pairs_in: int = field(default=160, metadata={
        'description': 'best-supported sub-cluster-pairs that enter the combination search '
                       '(candidate combinations <= this squared)',
        'range': (1, 2000)})


@dataclass(frozen=True)
class Combinations:
    """Combinations ``C^{i,j}`` passing Eq. 28-30.

    Attributes
    ----------
    near, far : (C,) int arrays
        Indices into :class:`SubClusterPairs` of plane ``i`` (nearer, below) and plane
        ``j`` (farther, above), sharing the edge ``[p_E1^i, p_E4^i] = [p_E2^j, p_E3^j]``.
    gap : (C,) float array
        Larger of the two integrity distances (Eq. 28-29), pixels.
    vp3_angle : (C,) float array
        Eq. 30 residual, rad (0 when the two Psi coincide).
    in_combination : (P,) bool array
        Which pairs take part in at least one combination (the bending surfaces).
    """

    near: np.ndarray
    far: np.ndarray
    gap: np.ndarray
    vp3_angle: np.ndarray
    in_combination: np.ndarray


def _normalise(points_h: np.ndarray, centre: np.ndarray, scale: float) -> np.ndarray:
    """Homogeneous points in a frame centred on ``centre`` with unit ``scale``, unit norm."""
    p = np.asarray(points_h, dtype=np.float64).copy()
    p[..., 0] = (p[..., 0] - centre[0] * p[..., 2]) / scale
    p[..., 1] = (p[..., 1] - centre[1] * p[..., 2]) / scale
    return p / np.maximum(np.linalg.norm(p, axis=-1, keepdims=True), 1e-300)


def orientation_residual(psi_i: np.ndarray, psi_j: np.ndarray, vp3: np.ndarray,
                         image_shape: tuple[int, int], same_vp_tol_rad: float
                         ) -> np.ndarray:
    """Eq. 30 residual ``(C,)``: angle between line ``[Psi_i, Psi_j]`` and the way to VP3.

    ``psi_i``, ``psi_j``: ``(C, 3)`` homogeneous; ``vp3``: ``(3,)``.  Returns 0 where the
    two points coincide within ``same_vp_tol_rad``.
    """
    h, w = float(image_shape[0]), float(image_shape[1])
    centre = np.array([w / 2, h / 2])
    scale = float(np.hypot(w, h))
    a = _normalise(psi_i, centre, scale)
    b = _normalise(psi_j, centre, scale)
    same = np.arccos(np.clip(np.abs(np.sum(a * b, axis=1)), 0.0, 1.0)) < same_vp_tol_rad
    line = np.cross(a, b)
    v3 = _normalise(vp3[None, :], centre, scale)[0]
    # Foot of the perpendicular from the (normalised) image centre onto the line.
    n2 = np.maximum(line[:, 0] ** 2 + line[:, 1] ** 2, 1e-300)
    foot = -line[:, :2] * line[:, 2:3] / n2[:, None]
    ang = g.line_point_angle(line, foot, v3)
    return np.where(same, 0.0, ang)


def combine(pairs: SubClusterPairs, vp3: np.ndarray, image_shape: tuple[int, int],
            config: SurfaceConfig | None = None) -> Combinations:
    """Eq. 25-30: all combinations of two sub-cluster-pairs passing the constraints.

    Parameters
    ----------
    pairs : SubClusterPairs
        Candidate planes (pixel vertices ``[p_E1..p_E4]``, vanishing points ``psi``).
    vp3 : (3,) homogeneous VP3.
    image_shape : (H, W)
    config : SurfaceConfig, optional

    Returns
    -------
    Combinations
    """
    cfg = config or SurfaceConfig()
    p = len(pairs)
    empty = np.zeros(0, dtype=np.int64)
    if p < 2:
        return Combinations(empty, empty, np.zeros(0), np.zeros(0), np.zeros(p, dtype=bool))
    cand = np.argsort(-pairs.support, kind='stable')[:cfg.max_pairs_in]
    v = pairs.vertices[cand]
    i, j = np.meshgrid(np.arange(cand.size), np.arange(cand.size), indexing='ij')
    i, j = i.ravel(), j.ravel()
    keep = i != j
    i, j = i[keep], j[keep]
    d1 = np.linalg.norm(v[i, 0] - v[j, 1], axis=1)      # Eq. 28: p_E1^i ~ p_E2^j
    d2 = np.linalg.norm(v[i, 3] - v[j, 2], axis=1)      # Eq. 29 (shared-edge reading)
    gap = np.maximum(d1, d2)
    tol = cfg.integrity_tol_frac * float(np.hypot(*image_shape))
    ok = gap < tol
    i, j, gap = i[ok], j[ok], gap[ok]
    ang = orientation_residual(pairs.psi[cand[i]], pairs.psi[cand[j]],
                               np.asarray(vp3, dtype=np.float64), image_shape,
                               cfg.same_vp_tol_rad)
    ok = ang < cfg.vp3_tol_rad
    near, far = cand[i[ok]], cand[j[ok]]
    used = np.zeros(p, dtype=bool)
    used[near] = True
    used[far] = True
    return Combinations(near, far, gap[ok], ang[ok], used)
