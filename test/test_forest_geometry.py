"""Forest-road stages on constructed scenes with known geometry (Eq. 3-16)."""

import cv2
import numpy as np
import pytest

from bendpath_ros.core.forest.contour import ContourConfig, contour_lines, project_to_bottom
from bendpath_ros.core.forest.evidence import find_evidence
from bendpath_ros.core.forest.road import label_mask, rasterise, surface_polygons
from bendpath_ros.core.forest.road_vp import RoadVPConfig, road_vanishing_point
from bendpath_ros.core.forest.trunks import TrunkConfig, find_trunk_pairs
from bendpath_ros.core.types import Label

W, H = 320, 240
P1 = np.array([150.0, 80.0])
# Road edges: from P1 to these bottom points (y = H).
LEFT_FOOT, RIGHT_FOOT = np.array([40.0, H]), np.array([280.0, H])


def _edge_point(foot: np.ndarray, y: float) -> np.ndarray:
    t = (y - P1[1]) / (foot[1] - P1[1])
    return P1 + t * (foot - P1)


def _trunk(x: float, y_bottom: float, height: float, width: float = 6.0) -> np.ndarray:
    """Two vertical edges of a trunk: (2, 4) segments."""
    return np.array([[x, y_bottom - height, x, y_bottom],
                     [x + width, y_bottom - height, x + width, y_bottom]])


def _scene_segments() -> tuple[np.ndarray, int, int]:
    """Trunks standing on the road edges, plus evidence lines along the edges."""
    trunks = []
    for y in (120.0, 150.0, 190.0):
        left = _edge_point(LEFT_FOOT, y)
        right = _edge_point(RIGHT_FOOT, y)
        trunks.append(_trunk(left[0] - 8.0, y, 40.0))
        trunks.append(_trunk(right[0] + 2.0, y, 40.0))
    trunks = np.concatenate(trunks)
    edges = []
    for foot in (LEFT_FOOT, RIGHT_FOOT):
        for y0, y1 in ((100.0, 130.0), (140.0, 180.0), (190.0, 235.0)):
            a, b = _edge_point(foot, y0), _edge_point(foot, y1)
            edges.append([a[0], a[1], b[0], b[1]])
    return np.concatenate([trunks, np.array(edges)]), len(trunks), len(edges)


def test_trunk_pairs_cluster_left_and_right_of_p1():
    seg, n_trunk, _ = _scene_segments()
    pairs = find_trunk_pairs(seg, P1[0], W, TrunkConfig())
    assert len(pairs.pairs) == n_trunk // 2
    # Every pair is the two edges of one trunk: consecutive indices 2k, 2k+1.
    assert sorted(map(tuple, np.sort(pairs.pairs, axis=1))) == [
        (2 * k, 2 * k + 1) for k in range(n_trunk // 2)]
    mid_x = (seg[pairs.pairs[:, 0], 0] + seg[pairs.pairs[:, 0], 2]) / 2
    assert np.all(pairs.cluster[mid_x < P1[0]] == 1)
    assert np.all(pairs.cluster[mid_x > P1[0]] == 2)
    assert set(pairs.cluster.tolist()) == {1, 2}


def test_trunk_pairs_reject_oblique_and_distant_lines():
    seg = np.array([[10, 10, 40, 60], [14, 10, 44, 60],     # oblique pair: not trunks
                    [100, 10, 100, 60], [160, 10, 160, 60]], float)  # too far apart
    assert len(find_trunk_pairs(seg, 50.0, 320.0).pairs) == 0


def test_projection_to_bottom_edge_follows_the_ray_from_p1():
    pts = np.array([[100.0, 160.0], [200.0, 120.0], [120.0, 70.0]])
    proj = project_to_bottom(P1, pts, H)
    assert proj.shape == (2, 2)                       # the point above P1 is dropped
    for p, q in zip(pts[:2], proj, strict=True):
        # q is on the bottom edge and collinear with P1 and p.
        assert q[1] == H
        cross = (p[0] - P1[0]) * (q[1] - P1[1]) - (p[1] - P1[1]) * (q[0] - P1[0])
        assert abs(cross) < 1e-6


@pytest.mark.parametrize('extreme', ['outer', 'inner'])
def test_contour_lines_run_along_the_road_edges(extreme):
    seg, _, _ = _scene_segments()
    pairs = find_trunk_pairs(seg, P1[0], W)
    contour = contour_lines(seg, pairs, P1, (H, W), ContourConfig(extreme=extreme))
    assert contour.from_trunks.all()
    # The trunk feet lie on (left) / beside (right) the road edges; the projections of
    # the outer edges bound the road from outside, the inner ones from inside.
    left_x, right_x = contour.eta[:, 0]
    assert left_x < P1[0] < right_x
    if extreme == 'outer':
        assert LEFT_FOOT[0] - 60 < left_x < LEFT_FOOT[0]
        assert RIGHT_FOOT[0] < right_x < RIGHT_FOOT[0] + 60
    else:
        assert left_x < LEFT_FOOT[0] + 40 and right_x > RIGHT_FOOT[0] - 40
        assert left_x > contour_lines(seg, pairs, P1, (H, W)).eta[0, 0]
    # Both lines pass through P1 (Eq. 10-11).
    p1h = np.array([P1[0], P1[1], 1.0])
    assert np.allclose(contour.lines @ p1h, 0.0, atol=1e-6)


def test_contour_without_trunks_falls_back_to_image_corners():
    contour = contour_lines(np.zeros((0, 4)), find_trunk_pairs(np.zeros((0, 4)), P1[0], W),
                            P1, (H, W))
    assert not contour.from_trunks.any()
    assert contour.eta[0, 0] == 0.0 and contour.eta[1, 0] == W - 1.0


def test_evidence_lines_are_the_road_edges_and_the_polygon_covers_the_road():
    seg, n_trunk, n_edges = _scene_segments()
    pairs = find_trunk_pairs(seg, P1[0], W)
    contour = contour_lines(seg, pairs, P1, (H, W))
    ev = find_evidence(seg, contour, W)
    edge_idx = np.arange(n_trunk, n_trunk + n_edges)
    assert set(edge_idx.tolist()) <= set(ev.index.tolist())
    # No vertical trunk edge supports an oblique contour line.
    assert not set(range(n_trunk)) & set(ev.index.tolist())
    # Left-edge segments support Psi^1, right-edge ones Psi^2.
    side = dict(zip(ev.index.tolist(), ev.side.tolist(), strict=True))
    assert all(side[i] == 1 for i in edge_idx[:n_edges // 2])
    assert all(side[i] == 2 for i in edge_idx[n_edges // 2:])

    polys = surface_polygons(seg, ev, contour)
    road = rasterise(polys, (H, W))
    truth = np.zeros((H, W), np.uint8)
    cv2.fillPoly(truth, [np.round([LEFT_FOOT, RIGHT_FOOT, P1]).astype(np.int32)], 1)
    rows = np.zeros(H, bool)                 # Eq. 16: each S^j spans its own rows only
    for y0, y1 in ((100, 130), (140, 180), (190, 235)):
        rows[y0:y1] = True
    truth = truth.astype(bool) & rows[:, None]
    iou = (road & truth).sum() / (road | truth).sum()
    assert iou > 0.9
    labels = label_mask(road, contour)
    assert labels[200, 160] == Label.PATH_FLOOR
    assert labels[200, 5] == Label.LEFT_SIDE
    assert labels[200, W - 5] == Label.RIGHT_SIDE
    assert labels[10, 160] == Label.OVERHEAD


def test_road_vanishing_point_of_converging_ruts():
    seg, n_trunk, _ = _scene_segments()
    cfg = RoadVPConfig(grid_x=(0.1, 0.9, 65), grid_y=(0.15, 0.7, 34))
    vp = road_vanishing_point(seg, (H, W), cfg)
    assert np.hypot(*(vp.point - P1)) < 8.0
    # All voting length agrees: confidence = voting length / (full_length * W).
    ruts = seg[n_trunk:]
    length = np.hypot(ruts[:, 2] - ruts[:, 0], ruts[:, 3] - ruts[:, 1]).sum()
    assert vp.confidence == pytest.approx(length / (cfg.full_length * W), rel=0.05)
    # The vertical trunk edges do not vote: trunks alone give no road VP.
    assert road_vanishing_point(seg[:n_trunk], (H, W), cfg).confidence == 0.0
