"""Sloping gradient (Eq. 32-33, ray estimator), Table 3 and the reconstruction (Eq. 34-53)."""

import numpy as np
import pytest

from bendpath_ros.core.reconstruction import (
    ReconstructionInput,
    bending_quads,
    depths,
    far_end,
)
from bendpath_ros.core.slope import (
    SlopeCandidates,
    SlopeConfig,
    consensus,
    dominant_slope,
    motion_for_slope,
    slope_eq33,
    slope_rays,
    surface_slopes,
)
from bendpath_ros.core.synthetic import SceneSpec, camera_of

F = 500.0
C = np.array([319.5, 239.5])


def _vp(spec, direction):
    return camera_of(spec).vanishing_point(np.asarray(direction, float))


@pytest.mark.parametrize('slope_deg', [-12.0, -4.0, 0.0, 3.5, 10.0])
@pytest.mark.parametrize('pitch,roll,yaw', [(0.0, 0.0, 0.0), (0.15, 0.0, 0.0),
                                            (0.1, 0.04, 0.08)])
def test_slope_rays_is_exact_for_a_pinhole_camera(slope_deg, pitch, roll, yaw):
    spec = SceneSpec(focal_px=F, pitch_rad=pitch, roll_rad=roll, yaw_rad=yaw)
    g = np.deg2rad(slope_deg)
    mvp = _vp(spec, [0, 0, 1])
    vp2 = _vp(spec, [1, 0, 0])
    psi = _vp(spec, [0, np.sin(g), np.cos(g)])
    got = slope_rays(psi[None], mvp, vp2, F, C)[0]
    assert got == pytest.approx(g, abs=1e-9)


def test_eq33_matches_for_an_upright_camera_and_has_the_table3_sign():
    spec = SceneSpec(focal_px=F, pitch_rad=0.0, roll_rad=0.0, yaw_rad=0.0)
    mvp = _vp(spec, [0, 0, 1])
    for slope_deg in (-8.0, 5.0):
        g = np.deg2rad(slope_deg)
        psi = _vp(spec, [0, np.sin(g), np.cos(g)])
        got = slope_eq33(psi[None], mvp, F, C)[0]
        assert got == pytest.approx(g, abs=1e-9)
    # Pitched camera: Eq. 33 stays right in sign, off by the pitch geometry only slightly.
    spec = SceneSpec(focal_px=F, pitch_rad=0.15)
    g = np.deg2rad(6.0)
    got = slope_eq33(_vp(spec, [0, np.sin(g), np.cos(g)])[None], _vp(spec, [0, 0, 1]), F,
                     C)[0]
    assert got == pytest.approx(g, abs=np.deg2rad(0.3))


def test_surface_slopes_dispatch_and_bad_method():
    spec = SceneSpec(focal_px=F)
    g = np.deg2rad(7.0)
    psi = _vp(spec, [0, np.sin(g), np.cos(g)])[None]
    mvp, vp2 = _vp(spec, [0, 0, 1]), _vp(spec, [1, 0, 0])
    for method in ('rays', 'eq33'):
        got = surface_slopes(psi, mvp, vp2, (480, 640), F, SlopeConfig(method=method))
        assert got[0] == pytest.approx(g, abs=np.deg2rad(0.3))
    with pytest.raises(ValueError):
        surface_slopes(psi, mvp, vp2, (480, 640), F, SlopeConfig(method='magic'))


def test_motion_table3_with_dead_band():
    db = np.deg2rad(2.0)
    assert motion_for_slope(np.deg2rad(5), db) == 'accelerate'
    assert motion_for_slope(np.deg2rad(-5), db) == 'brake'
    assert motion_for_slope(np.deg2rad(1.5), db) == 'maintain'
    assert motion_for_slope(np.deg2rad(-1.5), db) == 'maintain'
    assert motion_for_slope(np.deg2rad(2.5), db) == 'accelerate'
    assert motion_for_slope(None, db) is None
    assert motion_for_slope(float('nan'), db) is None


def test_dominant_slope_picks_best_supported_or_flat():
    cfg = SlopeConfig(min_side_support_px=40.0)
    cand = SlopeCandidates(psi=np.zeros((4, 3)),
                           slope=np.deg2rad([-6.0, 8.0, 8.2, 20.0]),
                           weight=np.array([50.0, 120.0, 100.0, 30.0]),
                           source=np.ones(4, np.int64))
    d = dominant_slope(cand, 1.0, cfg)
    assert d.motion == 'accelerate'
    assert np.rad2deg(d.slope_rad) == pytest.approx((8.0 * 120 + 8.2 * 100) / 220, abs=1e-6)
    weak = SlopeCandidates(cand.psi, cand.slope, np.full(4, 10.0), cand.source)
    d = dominant_slope(weak, 1.0, cfg)
    assert d.slope_rad == 0.0 and d.motion == 'maintain'
    assert d.confidence == pytest.approx(0.5)


def test_consensus_counts_both_sides_and_rival():
    psi = np.array([[300.0, 100.0, 1.0]])
    segs = np.array([[100.0, 400.0, 200.0, 250.0],    # left, through psi
                     [500.0, 400.0, 400.0, 250.0],    # right, through psi
                     [500.0, 400.0, 450.0, 400.0]])   # horizontal clutter
    side = np.array([-1, 1, 1])
    left, right = consensus(psi, segs, side, np.deg2rad(1.0))
    assert left[0] == pytest.approx(np.hypot(100, 150))
    assert right[0] == pytest.approx(np.hypot(100, 150))
    # A rival point on the same lines takes the support away.
    left, right = consensus(psi, segs, side, np.deg2rad(1.0),
                            rival_h=np.array([300.0, 100.5, 1.0]), rival_margin_rad=0.01)
    assert left[0] == 0.0 and right[0] == 0.0


def test_far_end_eq34():
    seg = np.array([[10.0, 10.0, 40.0, 50.0]])
    np.testing.assert_allclose(far_end(seg, np.array([[10.0, 10.0]])), [[40.0, 50.0]])


def test_depth_falls_away_from_the_horizon_eq42_45():
    z_eps, z_xi = depths(np.array([300.0, 400.0]), 240.0, 480, 1.0)
    assert 0.0 <= z_eps < z_xi <= 1.0            # lower vertex (nearer) is shallower
    z_eps_up, z_xi_up = depths(np.array([100.0, 50.0]), 240.0, 480, 1.0)
    assert 0.0 <= z_eps_up < z_xi_up <= 1.0


@pytest.mark.parametrize('slope_deg', [-8.0, 8.0])
def test_reconstruction_rotates_with_the_slope_eq48_53(slope_deg):
    inp = ReconstructionInput(
        corner=np.array([[200.0, 300.0], [450.0, 400.0]]),
        seg_s=np.array([[200.0, 300.0, 320.0, 300.0], [450.0, 400.0, 270.0, 400.0]]),
        seg_n=np.array([[200.0, 300.0, 170.0, 360.0], [450.0, 400.0, 420.0, 340.0]]),
        psi=np.array([300.0, 100.0, 1.0]), cluster=1, slope_rad=np.deg2rad(slope_deg))
    quads, verts = bending_quads(inp, np.array([1.0, 0.0, 0.0]),
                                 np.array([319.5, 200.0, 1.0]), (480, 640), 500.0)
    assert quads.shape == (2, 4, 3) and verts.shape == (2, 4, 2)
    q = quads[0]
    far_edge = q[[1, 2]].mean(axis=0)            # z_xi rows
    near_edge = q[[0, 3]].mean(axis=0)
    assert far_edge[2] > near_edge[2]
    # y down: an up-slope's far edge rises (smaller y), a down-slope's sinks.
    rise = near_edge[1] - far_edge[1]
    assert np.sign(rise) == np.sign(slope_deg)
    angle = np.arctan2(rise, far_edge[2] - near_edge[2])
    assert angle == pytest.approx(np.deg2rad(slope_deg), abs=1e-9)
