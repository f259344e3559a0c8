"""Tests of angle projections (Eq. 3), their corners (Eq. 13) and betas (Eq. 4-8)."""

import math

import numpy as np
import pytest

from bendpath_ros.core.angle_projections import (
    AngleProjectionConfig,
    assign_lvp,
    find_angle_projections,
)
from bendpath_ros.core.lines import intersect_lines, segment_lengths, segments_to_lines
from bendpath_ros.core.types import VanishingPoints


def _vps(mvp, vp2, vp3):
    pts = np.array([mvp, vp2, vp3], float)
    return VanishingPoints(mvp=pts[0], vp2=pts[1], vp3=pts[2], vps=pts,
                           segment_vp=np.zeros(0, int), confidence=1.0)


def _brute_force(seg, cfg):
    """All N^2 pairs, the reference the grid search must reproduce."""
    out = set()
    ln = segment_lengths(seg)
    lines = segments_to_lines(seg)
    for i in range(len(seg)):
        for j in range(i + 1, len(seg)):
            di = seg[i, 2:] - seg[i, :2]
            dj = seg[j, 2:] - seg[j, :2]
            c = abs(di @ dj) / (np.linalg.norm(di) * np.linalg.norm(dj))
            if c >= math.cos(math.radians(cfg.min_angle_deg)):
                continue
            p = intersect_lines(lines[i], lines[j])
            if p[2] != 1:
                continue
            tol = min(max(cfg.corner_tol, cfg.corner_tol_rel * min(ln[i], ln[j])),
                      2 * cfg.corner_tol)
            ei = np.min(np.hypot(*(seg[i].reshape(2, 2) - p[:2]).T))
            ej = np.min(np.hypot(*(seg[j].reshape(2, 2) - p[:2]).T))
            if ei <= tol and ej <= tol:
                out.add((i, j))
    return out


def test_l_corner_found_with_corner_and_betas():
    # corner at (100, 100): one line goes right and down a little, one goes up
    seg = np.array([[102, 101, 200, 130], [100, 97, 98, 20], [400, 400, 450, 420.]])
    ap = find_angle_projections(seg, None)
    assert len(ap) == 1
    assert {int(ap.first[0]), int(ap.second[0])} == {0, 1}
    exact = intersect_lines(segments_to_lines(seg[:1]), segments_to_lines(seg[1:2]))[0]
    np.testing.assert_allclose(ap.corner[0], exact[:2])
    assert np.linalg.norm(ap.corner[0] - [100, 100]) < 4
    # literal atan of the slope (y down): the right-and-down line has a small positive
    # beta; the upward line leans left (dx < 0, dy < 0), so its beta is close to +pi/2
    b = {int(ap.first[0]): ap.beta_first[0], int(ap.second[0]): ap.beta_second[0]}
    assert 0.2 < b[0] < 0.4
    assert 1.4 < b[1] < math.pi / 2
    assert not ap.manhattan[0] and ap.first_vp[0] == -1


def test_t_junction_parallel_and_far_pairs_are_not_corners():
    seg = np.array([
        [0, 50, 100, 50.], [50, 52, 50, 150.],      # T: meets the middle of the first
        [200, 0, 300, 0.], [200, 3, 300, 3.],       # parallel, close
        [500, 500, 600, 500.], [640, 520, 640, 600.],  # L but 40 px apart
    ])
    assert len(find_angle_projections(seg, None)) == 0


def test_grid_search_matches_brute_force():
    rng = np.random.default_rng(0)
    p0 = rng.uniform(0, 200, (150, 2))
    ang = rng.uniform(0, np.pi, 150)
    ln = rng.uniform(5, 60, 150)
    seg = np.c_[p0, p0 + ln[:, None] * np.c_[np.cos(ang), np.sin(ang)]]
    cfg = AngleProjectionConfig()
    ap = find_angle_projections(seg, None, cfg)
    got = {(min(a, b), max(a, b))
           for a, b in zip(ap.first.tolist(), ap.second.tolist(), strict=True)}
    ref = _brute_force(seg, cfg)
    assert len(ref) > 30
    assert got == ref


def test_manhattan_labels_order_and_beta_vp():
    mvp, vp2, vp3 = [320, 240, 1], [1, 0, 0], [0, 1, 0]
    vps = _vps(mvp, vp2, vp3)
    seg = np.array([
        [100, 400, 100, 300.],                       # vertical -> VP3, ends at (100, 300)
        [100, 300, 160, 300.],                       # horizontal -> VP2, corner (100, 300)
        [400, 100, 400, 40.], [400, 100, 360, 70.],  # vertical + towards MVP? (no)
        [500, 300, 440, 280.],                       # towards MVP, from (500, 300)
        [500, 300, 500, 400.],                       # vertical from (500, 300)
        [200, 100, 230, 100.], [200, 100, 240, 102.],  # two near-horizontal, 3 degrees
    ])
    ap = find_angle_projections(seg, vps)
    pairs = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(ap.first, ap.second, strict=True))}
    assert (0, 1) in pairs                           # VP2 line is `second` (line_s)
    k = pairs[(0, 1)]
    assert ap.first_vp[k] == 2 and ap.second_vp[k] == 1 and ap.manhattan[k]
    np.testing.assert_allclose(ap.beta_vp[k], [math.atan(-60 / 220), 0.0, math.pi / 2])
    k2 = [i for (a, b), i in pairs.items() if {a, b} == {4, 5}][0]
    assert ap.manhattan[k2] and {ap.first_vp[k2], ap.second_vp[k2]} == {0, 2}
    k3 = [i for (a, b), i in pairs.items() if {a, b} == {2, 3}][0]
    assert not ap.manhattan[k3]
    assert not any({a, b} == {6, 7} for a, b in pairs)  # below min_angle_deg
    np.testing.assert_array_equal(assign_lvp(seg[:2], vps), [2, 1])


def test_same_vp_is_not_manhattan():
    vps = _vps([320, 240, 1], [1, 0, 0], [0, 1, 0])
    # two lines through the MVP meeting at a corner near it are both MVP lines
    seg = np.array([[316, 238, 220, 190.], [316, 239, 220, 215.]])
    ap = find_angle_projections(seg, vps, AngleProjectionConfig(min_angle_deg=5))
    assert len(ap) == 1
    assert ap.first_vp[0] == 0 and ap.second_vp[0] == 0 and not ap.manhattan[0]


def test_caps_and_bad_input():
    rng = np.random.default_rng(1)
    p0 = rng.uniform(0, 100, (3000, 2))
    ang = rng.uniform(0, np.pi, 3000)
    seg = np.c_[p0, p0 + 20 * np.c_[np.cos(ang), np.sin(ang)]]
    ap = find_angle_projections(seg, None, AngleProjectionConfig(max_pairs=50))
    assert len(ap) == 50
    s = segment_lengths(seg)
    assert np.all(np.diff(s[ap.first] + s[ap.second]) <= 1e-9)
    ap2 = find_angle_projections(seg, None, AngleProjectionConfig(max_candidates=1000))
    assert len(ap2) <= 1000
    assert len(find_angle_projections(np.zeros((0, 4)), None)) == 0
    assert len(find_angle_projections(np.full((4, 4), np.nan), None)) == 0
    with pytest.raises(ValueError):
        find_angle_projections(np.zeros((3, 3)), None)
