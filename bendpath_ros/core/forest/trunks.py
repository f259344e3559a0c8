"""Tree-trunk texture projections (forest-road paper, Sec. 3.2, Eq. 3-6).

A trunk seen from the road is a pair of near-vertical segments (its two silhouette edges)
that lie close together and run in almost the same direction: the "oblique effect" pair
T = {line_w, line_e} of Eq. 3 with minimal midpoint distance d_{w,e} (Eq. 4) and minimal
angle Theta (Eq. 5).  Pairs are clustered into the left (k = 1) and right (k = 2) side of
the main vanishing point P1 (Eq. 6).

Readings of the paper chosen here
---------------------------------
- Eq. 5 ("min d, min Theta") is read as: each near-vertical segment is paired with its
  *mutual best* partner under the normalised cost ``d / max_pair_distance +
  Theta / max_pair_angle``, and only pairs with both terms under their limits are kept.
- "beta -> pi/2" (Eq. 6) is the named tolerance :attr:`TrunkConfig.vertical_tol_rad`.
- Eq. 6 has lost its relation symbols.  Cluster 1 is read as "both midpoints left of
  x_P1" (``max(x_m^w, x_m^e) < x_P1``) and cluster 2 as "both right of it"
  (``min(x_m^w, x_m^e) > x_P1``); a pair straddling P1 belongs to neither.

Bounded cost: candidates are found by sorting the vertical segments by midpoint x and
comparing every segment with its next ``neighbours`` segments only (``O(N * K)``), with N
capped at ``max_segments`` (longest first).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class TrunkConfig:
    """Parameters of the trunk pairing (Eq. 3-6); lengths are fractions of image width."""

    vertical_tol_rad: float = field(default=float(np.deg2rad(12.0)), metadata={
        'description': 'beta -> pi/2 of Eq. 6: max deviation of a trunk edge from vertical',
        'range': (0.0, 0.8)})
    min_length: float = field(default=0.04, metadata={
        'description': 'shortest trunk edge, fraction of image width', 'range': (0.0, 1.0)})
    max_pair_distance: float = field(default=0.06, metadata={
        'description': 'largest midpoint distance d_{w,e} (Eq. 4), fraction of width',
        'range': (0.0, 1.0)})
    max_pair_angle_rad: float = field(default=float(np.deg2rad(6.0)), metadata={
        'description': 'largest angle Theta between the two edges of a trunk (Eq. 5)',
        'range': (0.0, 0.8)})
    neighbours: int = field(default=8, metadata={
        'description': 'candidates per segment in x-sorted order (bounds the pairing)',
        'range': (1, 64)})
    max_segments: int = field(default=400, metadata={
        'description': 'cap on near-vertical segments considered (longest first)',
        'range': (2, 5000)})


@dataclass(frozen=True)
class TrunkPairs:
    """Trunk texture projections T (Eq. 3) and their clusters Y^k (Eq. 6).

    Attributes
    ----------
    pairs : (M, 2) int array
        Indices into the input segments of ``(line_w, line_e)``.
    cluster : (M,) int array
        1 (left of P1), 2 (right of P1) or 0 (straddles P1, unused).
    cost : (M,) float array
        Normalised pairing cost (0 = identical position and direction).
    """

    pairs: np.ndarray
    cluster: np.ndarray
    cost: np.ndarray

    def segments_of(self, k: int) -> np.ndarray:
        """Return the indices of all segments in cluster ``k`` (both lines of every pair), (L,)."""
        return np.unique(self.pairs[self.cluster == k].ravel())


def _angle(segments: np.ndarray) -> np.ndarray:
    """Undirected orientation in [0, pi) of (N, 4) segments."""
    d = segments[:, 2:4] - segments[:, 0:2]
    return np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi)


def find_trunk_pairs(segments: np.ndarray, p1_x: float, width: float,
                     config: TrunkConfig | None = None) -> TrunkPairs:
    """Pair near-vertical segments into trunk projections and cluster them (Eq. 3-6).

    Parameters
    ----------
    segments : (N, 4) float array
        ``[x1, y1, x2, y2]`` in pixels.
    p1_x : float
        x of the main vanishing point P1 (pixels); splits the clusters (Eq. 6).
    width : float
        Image width in pixels (the length tolerances are fractions of it).
    config : TrunkConfig, optional

    Returns
    -------
    TrunkPairs
        Empty arrays when fewer than two near-vertical segments exist.

    Examples
    --------
    >>> s = np.array([[10, 10, 10, 60], [14, 10, 14.5, 60], [90, 10, 90, 60.]])
    >>> find_trunk_pairs(s, p1_x=50.0, width=100.0).pairs.tolist()
    [[0, 1]]
    """
    cfg = config or TrunkConfig()
    empty = TrunkPairs(np.zeros((0, 2), int), np.zeros(0, int), np.zeros(0))
    segments = np.asarray(segments, dtype=float).reshape(-1, 4)
    if len(segments) < 2 or not np.isfinite(p1_x):
        return empty
    d = segments[:, 2:4] - segments[:, 0:2]
    length = np.hypot(d[:, 0], d[:, 1])
    beta = _angle(segments)
    vertical = (np.abs(beta - np.pi / 2) < cfg.vertical_tol_rad) & (
        length >= cfg.min_length * width)
    idx = np.flatnonzero(vertical)
    if len(idx) < 2:
        return empty
    idx = idx[np.argsort(-length[idx], kind='stable')[:cfg.max_segments]]
    mid = (segments[idx, 0:2] + segments[idx, 2:4]) / 2
    order = np.argsort(mid[:, 0], kind='stable')
    idx, mid, b = idx[order], mid[order], beta[idx[order]]
    n = len(idx)
    k = min(cfg.neighbours, n - 1)
    i = np.repeat(np.arange(n), k)
    j = i + np.tile(np.arange(1, k + 1), n)
    ok = j < n
    i, j = i[ok], j[ok]
    dist = np.hypot(*(mid[i] - mid[j]).T) / width
    theta = np.abs(b[i] - b[j])
    theta = np.minimum(theta, np.pi - theta)
    valid = (dist <= cfg.max_pair_distance) & (theta <= cfg.max_pair_angle_rad)
    i, j = i[valid], j[valid]
    if len(i) == 0:
        return empty
    cost = dist[valid] / cfg.max_pair_distance + theta[valid] / cfg.max_pair_angle_rad
    # Mutual best partner (Eq. 5: min d and min Theta for both lines of the pair).
    best_cost = np.full(n, np.inf)
    np.minimum.at(best_cost, i, cost)
    np.minimum.at(best_cost, j, cost)
    keep = (cost <= best_cost[i]) & (cost <= best_cost[j])
    i, j, cost = i[keep], j[keep], cost[keep]
    # Ties can leave a segment in two pairs: keep the first pair of every segment.
    once = np.zeros(len(i), bool)
    once[np.unique(i, return_index=True)[1]] = True
    once_j = np.zeros(len(j), bool)
    once_j[np.unique(j, return_index=True)[1]] = True
    keep = once & once_j
    i, j, cost = i[keep], j[keep], cost[keep]
    keep = ~np.isin(j, i)
    i, j, cost = i[keep], j[keep], cost[keep]
    xm = np.stack([mid[i, 0], mid[j, 0]], axis=1)
    cluster = np.where(xm.max(axis=1) < p1_x, 1, np.where(xm.min(axis=1) > p1_x, 2, 0))
    return TrunkPairs(np.stack([idx[i], idx[j]], axis=1), cluster.astype(int), cost)
