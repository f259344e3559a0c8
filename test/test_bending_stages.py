"""Bending stages on hand-built angle projections: Table 1, Table 2, Eq. 16-24, Eq. 25-30."""

import numpy as np
import pytest

from bendpath_ros.core.bending.clusters import ClusterConfig, beta, classify_bending, table1
from bendpath_ros.core.bending.pairs import PairConfig, build_pairs, convex_area
from bendpath_ros.core.bending.subclusters import assign_subclusters, gamma_s, table2
from bendpath_ros.core.bending.surfaces import combine, orientation_residual

MVP = np.array([320.0, 240.0, 1.0])
VP2 = np.array([1.0, 0.0, 0.0])          # horizontal, at infinity
VP3 = np.array([0.0, 1.0, 0.0])          # vertical, at infinity


def _projection(corner, beta_n, length=50.0):
    """line_s horizontal to the right of the corner, line_n along direction beta_n."""
    c = np.asarray(corner, float)
    s = np.array([*c, *(c + [60.0, 0.0])])
    n = np.array([*c, *(c + length * np.array([np.cos(beta_n), np.sin(beta_n)]))])
    return s, n


# (corner, beta of line_n, expected cluster): Table 1 row by row.  From a corner
# below-right of the MVP the interval (phi~, Phi~) is (-pi/2, pi/4); below-left
# (-pi/4, pi/2); above-left (pi/4, pi/2); above-right (-pi/2, -pi/4).
TABLE1 = [
    ((420, 340), 1.2, 1),    # x>x_M, y>y_M, beta not in -> 1
    ((220, 340), 0.6, 1),    # x<x_M, y>y_M, in -> 1
    ((420, 340), -0.6, 2),   # x>x_M, y>y_M, in -> 2
    ((220, 340), -1.2, 2),   # x<x_M, y>y_M, not in -> 2
    ((220, 140), -0.6, 3),   # x<x_M, y<y_M, not in -> 3
    ((420, 140), -1.2, 3),   # x>x_M, y<y_M, in -> 3
    ((420, 140), 0.6, 4),    # x>x_M, y<y_M, not in -> 4
    ((220, 140), 1.2, 4),    # x<x_M, y<y_M, in -> 4
]


@pytest.mark.parametrize('corner,beta_n,expected', TABLE1)
def test_table1_each_row(corner, beta_n, expected):
    s, n = _projection(corner, beta_n)
    seg = np.stack([s, n])
    c = classify_bending(seg, np.array([1]), np.array([0]), np.array([corner], float),
                         np.array([False]), np.array([1, -1]), MVP, VP2, VP3)
    assert len(c) == 1
    assert int(c.cluster[0]) == expected
    assert int(c.line_s[0]) == 0 and int(c.line_n[0]) == 1     # Eq. 11 picks line_s
    assert c.beta_n1[0] == pytest.approx(beta_n)                # Eq. 4


def test_table1_interval_from_eq9_10():
    # phi~ / Phi~ are min / max of beta_MVP and beta_VP3 (Eq. 9-10).
    corner = np.array([[420.0, 340.0]])
    b = beta(corner, MVP[None, :2])
    assert b[0] == pytest.approx(np.pi / 4)
    cl = table1(corner, np.array([np.pi / 4 + 0.01]), MVP[:2], np.array([-np.pi / 2]),
                np.array([np.pi / 4]))
    assert cl[0] == 1                       # just outside the open interval


def test_non_bending_projections_are_excluded():
    s, n = _projection((420, 340), 1.2)
    seg = np.stack([s, n])
    corner = np.array([[420.0, 340.0]])
    manhattan = classify_bending(seg, np.array([1]), np.array([0]), corner,
                                 np.array([True]), np.array([1, -1]), MVP, VP2, VP3)
    assert len(manhattan) == 0
    # line_n converging to an LVP (here labelled MVP) is not a bending projection.
    conv = classify_bending(seg, np.array([1]), np.array([0]), corner, np.array([False]),
                            np.array([1, 0]), MVP, VP2, VP3)
    assert len(conv) == 0
    # No line pointing at VP2 within the Eq. 11 tolerance.
    s2, n2 = _projection((420, 340), 1.2)
    s2[3] += 30.0                            # tilt line_s by ~27 degrees
    tilted = classify_bending(np.stack([s2, n2]), np.array([1]), np.array([0]), corner,
                              np.array([False]), np.array([-1, -1]), MVP, VP2, VP3,
                              ClusterConfig(vp2_tol_rad=np.deg2rad(6)))
    assert len(tilted) == 0


def test_eq11_assigns_line_s_regardless_of_order():
    s, n = _projection((420, 340), 1.2)
    seg = np.stack([n, s])                   # line_s is segment 1 now
    c = classify_bending(seg, np.array([0]), np.array([1]), np.array([[420.0, 340.0]]),
                         np.array([False]), np.array([-1, 1]), MVP, VP2, VP3)
    assert int(c.line_s[0]) == 1 and int(c.line_n[0]) == 0


def test_projection_cap():
    rng = np.random.default_rng(0)
    segs, firsts, seconds, corners = [], [], [], []
    for k in range(50):
        c = rng.uniform(100, 500, 2)
        s, n = _projection(c, 1.2, length=20 + k)
        segs += [s, n]
        firsts.append(2 * k + 1)
        seconds.append(2 * k)
        corners.append(c)
    seg = np.array(segs)
    c = classify_bending(seg, np.array(firsts), np.array(seconds), np.array(corners),
                         np.zeros(50, bool), np.tile([1, -1], 50), MVP, VP2, VP3,
                         ClusterConfig(max_projections=7))
    assert len(c) == 7
    assert np.all(np.diff(c.support) <= 0)   # longest kept


# Table 2: (line_s direction, line_n direction) -> E.
TABLE2 = [
    ((1, 0), (0.3, 1), 1),     # towards VP2, line_n down  -> E1
    ((1, 0), (0.3, -1), 2),    # towards VP2, up           -> E2
    ((-1, 0), (-0.3, -1), 3),  # away from VP2, up         -> E3
    ((-1, 0), (-0.3, 1), 4),   # away from VP2, down       -> E4
    ((0, 1), (1, 0.2), 0),     # gamma_s = pi/2: neither -> 0 nor -> pi
]


@pytest.mark.parametrize('ds,dn,expected', TABLE2)
def test_table2_each_row(ds, dn, expected):
    corner = np.array([[300.0, 300.0]])
    mid_s = corner + 30 * np.array([ds])
    g = gamma_s(corner, mid_s, VP2)
    y_n = 30 * np.array([dn[1]])
    assert int(table2(g, y_n)[0]) == expected


def test_gamma_s_with_finite_vp2():
    corner = np.array([[300.0, 300.0], [300.0, 300.0]])
    vp2 = np.array([1000.0, 300.0, 1.0])
    g = gamma_s(corner, corner + [[20.0, 0.0], [-20.0, 0.0]], vp2)
    np.testing.assert_allclose(g, [0.0, np.pi], atol=1e-9)


# A trapezoid quad: top y=300 (x 200..400), bottom y=400 (x 150..450); its receding
# edges meet at Psi = (300, 100).
TL, BL, BR, TR = (200.0, 300.0), (150.0, 400.0), (450.0, 400.0), (400.0, 300.0)


def _quad_projections(offset=(0.0, 0.0)):
    """Segments and clusters of the E1 (top-left) and E3 (bottom-right) corners."""
    o = np.array(offset)
    tl, bl, br, tr = (np.array(p) + o for p in (TL, BL, BR, TR))
    top = np.array([*tl, *(tl + 0.6 * (tr - tl))])       # line_s of E1, towards VP2
    left = np.array([*tl, *(tl + 0.6 * (bl - tl))])      # line_n of E1, down
    bottom = np.array([*br, *(br + 0.6 * (bl - br))])    # line_s of E3, away from VP2
    right = np.array([*br, *(br + 0.6 * (tr - br))])     # line_n of E3, up
    return np.stack([top, left, bottom, right]), tl, br


def _clusters_for(seg, corners, k=1):
    from bendpath_ros.core.bending.clusters import BendingClusters
    n = len(corners)
    return BendingClusters(
        index=np.arange(n), line_s=np.arange(0, 2 * n, 2), line_n=np.arange(1, 2 * n, 2),
        corner=np.array(corners, float), cluster=np.full(n, k), beta_n1=np.zeros(n),
        beta_n2=np.zeros(n), phi_lo=np.zeros(n), phi_hi=np.zeros(n),
        support=np.full(n, 100.0))


def test_pair_vertices_and_psi_eq16_24():
    seg, tl, br = _quad_projections()
    cl = _clusters_for(seg, [tl, br])
    subs = assign_subclusters(seg, cl, VP2)
    assert subs.sub.tolist() == [1, 3]
    pairs = build_pairs(seg, cl, subs, (480, 640))
    assert len(pairs) == 1
    assert pairs.kind[0] == 13 and pairs.cluster[0] == 1
    np.testing.assert_allclose(pairs.vertices[0], [TL, BL, BR, TR], atol=1e-6)
    psi = pairs.psi[0] / pairs.psi[0, 2]
    np.testing.assert_allclose(psi[:2], [300.0, 100.0], atol=1e-6)
    area, convex = convex_area(pairs.vertices)
    assert convex[0] and abs(area[0]) == pytest.approx(0.5 * (200 + 300) * 100)
    sets = pairs.sets()
    assert sets[1][13].tolist() == [0] and sets[1][24].size == 0


def test_pair_e2_e4_uses_eq21_order():
    seg_q, tl, br = _quad_projections()
    bl, tr = np.array(BL), np.array(TR)
    bottom = np.array([*bl, *(bl + 0.6 * (np.array(BR) - bl))])   # s of E2, towards VP2
    left = np.array([*bl, *(bl + 0.6 * (np.array(TL) - bl))])     # n of E2, up
    top = np.array([*tr, *(tr + 0.6 * (np.array(TL) - tr))])      # s of E4, away
    right = np.array([*tr, *(tr + 0.6 * (np.array(BR) - tr))])    # n of E4, down
    seg = np.stack([bottom, left, top, right])
    cl = _clusters_for(seg, [bl, tr])
    subs = assign_subclusters(seg, cl, VP2)
    assert subs.sub.tolist() == [2, 4]
    pairs = build_pairs(seg, cl, subs, (480, 640))
    assert len(pairs) == 1 and pairs.kind[0] == 24
    np.testing.assert_allclose(pairs.vertices[0], [TL, BL, BR, TR], atol=1e-6)
    del seg_q


def test_pair_rejected_when_arms_do_not_bound_the_quad():
    seg, tl, br = _quad_projections()
    # Move the E3 projection above-left of E1: its arms point away from the quad.
    seg2, _, br2 = _quad_projections(offset=(-300.0, -250.0))
    seg = np.concatenate([seg[:2], seg2[2:]])
    cl = _clusters_for(seg, [tl, br2])
    subs = assign_subclusters(seg, cl, VP2)
    assert len(build_pairs(seg, cl, subs, (480, 640))) == 0


def test_pairs_only_within_one_cluster_and_capped():
    seg, tl, br = _quad_projections()
    cl = _clusters_for(seg, [tl, br])
    from dataclasses import replace
    cl2 = replace(cl, cluster=np.array([1, 2]))
    subs = assign_subclusters(seg, cl2, VP2)
    assert len(build_pairs(seg, cl2, subs, (480, 640))) == 0
    subs = assign_subclusters(seg, cl, VP2)
    assert len(build_pairs(seg, cl, subs, (480, 640), PairConfig(max_pairs=0))) == 0


def _pairs(quads, psis):
    from bendpath_ros.core.bending.pairs import SubClusterPairs
    n = len(quads)
    return SubClusterPairs(
        cluster=np.arange(1, n + 1) % 4 + 1, kind=np.full(n, 13),
        proj=np.zeros((n, 2), np.int64), lines=np.zeros((n, 4), np.int64),
        vertices=np.array(quads, float), psi=np.array(psis, float),
        support=np.arange(n, 0, -1, dtype=float) * 100)


def test_combination_of_adjacent_quads_eq28_30():
    near = [TL, BL, BR, TR]
    far = [(230.0, 240.0), TL, TR, (370.0, 240.0)]        # its bottom edge = near's top
    # Psi of the far plane on the vertical through Psi_near (VP3 vertical at infinity).
    pairs = _pairs([near, far], [[300.0, 100.0, 1.0], [300.0, 40.0, 1.0]])
    c = combine(pairs, VP3, (480, 640))
    assert c.near.tolist() == [0] and c.far.tolist() == [1]
    assert c.in_combination.tolist() == [True, True]
    assert c.gap[0] == pytest.approx(0.0)


def test_distant_quads_fail_integrity():
    near = [TL, BL, BR, TR]
    far = [(p[0] + 200.0, p[1] - 150.0) for p in near]
    pairs = _pairs([near, far], [[300.0, 100.0, 1.0], [500.0, 40.0, 1.0]])
    c = combine(pairs, VP3, (480, 640))
    assert c.near.size == 0 and not c.in_combination.any()


def test_orientation_constraint_eq30():
    near = [TL, BL, BR, TR]
    far = [(230.0, 240.0), TL, TR, (370.0, 240.0)]
    off = _pairs([near, far], [[300.0, 100.0, 1.0], [420.0, 40.0, 1.0]])
    assert combine(off, VP3, (480, 640)).near.size == 0
    # Same Psi: a straight continuation passes.
    same = _pairs([near, far], [[300.0, 100.0, 1.0], [300.0, 100.0, 1.0]])
    assert combine(same, VP3, (480, 640)).near.size == 1
    r = orientation_residual(np.array([[300.0, 100.0, 1.0]]), np.array([[420.0, 40.0, 1.0]]),
                             VP3, (480, 640), 0.0)
    assert r[0] == pytest.approx(np.arctan2(120.0, 60.0), abs=1e-6)
