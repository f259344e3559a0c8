"""Clusters of bending angle projections: Eq. 9-11 and Table 1 of the bending-path paper.

An angle projection ``A = {line_s, line_n}`` (Eq. 3) is *bending* when it is not a
Manhattan one and, per Eq. 11, one of its lines (``line_s``) points at VP2 while the other
(``line_n``) converges to none of the layout vanishing points.  Its cluster
``B(A) in {1, 2, 3, 4}`` (Table 1) follows from the quadrant of its corner around the MVP
and from whether the direction ``beta_n1`` of ``line_n`` lies in the interval
``(phi~, Phi~)`` spanned by the directions to the MVP and VP3 (Eq. 9-10).

Readings chosen where the paper is ambiguous
--------------------------------------------
- Eq. 4-8 use ``atan`` (not ``atan2``): every ``beta`` is an undirected direction in
  ``(-pi/2, pi/2)`` and the Table 1 interval test is done literally on those values.
- A vanishing point at infinity has no side; for Eq. 6-8 it is replaced by a finite proxy
  far out along its direction from the MVP (VP3 oriented downwards, VP2 to the right), so
  that ``beta`` is the limit of the value for a very distant finite point
  (:func:`bendpath_ros.core.bending._geom.proxy_point`).
- Eq. 11 "``beta_n2 -> beta_VP2``" is the undirected angle between the direction from the
  corner to the midpoint of ``line_s`` and the direction from the corner to VP2, below
  :attr:`ClusterConfig.vp2_tol_rad`.  When both lines qualify, the closer one is
  ``line_s``.
- Corners exactly level with or above/below the MVP (``x_c == x_MVP``) count as
  ``x_c > x_MVP``; likewise for ``y``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendpath_ros.core.bending import _geom as g

#: Angle projection vanishing point codes of :mod:`bendpath_ros.core.angle_projections`.
VP_NONE = -1


@dataclass(frozen=True)
class ClusterConfig:
    """Tolerances of the bending angle projection clustering (Eq. 11, Table 1)."""

    vp2_tol_rad: float = field(default=float(np.deg2rad(6.0)), metadata={
        'description': "Eq. 11 'beta_n2 -> beta_VP2': largest angle (rad) between line_s "
                       'and the direction from the corner to VP2',
        'range': (0.0, 0.5)})
    require_free_line_n: bool = field(default=True, metadata={
        'description': 'line_n must converge to no layout vanishing point (segment VP -1), '
                       "as 'its two lines are not converging to LVP' of Sec. 3.2 says"})
    max_projections: int = field(default=4000, metadata={
        'description': 'cap on the bending angle projections kept (longest first)',
        'range': (1, 100000)})


@dataclass(frozen=True)
class BendingClusters:
    """Bending angle projections with their Table 1 cluster (Eq. 12-13 notation).

    Attributes
    ----------
    index : (K,) int array
        Index of each bending projection into the input angle projections.
    line_s, line_n : (K,) int arrays
        Segment indices of ``line_s`` (the one converging to VP2, Eq. 11) and ``line_n``.
    corner : (K, 2) float array
        Corner ``p_c`` (Eq. 13), pixels.
    cluster : (K,) int array
        ``B(A)`` of Table 1, 1..4.
    beta_n1, beta_n2 : (K,) float arrays
        Eq. 4-5 (direction of ``line_n`` resp. ``line_s`` from the corner, rad).
    phi_lo, phi_hi : (K,) float arrays
        ``phi~`` and ``Phi~`` of Eq. 9-10.
    support : (K,) float array
        Summed length of the two lines, pixels.
    """

    index: np.ndarray
    line_s: np.ndarray
    line_n: np.ndarray
    corner: np.ndarray
    cluster: np.ndarray
    beta_n1: np.ndarray
    beta_n2: np.ndarray
    phi_lo: np.ndarray
    phi_hi: np.ndarray
    support: np.ndarray

    def __len__(self) -> int:
        return int(self.index.shape[0])

    def take(self, sel: np.ndarray) -> BendingClusters:
        """Return the subset selected by an index or boolean array."""
        return BendingClusters(*(getattr(self, f)[sel] for f in self.__dataclass_fields__))


def empty_clusters() -> BendingClusters:
    """Return an empty :class:`BendingClusters`."""
    i = np.zeros(0, dtype=np.int64)
    f = np.zeros(0)
    return BendingClusters(i, i, i, np.zeros((0, 2)), i, f, f, f, f, f)


def beta(from_points: np.ndarray, to_points: np.ndarray) -> np.ndarray:
    """Eq. 4-8: ``atan((y_to - y_from) / (x_to - x_from))``, undirected, in ``[-pi/2, pi/2]``.

    ``from_points`` and ``to_points`` are broadcastable ``(..., 2)`` arrays.  A vertical
    direction gives ``+-pi/2`` with the sign of ``dy / dx`` as the limit from ``dx -> +-0``.
    """
    d = np.asarray(to_points, dtype=np.float64) - np.asarray(from_points, dtype=np.float64)
    dx = d[..., 0]
    dx = np.where(dx == 0.0, 1e-300, dx)
    return np.arctan(d[..., 1] / dx)


def table1(corner: np.ndarray, beta_n1: np.ndarray, mvp_xy: np.ndarray,
           phi_lo: np.ndarray, phi_hi: np.ndarray) -> np.ndarray:
    """Table 1: cluster ``B(A)`` (1..4) of bending projections.

    Parameters
    ----------
    corner : (K, 2) corners ``[x_c, y_c]``.
    beta_n1 : (K,) Eq. 4.
    mvp_xy : (2,) the MVP (finite proxy).
    phi_lo, phi_hi : (K,) Eq. 9 and 10.

    Returns
    -------
    (K,) int array in 1..4.
    """
    right = corner[:, 0] >= mvp_xy[0]
    below = corner[:, 1] >= mvp_xy[1]
    inside = (beta_n1 > phi_lo) & (beta_n1 < phi_hi)
    # Rows of Table 1, in order: (right, below, inside) -> B.
    out = np.zeros(corner.shape[0], dtype=np.int64)
    out[right & below & ~inside] = 1
    out[~right & below & inside] = 1
    out[right & below & inside] = 2
    out[~right & below & ~inside] = 2
    out[~right & ~below & ~inside] = 3
    out[right & ~below & inside] = 3
    out[right & ~below & ~inside] = 4
    out[~right & ~below & inside] = 4
    return out


def classify_bending(segments: np.ndarray, first: np.ndarray, second: np.ndarray,
                     corner: np.ndarray, manhattan: np.ndarray, segment_vp: np.ndarray,
                     mvp: np.ndarray, vp2: np.ndarray, vp3: np.ndarray,
                     config: ClusterConfig | None = None) -> BendingClusters:
    """Select the bending angle projections and give each its Table 1 cluster.

    Parameters
    ----------
    segments : (N, 4) float array
        Line segments (Eq. 1).
    first, second : (M,) int arrays
        Segment indices of the two lines of each angle projection (Eq. 3).
    corner : (M, 2) float array
        Corner of each angle projection, pixels.
    manhattan : (M,) bool array
        True for Manhattan angle projections (excluded here).
    segment_vp : (N,) int array
        Layout vanishing point each segment converges to (0 MVP, 1 VP2, 2 VP3) or -1.
    mvp, vp2, vp3 : (3,) homogeneous points
        The layout vanishing points of Eq. 2.
    config : ClusterConfig, optional

    Returns
    -------
    BendingClusters
        Only the bending projections (Eq. 11 satisfied), ``line_s`` / ``line_n`` assigned.

    Examples
    --------
    A corner below-right of an MVP at (320, 200), ``line_s`` horizontal (VP2 at infinity
    along x), ``line_n`` steeper than the direction to the MVP::

        >>> seg = np.array([[400., 300, 500, 300], [400, 300, 380, 250]])
        >>> c = classify_bending(seg, np.array([0]), np.array([1]),
        ...                      np.array([[400., 300]]), np.array([False]),
        ...                      np.array([1, -1]), np.array([320., 200, 1]),
        ...                      np.array([1., 0, 0]), np.array([0., 1, 0]))
        >>> int(c.cluster[0])
        1
    """
    cfg = config or ClusterConfig()
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    first = np.asarray(first, dtype=np.int64).reshape(-1)
    second = np.asarray(second, dtype=np.int64).reshape(-1)
    corner = np.asarray(corner, dtype=np.float64).reshape(-1, 2)
    manhattan = np.asarray(manhattan, dtype=bool).reshape(-1)
    segment_vp = np.asarray(segment_vp, dtype=np.int64).reshape(-1)
    if first.size == 0 or segments.shape[0] == 0:
        return empty_clusters()
    mid = g.seg_mid(segments)
    length = g.seg_len(segments)
    mvp_xy = g.proxy_point(mvp, np.zeros(2))
    vp2_xy = g.proxy_point(vp2, mvp_xy, orient=np.array([1.0, 0.0]))
    vp3_xy = g.proxy_point(vp3, mvp_xy, orient=np.array([0.0, 1.0]))

    # Eq. 11 on both lines: undirected angle between (midpoint - corner) and (VP2 - corner).
    b_vp2 = beta(corner, vp2_xy[None, :])
    dev_first = np.abs(g.wrap_pi(beta(corner, mid[first]) - b_vp2))
    dev_second = np.abs(g.wrap_pi(beta(corner, mid[second]) - b_vp2))
    first_is_s = dev_first <= dev_second
    line_s = np.where(first_is_s, first, second)
    line_n = np.where(first_is_s, second, first)
    dev = np.minimum(dev_first, dev_second)
    keep = ~manhattan & (dev < cfg.vp2_tol_rad) & (line_s != line_n)
    if cfg.require_free_line_n:
        keep &= segment_vp[line_n] == VP_NONE
    idx = np.flatnonzero(keep)
    support = length[line_s[idx]] + length[line_n[idx]]
    if idx.size > cfg.max_projections:
        order = np.argsort(-support, kind='stable')[:cfg.max_projections]
        idx, support = idx[order], support[order]
    c = corner[idx]
    ls, ln = line_s[idx], line_n[idx]
    beta_n1 = beta(c, mid[ln])                   # Eq. 4
    beta_n2 = beta(c, mid[ls])                   # Eq. 5
    b_mvp = beta(c, mvp_xy[None, :])             # Eq. 6
    b_vp3 = beta(c, vp3_xy[None, :])             # Eq. 8
    phi_lo = np.minimum(b_mvp, b_vp3)            # Eq. 9
    phi_hi = np.maximum(b_mvp, b_vp3)            # Eq. 10
    cluster = table1(c, beta_n1, mvp_xy, phi_lo, phi_hi)
    return BendingClusters(idx, ls, ln, c, cluster, beta_n1, beta_n2, phi_lo, phi_hi,
                           support)
