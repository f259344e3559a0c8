"""Sub-cluster-pairs: Eq. 16-24 of the bending-path paper.

Within one cluster ``B_k`` a surface is composed of two bending angle projections of
opposite sub-clusters: ``Pi^{B_k,E1,E3}`` (Eq. 16-19) or ``Pi^{B_k,E2,E4}`` (Eq. 20-23).
Its four vertices are intersections of the four lines, always listed in the order
``[p_E1, p_E2, p_E3, p_E4]`` (Eq. 17, 21).  Naming the lines of a pair by their role
(with VP2 to the right: ``top`` and ``bottom`` are the ``line_s``, ``left`` and ``right``
the ``line_n``):

- ``Pi^{E1,E3}``: top = s(E1), left = n(E1), bottom = s(E3), right = n(E3);
- ``Pi^{E2,E4}``: bottom = s(E2), left = n(E2), top = s(E4), right = n(E4);
- ``p_E1 = Gamma(top, left)``, ``p_E2 = Gamma(bottom, left)``,
  ``p_E3 = Gamma(bottom, right)``, ``p_E4 = Gamma(top, right)``.

This is Eq. 17 and 21 term by term, and it satisfies the side conditions Eq. 18-19 and
22-23 (the crossing vertices belong to the missing sub-clusters).

Readings chosen
---------------
The paper does not say which E1 goes with which E3.  A candidate pair is kept when its
quad is a real one: the four vertices are finite and within
:attr:`PairConfig.margin_frac` of the image, the quad is convex with an area of at least
:attr:`PairConfig.min_area_frac` of the image, and both angle projections' arms point
along the quad's edges from their own corner (so the two projections bound the same
quad instead of merely sharing a cluster).  Counts are capped: the
:attr:`PairConfig.max_per_subcluster` longest projections of each sub-cluster enter, and
the :attr:`PairConfig.max_pairs` best-supported pairs are returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendpath_ros.core.bending import _geom as g
from bendpath_ros.core.bending.clusters import BendingClusters
from bendpath_ros.core.bending.subclusters import SubClusters


@dataclass(frozen=True)
class PairConfig:
    """Caps and validity tolerances of the sub-cluster-pairs (Eq. 16-24)."""

    max_per_subcluster: int = field(default=24, metadata={
        'description': 'longest projections of each (cluster, sub-cluster) that enter the '
                       'pairing (candidates per cluster and type <= this squared)',
        'range': (1, 200)})
    max_pairs: int = field(default=400, metadata={
        'description': 'cap on the sub-cluster-pairs returned (best supported first)',
        'range': (1, 100000)})
    margin_frac: float = field(default=0.25, metadata={
        'description': 'vertices may lie this fraction of the image size outside it',
        'range': (0.0, 10.0)})
    min_area_frac: float = field(default=2e-4, metadata={
        'description': 'smallest quad area as a fraction of the image area',
        'range': (0.0, 1.0)})
    max_area_frac: float = field(default=0.6, metadata={
        'description': 'largest quad area as a fraction of the image area',
        'range': (0.0, 10.0)})


@dataclass(frozen=True)
class SubClusterPairs:
    """Sub-cluster-pairs ``Pi^{B_k,E1,E3}`` and ``Pi^{B_k,E2,E4}`` (Eq. 24 sets).

    Attributes
    ----------
    cluster : (P,) int array, the ``k`` of ``B_k``.
    kind : (P,) int array, 13 for ``Pi^{E1,E3}``, 24 for ``Pi^{E2,E4}``.
    proj : (P, 2) int array, the two projections (indices into :class:`BendingClusters`).
    lines : (P, 4) int array, segment indices ``[top, left, bottom, right]``.
    vertices : (P, 4, 2) float array, ``[p_E1, p_E2, p_E3, p_E4]`` (Eq. 17, 21), pixels.
    psi : (P, 3) float array, Eq. 32 ``Gamma(line_n^1, line_n^2)``, homogeneous, the
        vanishing point of the surface's receding edges.
    support : (P,) float array, summed length of the four lines, pixels.
    """

    cluster: np.ndarray
    kind: np.ndarray
    proj: np.ndarray
    lines: np.ndarray
    vertices: np.ndarray
    psi: np.ndarray
    support: np.ndarray

    def __len__(self) -> int:
        return int(self.cluster.shape[0])

    def take(self, sel: np.ndarray) -> SubClusterPairs:
        """Return the subset selected by an index or boolean array."""
        return SubClusterPairs(*(getattr(self, f)[sel] for f in self.__dataclass_fields__))

    def sets(self) -> dict[int, dict[int, np.ndarray]]:
        """Eq. 24: ``{k: {13: indices of Pi^{B_k,E1,E3}, 24: indices of Pi^{B_k,E2,E4}}}``."""
        return {k: {t: np.flatnonzero((self.cluster == k) & (self.kind == t))
                    for t in (13, 24)} for k in (1, 2, 3, 4)}


def empty_pairs() -> SubClusterPairs:
    """Return an empty :class:`SubClusterPairs`."""
    i = np.zeros(0, dtype=np.int64)
    return SubClusterPairs(i, i, np.zeros((0, 2), np.int64), np.zeros((0, 4), np.int64),
                           np.zeros((0, 4, 2)), np.zeros((0, 3)), np.zeros(0))


def quad_vertices(lines_h: np.ndarray, far: float = 1e9) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of quads from their ``[top, left, bottom, right]`` homogeneous lines.

    Parameters
    ----------
    lines_h : (P, 4, 3) float array.

    Returns
    -------
    vertices : (P, 4, 2) ``[p_E1, p_E2, p_E3, p_E4]`` pixels.
    finite : (P,) bool, all four intersections finite.
    """
    top, left, bottom, right = (lines_h[:, i] for i in range(4))
    vh = np.stack([g.meet(top, left), g.meet(bottom, left), g.meet(bottom, right),
                   g.meet(top, right)], axis=1)
    w = np.abs(vh[..., 2])
    finite = np.all(w * far > np.linalg.norm(vh[..., :2], axis=-1), axis=1) & np.all(w > 0,
                                                                                     axis=1)
    return g.dehom(vh, far), finite


def convex_area(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed shoelace area ``(P,)`` and convexity ``(P,)`` of ``(P, 4, 2)`` quads."""
    x, y = vertices[..., 0], vertices[..., 1]
    xn, yn = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    area = 0.5 * np.sum(x * yn - xn * y, axis=1)
    e = np.roll(vertices, -1, axis=1) - vertices
    en = np.roll(e, -1, axis=1)
    cross = e[..., 0] * en[..., 1] - e[..., 1] * en[..., 0]
    convex = np.all(cross > 0, axis=1) | np.all(cross < 0, axis=1)
    return area, convex


def _top(idx: np.ndarray, support: np.ndarray, cap: int) -> np.ndarray:
    if idx.size > cap:
        idx = idx[np.argsort(-support[idx], kind='stable')[:cap]]
    return idx


def build_pairs(segments: np.ndarray, clusters: BendingClusters, subs: SubClusters,
                image_shape: tuple[int, int], config: PairConfig | None = None
                ) -> SubClusterPairs:
    """Eq. 16-24: every valid sub-cluster-pair of every cluster, vertices and Psi.

    Parameters
    ----------
    segments : (N, 4) float array
    clusters, subs : the outputs of the cluster and sub-cluster stages (aligned, K rows).
    image_shape : (H, W)
    config : PairConfig, optional

    Returns
    -------
    SubClusterPairs
    """
    cfg = config or PairConfig()
    if len(clusters) == 0:
        return empty_pairs()
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    lines_all = g.seg_lines(segments)
    mid = g.seg_mid(segments)
    h, w = float(image_shape[0]), float(image_shape[1])
    chunks = []
    for k in (1, 2, 3, 4):
        in_k = clusters.cluster == k
        e = [_top(np.flatnonzero(in_k & (subs.sub == s)), clusters.support,
                  cfg.max_per_subcluster) for s in (1, 2, 3, 4)]
        for kind, a_idx, b_idx in ((13, e[0], e[2]), (24, e[1], e[3])):
            if a_idx.size == 0 or b_idx.size == 0:
                continue
            a, b = np.meshgrid(a_idx, b_idx, indexing='ij')
            chunks.append((k, kind, a.ravel(), b.ravel()))
    if not chunks:
        return empty_pairs()
    cl = np.concatenate([np.full(c[2].size, c[0]) for c in chunks])
    kind = np.concatenate([np.full(c[2].size, c[1]) for c in chunks])
    pa = np.concatenate([c[2] for c in chunks])
    pb = np.concatenate([c[3] for c in chunks])
    sa, na = clusters.line_s[pa], clusters.line_n[pa]
    sb, nb = clusters.line_s[pb], clusters.line_n[pb]
    is13 = kind == 13
    top = np.where(is13, sa, sb)
    bottom = np.where(is13, sb, sa)
    lines = np.stack([top, na, bottom, nb], axis=1)
    verts, finite = quad_vertices(lines_all[lines])
    area, convex = convex_area(verts)
    ok = finite & convex & (np.abs(area) >= cfg.min_area_frac * h * w)
    ok &= np.abs(area) <= cfg.max_area_frac * h * w
    mx, my = cfg.margin_frac * w, cfg.margin_frac * h
    ok &= np.all((verts[..., 0] >= -mx) & (verts[..., 0] <= w + mx)
                 & (verts[..., 1] >= -my) & (verts[..., 1] <= h + my), axis=1)
    ok &= (top != bottom) & (na != nb)
    # Arms along the quad's edges.  Corner of a: E1 (13) or E2 (24); of b: E3 or E4.
    ca = np.where(is13, 0, 1)
    cb = np.where(is13, 2, 3)
    rows = np.arange(verts.shape[0])
    vca, vcb = verts[rows, ca], verts[rows, cb]
    # From E1 the s arm goes to E4 and the n arm to E2; from E2: s->E3, n->E1;
    # from E3: s->E2, n->E4; from E4: s->E1, n->E3.
    s_to = np.array([3, 2, 1, 0])
    n_to = np.array([1, 0, 3, 2])

    def arms_ok(v, c, s_idx, n_idx):
        ds = mid[s_idx] - v
        dn = mid[n_idx] - v
        es = verts[rows, s_to[c]] - v
        en = verts[rows, n_to[c]] - v
        return (np.sum(ds * es, axis=1) > 0) & (np.sum(dn * en, axis=1) > 0)

    ok &= arms_ok(vca, ca, sa, na) & arms_ok(vcb, cb, sb, nb)
    sel = np.flatnonzero(ok)
    if sel.size == 0:
        return empty_pairs()
    length = g.seg_len(segments)
    support = length[lines[sel]].sum(axis=1)
    order = np.argsort(-support, kind='stable')[:cfg.max_pairs]
    sel = sel[order]
    psi = g.meet(lines_all[na[sel]], lines_all[nb[sel]])   # Eq. 32
    return SubClusterPairs(cl[sel], kind[sel], np.stack([pa[sel], pb[sel]], axis=1),
                           lines[sel], verts[sel], psi, support[order])
