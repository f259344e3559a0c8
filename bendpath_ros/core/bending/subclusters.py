"""Sub-clusters of bending angle projections: Eq. 12-15 and Table 2 of the paper.

For each bending projection ``A^{B_k} = [line_s, line_n]`` with corner ``p_c``:

- ``gamma_s`` (Eq. 14) is the angle in ``[0, pi]`` between ``p_m(line_s) - p_c`` and
  ``VP2 - p_c``: 0 when ``line_s`` runs from the corner towards VP2, pi when away from it;
- ``gamma_n`` (Eq. 15) is the vector ``p_m(line_n) - p_c``; its ``y`` (image y, down) tells
  whether ``line_n`` leaves the corner downwards (``> 0``) or upwards (``< 0``).

Table 2 then gives ``E``: (gamma_s -> 0, y_n > 0) -> 1, (-> 0, < 0) -> 2, (-> pi, < 0) -> 3,
(-> pi, > 0) -> 4.  With VP2 to the right, E1..E4 are the top-left, bottom-left,
bottom-right and top-right corners of a quad bounded by two VP2 lines and two receding
lines (the order of the vertices of Eq. 17 and 21).

Readings chosen
---------------
- "-> 0" / "-> pi" are ``gamma_s < gamma_tol`` / ``gamma_s > pi - gamma_tol``
  (:attr:`SubClusterConfig.gamma_tol_rad`); anything else gets ``E = 0`` (no sub-cluster).
- VP2 at infinity is oriented to the right (``+x``); ``y_n`` within
  :attr:`SubClusterConfig.min_abs_yn_px` of 0 gets ``E = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendpath_ros.core.bending import _geom as g
from bendpath_ros.core.bending.clusters import BendingClusters


@dataclass(frozen=True)
class SubClusterConfig:
    """Tolerances of Table 2."""

    gamma_tol_rad: float = field(default=float(np.deg2rad(15.0)), metadata={
        'description': "Table 2 'gamma_s -> 0' / '-> pi': largest distance (rad) of gamma_s "
                       'from 0 or pi',
        'range': (0.0, 1.5)})
    min_abs_yn_px: float = field(default=1.0, metadata={
        'description': 'Table 2: |y_n| (pixels) below which line_n counts as neither up nor '
                       'down and the projection gets no sub-cluster',
        'range': (0.0, 100.0)})


def gamma_s(corner: np.ndarray, mid_s: np.ndarray, vp2: np.ndarray) -> np.ndarray:
    """Eq. 14: angle ``(K,)`` in ``[0, pi]`` between ``mid_s - corner`` and ``VP2 - corner``.

    ``corner``, ``mid_s``: ``(K, 2)``; ``vp2``: homogeneous ``(3,)`` (at infinity: towards
    ``+x``).
    """
    corner = np.asarray(corner, dtype=np.float64).reshape(-1, 2)
    vp2_xy = g.proxy_point(vp2, corner.mean(axis=0) if corner.size else np.zeros(2),
                           orient=np.array([1.0, 0.0]))
    a = np.asarray(mid_s, dtype=np.float64).reshape(-1, 2) - corner
    b = vp2_xy[None, :] - corner
    na = np.maximum(np.linalg.norm(a, axis=1), 1e-12)
    nb = np.maximum(np.linalg.norm(b, axis=1), 1e-12)
    return np.arccos(np.clip(np.sum(a * b, axis=1) / (na * nb), -1.0, 1.0))


def table2(gamma: np.ndarray, y_n: np.ndarray, config: SubClusterConfig | None = None
           ) -> np.ndarray:
    """Table 2: sub-cluster ``E`` (1..4, 0 = none) from ``gamma_s`` and ``y_n``, ``(K,)``."""
    cfg = config or SubClusterConfig()
    gamma = np.asarray(gamma, dtype=np.float64)
    y_n = np.asarray(y_n, dtype=np.float64)
    to0 = gamma < cfg.gamma_tol_rad
    topi = gamma > np.pi - cfg.gamma_tol_rad
    down = y_n > cfg.min_abs_yn_px
    up = y_n < -cfg.min_abs_yn_px
    out = np.zeros(gamma.shape, dtype=np.int64)
    out[to0 & down] = 1
    out[to0 & up] = 2
    out[topi & up] = 3
    out[topi & down] = 4
    return out


@dataclass(frozen=True)
class SubClusters:
    """Sub-cluster of every bending projection (aligned with :class:`BendingClusters`).

    Attributes
    ----------
    gamma_s : (K,) float array, Eq. 14.
    gamma_n : (K, 2) float array, Eq. 15 (``[x_n, y_n]``).
    sub : (K,) int array, Table 2 ``E`` in 1..4, 0 when none applies.
    """

    gamma_s: np.ndarray
    gamma_n: np.ndarray
    sub: np.ndarray


def assign_subclusters(segments: np.ndarray, clusters: BendingClusters, vp2: np.ndarray,
                       config: SubClusterConfig | None = None) -> SubClusters:
    """Eq. 14-15 and Table 2 for every bending projection.

    Parameters
    ----------
    segments : (N, 4) float array
    clusters : BendingClusters
        Output of :func:`~bendpath_ros.core.bending.clusters.classify_bending`.
    vp2 : (3,) homogeneous VP2.
    config : SubClusterConfig, optional

    Returns
    -------
    SubClusters
    """
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    if len(clusters) == 0:
        return SubClusters(np.zeros(0), np.zeros((0, 2)), np.zeros(0, dtype=np.int64))
    mid = g.seg_mid(segments)
    gs = gamma_s(clusters.corner, mid[clusters.line_s], vp2)
    gn = mid[clusters.line_n] - clusters.corner
    return SubClusters(gs, gn, table2(gs, gn[:, 1], config))
