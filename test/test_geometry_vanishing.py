"""Tests of the uncalibrated Manhattan vanishing points (Eq. 2) on known geometry."""

import math

import numpy as np
import pytest

from bendpath_ros.core import vanishing as vmod
from bendpath_ros.core.lines import detect_segments
from bendpath_ros.core.vanishing import VanishingConfig, estimate_vanishing_points
from bendpath_ros.evaluation.vp_scenes import ground_truth_vps, render_scene, rotation

W, H = 640, 480


def _dirs(p, f, w=W, h=H):
    p = np.asarray(p, float).reshape(-1, 3)
    cx, cy = (w - 1) / 2, (h - 1) / 2
    d = np.stack([(p[:, 0] - p[:, 2] * cx) / f, (p[:, 1] - p[:, 2] * cy) / f, p[:, 2]], 1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _angle(a, b, f):
    """Undirected angle (degrees) between the directions of two homogeneous points."""
    c = abs(float(_dirs(a, f)[0] @ _dirs(b, f)[0]))
    return math.degrees(math.acos(min(1.0, c)))


def _synthetic_segments(rot, f, n_per_axis=(25, 25, 25), noise=0.3, seed=0):
    """Project random 3D segments parallel to the world axes; (N, 4) and their axis."""
    rng = np.random.default_rng(seed)
    k = np.array([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1]])
    segs, axis = [], []
    for a, cnt in enumerate(n_per_axis):
        for _ in range(cnt):
            for _try in range(50):
                p0 = rng.uniform([-4, -3, 4], [4, 3, 14])
                p1 = p0.copy()
                p1[a] += rng.uniform(0.5, 2.0)
                c0, c1 = rot @ p0, rot @ p1
                if c0[2] < 0.5 or c1[2] < 0.5:
                    continue
                u0, u1 = (k @ c0)[:2] / c0[2], (k @ c1)[:2] / c1[2]
                if (np.all((u0 > 0) & (u0 < [W, H])) and np.all((u1 > 0) & (u1 < [W, H]))
                        and np.hypot(*(u1 - u0)) > 15):
                    segs.append(np.r_[u0, u1] + rng.normal(0, noise, 4))
                    axis.append(a)
                    break
    return np.array(segs), np.array(axis)


ROTATIONS = {
    'identity (x, y at infinity)': (rotation(0, 0, 0), 600.0),
    'yaw 20 pitch -8': (rotation(20, -8, 0), 500.0),
    'yaw -35 roll 4': (rotation(-35, 3, 4), 800.0),
    'pitch 15 (finite vertical)': (rotation(5, 15, 0), 450.0),
}


@pytest.mark.parametrize('name', list(ROTATIONS))
def test_synthetic_segments_recover_manhattan_frame(name):
    rot, f = ROTATIONS[name]
    seg, axis = _synthetic_segments(rot, f)
    vp = estimate_vanishing_points(seg, (H, W))
    gt = ground_truth_vps(rot, f, W, H)
    # roles: VP3 is the world vertical (y axis) and MVP the depth axis (nearest the centre)
    assert _angle(vp.vp3, gt[1], f) < 1.0
    assert _angle(vp.mvp, gt[2], f) < 1.0
    assert _angle(vp.vp2, gt[0], f) < 1.5
    assert vp.confidence > 0.7
    # focal length from Manhattan orthogonality, when determined
    if name.startswith('identity'):
        assert vp.vp2[2] == 0 or abs(vp.vp2[0]) > 1e5  # at (or practically at) infinity
    else:
        assert vp.focal_px == pytest.approx(f, rel=0.08)
    # segment support: labels follow the axes (x->VP2=1, y->VP3=2, z->MVP=0)
    expect = np.array([1, 2, 0])[axis]
    assert np.mean(vp.segment_vp == expect) > 0.85
    # the normalisation contract of types.VanishingPoints
    for p in vp.vps:
        assert p[2] == 1.0 or (p[2] == 0.0 and abs(np.hypot(p[0], p[1]) - 1) < 1e-9)


@pytest.mark.parametrize('kind,rot', [('corridor', None), ('corridor', rotation(0, 0, 0)),
                                      ('boxes', rotation(10, -5, 0)),
                                      ('boxes', rotation(-20, 6, 3))])
def test_rendered_scenes_within_two_degrees(kind, rot):
    sc = render_scene(kind, rot=rot, seed=1)
    seg = detect_segments(sc.image)
    vp = estimate_vanishing_points(seg, sc.image.shape)
    assert _angle(vp.vp3, sc.vps[1], sc.focal) < 2.0
    assert _angle(vp.mvp, sc.vps[2], sc.focal) < 2.0
    assert _angle(vp.vp2, sc.vps[0], sc.focal) < 2.5
    assert vp.confidence > 0.5


def test_focal_and_completion_equations():
    f = 0.9
    rot = rotation(25, -10, 5)
    d = rot.T  # rows: camera directions of the world axes
    v = np.stack([d[:, 0], d[:, 1], d[:, 2] / f], 1)  # centred homogeneous points
    assert vmod._focal_from_pair(v[0], v[2]) == pytest.approx(f)
    assert vmod._focal_from_pair(v[1], v[2]) == pytest.approx(f)
    v3 = vmod._complete_third(v[0], v[1], np.array(f))
    assert abs(abs(vmod._unit(v3) @ vmod._unit(v[2])) - 1) < 1e-9
    # a pair on the same side of the centre cannot be orthogonal: no focal length
    assert np.isnan(vmod._focal_from_pair(np.array([1.0, 0.2, 1]), np.array([0.8, 0.1, 1])))


def test_angular_residual_is_sine_and_handles_infinity():
    mid = np.array([[0.0, 0.0]])
    u = np.array([[1.0, 0.0]])
    vps = np.array([[10.0, 10.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    r = vmod.angular_residuals(vps, mid, u)[:, 0]
    np.testing.assert_allclose(r, [math.sin(math.pi / 4), 0.0, 1.0, 1.0], atol=1e-12)


@pytest.mark.parametrize('segments', [np.zeros((0, 4)), np.array([[1, 2, 30, 40.]]),
                                      np.array([[5, 5, 5, 5.], [1, 1, 1, 1.]]),
                                      np.full((3, 4), np.nan)])
def test_not_enough_evidence(segments):
    vp = estimate_vanishing_points(segments, (H, W))
    assert vp.confidence == 0.0
    np.testing.assert_allclose(vp.mvp, [(W - 1) / 2, (H - 1) / 2, 1])
    np.testing.assert_allclose(vp.vp3, [0, 1, 0])
    assert vp.segment_vp.shape == (len(segments),)


def test_random_segments_are_low_confidence_and_bounded():
    rng = np.random.default_rng(3)
    for n in (10, 300, 5000):
        seg = rng.uniform(0, [W, H, W, H], (n, 4))
        vp = estimate_vanishing_points(seg, (H, W))
        assert vp.confidence < 0.35, (n, vp.confidence)
        assert vp.segment_vp.shape == (n,)
        assert np.all(np.isfinite(vp.vps))


def test_noise_image_is_low_confidence():
    rng = np.random.default_rng(4)
    img = rng.integers(0, 256, (H, W), dtype=np.uint8)
    seg = detect_segments(img)
    vp = estimate_vanishing_points(seg, img.shape)
    assert vp.confidence < 0.35


def test_deterministic_and_input_validation():
    seg, _ = _synthetic_segments(rotation(15, -5, 0), 600.0, seed=5)
    a = estimate_vanishing_points(seg, (H, W))
    b = estimate_vanishing_points(seg.copy(), (H, W, 3))
    np.testing.assert_array_equal(a.vps, b.vps)
    assert a.confidence == b.confidence
    with pytest.raises(ValueError):
        estimate_vanishing_points(np.zeros((3, 3)), (H, W))
    with pytest.raises(ValueError):
        estimate_vanishing_points(seg, (0, W))
    with pytest.raises(ValueError):
        estimate_vanishing_points(seg, None)
    with pytest.raises(ValueError):
        VanishingConfig(focal_min=2.0, focal_max=1.0)


def test_no_manhattan_structure_gives_vertical_vp3():
    """A forest-like frame: vertical trunks and two trail edges, nothing else."""
    rng = np.random.default_rng(6)
    trunks = []
    for x in rng.uniform(20, W - 20, 12):
        y0 = rng.uniform(0, 150)
        trunks.append([x + rng.normal(0, 0.3), y0, x + rng.normal(0, 0.3), y0 + 150])
    vpt = np.array([330.0, 250.0])
    edges = [[vpt[0] - 200, 470, vpt[0] - 40, 282], [vpt[0] + 220, 470, vpt[0] + 45, 280]]
    seg = np.array(trunks + edges, float)
    vp = estimate_vanishing_points(seg, (H, W))
    d3 = _dirs(vp.vp3, 600.0)[0]
    assert abs(d3[1]) > math.cos(math.radians(5))
    assert vp.confidence < 0.9


@pytest.mark.parametrize('image', [
    np.zeros((0, 0), np.uint8), np.zeros((1, 1, 3), np.uint8), np.full((480, 640), 77, np.uint8),
    np.full((480, 640, 3), 4000, np.uint16), np.zeros((2, 2000), np.uint8),
    np.random.default_rng(8).integers(0, 65536, (240, 320), dtype=np.uint16),
    np.random.default_rng(9).normal(0, 1, (240, 320, 3)).astype(np.float32),
])
def test_geometry_chain_on_any_image_content(image):
    from bendpath_ros.core.angle_projections import find_angle_projections
    seg = detect_segments(image)
    shape = image.shape if image.size else (1, 1)
    vp = estimate_vanishing_points(seg, shape)
    ap = find_angle_projections(seg, vp)
    assert vp.confidence < 0.35
    assert np.all(np.isfinite(vp.vps)) and vp.segment_vp.shape == (len(seg),)
    assert len(ap) <= len(seg) ** 2


def test_large_image_and_plane_scene():
    sc = render_scene('corridor', width=3000, height=2000, focal=2400.0,
                      rot=rotation(6, -3, 1), seed=2)
    vp = estimate_vanishing_points(detect_segments(sc.image), sc.image.shape)
    assert _angle(vp.mvp, sc.vps[2], sc.focal) < 2.0
    assert _angle(vp.vp3, sc.vps[1], sc.focal) < 2.0
    # a single tiled floor: the two floor directions are found, the vertical one has no
    # segment of its own (it is only the orthogonal completion)
    sc = render_scene('plane', rot=rotation(12, 10, 0), seed=3)
    seg = detect_segments(sc.image)
    vp = estimate_vanishing_points(seg, sc.image.shape)
    assert _angle(vp.mvp, sc.vps[2], sc.focal) < 2.0
    assert _angle(vp.vp2, sc.vps[0], sc.focal) < 2.0
    assert np.sum(vp.segment_vp == 2) <= 0.05 * len(seg)
