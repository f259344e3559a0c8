"""Angle projections A = {line_s, line_n} (Eq. 3) and their betas (Eq. 4-8).

An angle projection is a pair of segments that meet in a 2D corner: the intersection
Gamma of their lines (Eq. 13) lies within ``corner_tol`` pixels of an endpoint of *both*
segments (the tolerance grows with the shorter segment, ``corner_tol_rel``, up to
``2 * corner_tol``, because LSD often stops a little short of a corner).  Candidates are
found with a uniform grid over the endpoints of the ``max_segments`` longest segments
(cell size = the largest endpoint gap a corner allows): each endpoint is compared only with
the endpoints of its own and the neighbouring cells (at most ``max_per_cell`` per cell,
longest segments first), so the cost is linear in the number of segments, never ``N^2``;
the close endpoint pairs (``max_candidates``) and the projections (``max_pairs``) are
capped, keeping the longest.

A *Manhattan* angle projection has both lines converging to two different layout
vanishing points (MVP, VP2, VP3): each line is assigned to the LVP with the smallest
angular residual (the angle between the segment and the line from its midpoint to the
point), when that residual is below ``vp_angle_tol_deg``.

Order of the two lines: ``second`` plays ``line_s`` (whose beta is ``beta_n2``, Eq. 5,
the line expected to converge to VP2 by Eq. 11) and ``first`` plays ``line_n``
(``beta_n1``, Eq. 4).  When exactly one of the two lines is assigned to VP2 it is put in
``second``; otherwise the longer line is ``first``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bendpath_ros.core.lines import (
    intersect_lines,
    projection_angle,
    segment_directions,
    segment_lengths,
    segment_midpoints,
    segments_to_lines,
)
from bendpath_ros.core.types import VanishingPoints
from bendpath_ros.core.vanishing import angular_residuals

__all__ = ['AngleProjectionConfig', 'AngleProjections', 'find_angle_projections',
           'assign_lvp']


@dataclass(frozen=True)
class AngleProjectionConfig:
    """Parameters of :func:`find_angle_projections`."""

    corner_tol: float = field(default=6.0, metadata={
        'description': 'the intersection must lie within this distance (pixels) of an '
                       'endpoint of both segments',
        'range': (0.5, 200.0)})
    corner_tol_rel: float = field(default=0.15, metadata={
        'description': 'the tolerance also grows to this fraction of the shorter segment '
                       'length (LSD often stops short of a corner), capped by 2 x corner_tol',
        'range': (0.0, 1.0)})
    min_angle_deg: float = field(default=10.0, metadata={
        'description': 'pairs whose lines meet at less than this angle are not corners',
        'range': (0.0, 90.0)})
    max_pairs: int = field(default=2000, metadata={
        'description': 'hard cap on the number of angle projections (longest kept)',
        'range': (0, 100000)})
    max_per_cell: int = field(default=12, metadata={
        'description': 'endpoints kept per grid cell (longest segments first); bounds the '
                       'work on dense clutter',
        'range': (1, 10000)})
    max_segments: int = field(default=1000, metadata={
        'description': 'only the longest segments are paired (bounds time on dense images)',
        'range': (2, 100000)})
    max_candidates: int = field(default=20000, metadata={
        'description': 'hard cap on close endpoint pairs examined (longest kept)',
        'range': (0, 10000000)})
    vp_angle_tol_deg: float = field(default=2.0, metadata={
        'description': 'a line converges to an LVP when its angular residual is below '
                       'this, degrees',
        'range': (0.1, 30.0)})


@dataclass(frozen=True)
class AngleProjections:
    """Angle projections of a frame (Eq. 3), ``M`` of them.

    Attributes
    ----------
    first, second : (M,) int arrays
        Segment indices of ``line_n`` (``first``, beta_n1) and ``line_s`` (``second``,
        beta_n2).
    corner : (M, 2) float array
        Intersection ``[x_c, y_c]`` of the two lines (Eq. 13).
    first_vp, second_vp : (M,) int arrays
        LVP each line converges to: 0 = MVP, 1 = VP2, 2 = VP3, -1 = none.
    manhattan : (M,) bool array
        Both lines converge to two different LVPs.
    beta_first, beta_second : (M,) float arrays
        beta_n1 (Eq. 4) and beta_n2 (Eq. 5), radians in [-pi/2, pi/2].
    beta_vp : (M, 3) float array
        beta_MVP, beta_VP2, beta_VP3 (Eq. 6-8) seen from each corner.
    """

    first: np.ndarray
    second: np.ndarray
    corner: np.ndarray
    first_vp: np.ndarray
    second_vp: np.ndarray
    manhattan: np.ndarray
    beta_first: np.ndarray = field(default_factory=lambda: np.zeros(0))
    beta_second: np.ndarray = field(default_factory=lambda: np.zeros(0))
    beta_vp: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __len__(self) -> int:
        return int(self.first.shape[0])


def _empty() -> AngleProjections:
    z = np.zeros(0, dtype=np.int64)
    return AngleProjections(first=z, second=z.copy(), corner=np.zeros((0, 2)),
                            first_vp=z.copy(), second_vp=z.copy(),
                            manhattan=np.zeros(0, dtype=bool), beta_first=np.zeros(0),
                            beta_second=np.zeros(0), beta_vp=np.zeros((0, 3)))


def assign_lvp(segments: np.ndarray, vanishing: VanishingPoints,
               tol_deg: float = 2.0) -> np.ndarray:
    """Index (0 MVP, 1 VP2, 2 VP3) of the LVP each segment converges to, or -1.

    Parameters
    ----------
    segments : (N, 4) array
    vanishing : VanishingPoints
    tol_deg : float
        Largest angular residual (degrees) for convergence.

    Returns
    -------
    (N,) int64 array
    """
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    if seg.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    lvp = np.stack([vanishing.mvp, vanishing.vp2, vanishing.vp3]).astype(np.float64)
    res = angular_residuals(lvp, segment_midpoints(seg), segment_directions(seg))
    best = np.argmin(res, axis=0)
    ok = res[best, np.arange(seg.shape[0])] < math.sin(math.radians(tol_deg))
    return np.where(ok, best, -1).astype(np.int64)


def _endpoint_pairs(ends: np.ndarray, weight: np.ndarray, cell: float, per_cell: int,
                    cap: int):
    """Pairs of points closer than ``cell`` using a uniform grid.

    ``ends`` is (P, 2), ``weight`` (P,) ranks points inside a cell (the ``per_cell``
    heaviest of each cell are kept, so dense clutter cannot blow up the pair count).
    Each point is compared with the points of the 3 x 3 neighbouring cells only; when more
    than ``cap`` close pairs exist, those of the heaviest points are kept.  Returns two int
    arrays (unordered pairs, each once).
    """
    gx = np.floor(ends[:, 0] / cell).astype(np.int64)
    gy = np.floor(ends[:, 1] / cell).astype(np.int64)
    gx -= gx.min() - 1
    gy -= gy.min() - 1
    stride = int(gy.max()) + 2
    key = gx * stride + gy
    order = np.lexsort((-weight, key))
    skey = key[order]
    start_of_run = np.r_[0, np.flatnonzero(np.diff(skey)) + 1]
    run_len = np.diff(np.r_[start_of_run, len(skey)])
    rank = np.arange(len(skey)) - np.repeat(start_of_run, run_len)
    keep = rank < per_cell
    order, skey = order[keep], skey[keep]
    key_kept = key[order]
    out_i, out_j = [], []
    cell2 = cell * cell
    # half of the 3 x 3 neighbourhood: the cell itself (i < j) and 4 of its 8 neighbours,
    # so that every unordered pair of neighbouring cells is visited exactly once; each
    # offset is vectorised over all points (at most per_cell partners per point)
    for dx, dy in ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1)):
        nk = key_kept + dx * stride + dy
        lo = np.searchsorted(skey, nk, side='left')
        hi = np.searchsorted(skey, nk, side='right')
        cnt = hi - lo
        total_cnt = int(cnt.sum())
        if total_cnt == 0:
            continue
        src = np.repeat(order, cnt)
        first = np.cumsum(cnt) - cnt
        dst = order[np.repeat(lo - first, cnt) + np.arange(total_cnt)]
        gap = ends[src] - ends[dst]
        keep = gap[:, 0] ** 2 + gap[:, 1] ** 2 <= cell2
        if dx == 0 and dy == 0:
            keep &= src < dst
        out_i.append(src[keep])
        out_j.append(dst[keep])
    if not out_i:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    i = np.concatenate(out_i)
    j = np.concatenate(out_j)
    if i.size > cap:  # keep the pairs of the longest segments, deterministically
        top = np.argsort(-(weight[i] + weight[j]), kind='stable')[:cap]
        i, j = i[np.sort(top)], j[np.sort(top)]
    return i, j


def find_angle_projections(segments: np.ndarray, vanishing: VanishingPoints | None,
                           config: AngleProjectionConfig | None = None) -> AngleProjections:
    """Find the angle projections (Eq. 3) of a set of segments.

    Parameters
    ----------
    segments : (N, 4) array
        ``[x1, y1, x2, y2]`` per segment (Eq. 1).
    vanishing : VanishingPoints or None
        The LVP; without it every ``*_vp`` is -1, ``manhattan`` is False and ``beta_vp``
        is NaN.
    config : AngleProjectionConfig, optional

    Returns
    -------
    AngleProjections
        At most ``max_pairs`` projections, longest (sum of the two lengths) first.

    Raises
    ------
    ValueError
        If ``segments`` is not ``(N, 4)``.
    """
    cfg = config or AngleProjectionConfig()
    seg = np.asarray(segments, dtype=np.float64)
    if seg.size == 0:
        return _empty()
    if seg.ndim != 2 or seg.shape[1] != 4:
        raise ValueError(f'segments must be (N, 4), got shape {seg.shape}')
    valid = np.all(np.isfinite(seg), axis=1)
    length = np.where(valid, segment_lengths(np.where(valid[:, None], seg, 0)), 0.0)
    valid &= length > 0
    if valid.sum() < 2 or cfg.max_pairs == 0:
        return _empty()
    idx = np.flatnonzero(valid)
    if idx.size > cfg.max_segments:
        idx = np.sort(idx[np.argsort(-length[idx], kind='stable')[:cfg.max_segments]])
    s = seg[idx]
    ln = length[idx]
    ends = np.concatenate([s[:, 0:2], s[:, 2:4]], axis=0)  # endpoint e of seg e % n'
    m = len(idx)
    tol_max = cfg.corner_tol * 2.0 if cfg.corner_tol_rel > 0 else cfg.corner_tol
    ea, eb = _endpoint_pairs(ends, np.r_[ln, ln], 2.0 * tol_max, cfg.max_per_cell,
                             cfg.max_candidates)
    sa, sb = ea % m, eb % m
    # per-pair tolerance; both endpoints within tol of the corner => |e_a - e_b| <= 2 tol
    tol = np.minimum(np.maximum(cfg.corner_tol,
                                cfg.corner_tol_rel * np.minimum(ln[sa], ln[sb])), tol_max)
    gap = ends[ea] - ends[eb]
    keep = (sa != sb) & (gap[:, 0] ** 2 + gap[:, 1] ** 2 <= 4.0 * tol * tol)
    ea, eb, sa, sb, tol = ea[keep], eb[keep], sa[keep], sb[keep], tol[keep]
    if ea.size == 0:
        return _empty()
    lines = segments_to_lines(s)
    d = segment_directions(s)
    cosang = np.abs(np.sum(d[sa] * d[sb], axis=1))
    keep = cosang < math.cos(math.radians(cfg.min_angle_deg))
    ea, eb, sa, sb, tol = ea[keep], eb[keep], sa[keep], sb[keep], tol[keep]
    # Gamma (Eq. 13); lines meeting at >= min_angle_deg are never parallel, so w != 0
    ph = intersect_lines(lines[sa], lines[sb], normalize=False)
    p = ph[:, :2] / ph[:, 2:3]
    da = p - ends[ea]
    db = p - ends[eb]
    t2 = tol * tol
    keep = ((da[:, 0] ** 2 + da[:, 1] ** 2 <= t2) & (db[:, 0] ** 2 + db[:, 1] ** 2 <= t2))
    sa, sb, p = sa[keep], sb[keep], p[keep]
    if sa.size == 0:
        return _empty()
    # one projection per segment pair (two short segments can match at both ends)
    lo, hi = np.minimum(sa, sb), np.maximum(sa, sb)
    _, uniq = np.unique(lo * m + hi, return_index=True)
    sa, sb, p = sa[uniq], sb[uniq], p[uniq]
    rank = np.argsort(-(ln[sa] + ln[sb]), kind='stable')[:cfg.max_pairs]
    sa, sb, p = sa[rank], sb[rank], p[rank]

    if vanishing is not None:
        lab = assign_lvp(s, vanishing, cfg.vp_angle_tol_deg)
        la, lb = lab[sa], lab[sb]
    else:
        la = lb = np.full(sa.shape, -1, dtype=np.int64)
    # ordering: line_s (second) is the VP2 one when exactly one is; else longer is first
    swap_vp2 = (la == 1) & (lb != 1)
    keep_vp2 = (lb == 1) & (la != 1)
    swap_len = ~swap_vp2 & ~keep_vp2 & (ln[sb] > ln[sa])
    swap = swap_vp2 | swap_len
    f_i = np.where(swap, sb, sa)
    s_i = np.where(swap, sa, sb)
    f_vp = np.where(swap, lb, la)
    s_vp = np.where(swap, la, lb)
    manhattan = (f_vp >= 0) & (s_vp >= 0) & (f_vp != s_vp)
    mid = segment_midpoints(s)
    beta_f = projection_angle(mid[f_i], p)
    beta_s = projection_angle(mid[s_i], p)
    if vanishing is not None:
        lvp = np.stack([vanishing.mvp, vanishing.vp2, vanishing.vp3]).astype(np.float64)
        beta_vp = np.stack([projection_angle(np.broadcast_to(v, (len(p), 3)), p)
                            for v in lvp], axis=1)
    else:
        beta_vp = np.full((len(p), 3), np.nan)
    return AngleProjections(first=idx[f_i].astype(np.int64), second=idx[s_i].astype(np.int64),
                            corner=p, first_vp=f_vp.astype(np.int64),
                            second_vp=s_vp.astype(np.int64), manhattan=manhattan,
                            beta_first=beta_f, beta_second=beta_s, beta_vp=beta_vp)
