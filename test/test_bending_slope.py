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


def _edge_boards(vp, y_rows, half_width_at, x_c=320.0):
    """Transverse boards between two edges meeting at ``vp``: (len(y_rows), 4)."""
    out = []
    for y in y_rows:
        half = half_width_at * (y - vp[1])
        out.append([x_c - half, y, x_c + half, y])
    return np.array(out, float)


def test_board_edge_planes_recover_near_and_far_vanishing_points():
    from bendpath_ros.core.slope import board_edge_planes

    near_vp = np.array([320.0, 200.0])
    far_vp = np.array([320.0, 120.0])
    near = _edge_boards(near_vp, np.linspace(470, 262, 12), 0.9)
    # The far plane starts where the near one ends (row 262, half width 0.9 * 62).
    k = 0.9 * 62 / (262 - far_vp[1])
    far = _edge_boards(far_vp, np.linspace(250, 170, 6), k)
    clutter = np.array([[20.0, 90, 200, 92], [400, 30, 630, 31]])
    planes = board_edge_planes(np.concatenate([near, far, clutter]), (480, 640))
    assert len(planes) == 2
    np.testing.assert_allclose(planes[0].vp[:2], near_vp, atol=0.5)
    np.testing.assert_allclose(planes[1].vp[:2], far_vp, atol=1.0)
    assert planes[0].n_left >= 10 and planes[1].n_right >= 5
    g = slope_rays(planes[1].vp[None], planes[0].vp, np.array([1.0, 0, 0]), F, C)[0]
    assert g > 0                                  # far vanishing point higher: uphill
    assert board_edge_planes(clutter, (480, 640)) == []


def test_refine_mvp_moves_to_the_receding_segments():
    from bendpath_ros.core.slope import refine_mvp

    true = np.array([330.0, 190.0])
    segs = []
    for x0 in (40.0, 120.0, 520.0, 600.0):
        for t0, t1 in ((0.2, 0.4), (0.5, 0.7)):
            p = np.array([x0, 470.0])
            a, b = p + t0 * (true - p), p + t1 * (true - p)
            segs.append([*a, *b])
    mvp, support = refine_mvp(np.array(segs), np.array([320.0, 200.0, 1.0]),
                              np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(mvp[:2] / mvp[2], true, atol=0.5)
    assert support > 100


def test_sloped_vp_candidates_find_psi_and_ignore_the_near_plane():
    from bendpath_ros.core.slope import sloped_vp_candidates

    mvp = np.array([320.0, 200.0, 1.0])
    psi = np.array([320.0, 120.0])
    segs = []
    for x0 in (60.0, 580.0):
        p = np.array([x0, 300.0])
        segs.append([*(p + 0.3 * (psi - p)), *(p + 0.6 * (psi - p))])       # sloped rails
        q = np.array([x0, 470.0])
        segs.append([*(q + 0.2 * (mvp[:2] - q)), *(q + 0.5 * (mvp[:2] - q))])  # near edges
    segs = np.array(segs)
    found, slope, score = sloped_vp_candidates(segs, np.ones(len(segs), bool), mvp,
                                               np.array([1.0, 0, 0]), np.array([0.0, 1, 0]),
                                               (480, 640), F)
    best = int(np.argmax(score))
    np.testing.assert_allclose(found[best, :2] / found[best, 2], psi, atol=0.5)
    expected = np.arctan((C[1] - 120) / F) - np.arctan((C[1] - 200) / F)   # elevations
    assert slope[best] == pytest.approx(expected, abs=1e-6)
    assert score[best] > 0


def _plank_path(spec, slope_deg, start_m, z_end=20.0, pitch_m=0.3, width_m=1.6,
                occlude=True):
    """Board segments ``(N, 4)`` of a pinhole-projected plank path (flat, then sloped).

    Boards every ``pitch_m`` from 2.5 m; beyond ``start_m`` the ground rises by
    ``(z - start) tan(G)``.  With ``occlude`` a board hidden behind the crest (the line of
    sight passes below the crest: its image row is below the crest row) is left out.
    """
    cam = camera_of(spec)
    g = np.deg2rad(slope_deg)
    # Boards are spaced along the surface: arc length -> (Y, Z).
    s = np.arange(2.5, z_end, pitch_m)
    z = np.where(s <= start_m, s, start_m + (s - start_m) * np.cos(g))
    y = np.where(s <= start_m, 0.0, (s - start_m) * np.sin(g))
    left = cam.project(np.stack([np.full_like(z, -width_m / 2), y, z], axis=1))
    right = cam.project(np.stack([np.full_like(z, width_m / 2), y, z], axis=1))
    seg = np.concatenate([left, right], axis=1)
    keep = np.all(np.isfinite(seg), axis=1) & (seg[:, 2] - seg[:, 0] >= 8.0)
    if occlude and g < 0:
        crest_row = cam.project(np.array([[0.0, 0.0, start_m]]))[0, 1]
        keep &= (s <= start_m) | (seg[:, 1] < crest_row)
    return seg[keep]


def _board_width(spec, seg):
    from bendpath_ros.core.slope import board_edge_planes, board_width_slope

    shape = (spec.height, spec.width)
    mvp = _vp(spec, [0, 0, 1])
    planes = board_edge_planes(seg, shape, horizon_row=mvp[1] / mvp[2])
    assert planes, 'the near board plane must be found'
    return board_width_slope(seg, planes[0], _vp(spec, [0, 1, 0]), _vp(spec, [1, 0, 0]),
                             shape, spec.focal_px)


@pytest.mark.parametrize('slope_deg,start_m', [(8.0, 8.0), (4.0, 6.0), (-4.0, 7.0),
                                               (11.0, 12.0)])
def test_board_width_slope_recovers_the_far_plane_gradient(slope_deg, start_m):
    spec = SceneSpec(focal_px=520.0, pitch_rad=0.1)
    seg = _plank_path(spec, slope_deg, start_m)
    clutter = np.array([[10.0, 60, 300, 61], [350, 20, 630, 22]])   # treeline, canopy edge
    bw = _board_width(spec, np.concatenate([seg, clutter]))
    assert bw.kind == 'far'
    assert bw.slope_rad == pytest.approx(np.deg2rad(slope_deg), abs=np.deg2rad(1.0))
    far_row = _vp(spec, [0, np.sin(np.deg2rad(slope_deg)), np.cos(np.deg2rad(slope_deg))])
    assert bw.horizon_row == pytest.approx(far_row[1] / far_row[2], abs=6.0)


def test_board_width_slope_keeps_a_flat_path_flat():
    spec = SceneSpec(focal_px=480.0, pitch_rad=0.12)
    seg = _plank_path(spec, 0.0, 8.0)
    bw = _board_width(spec, seg)
    assert bw.kind in ('far', 'none')
    assert bw.slope_rad is None or abs(bw.slope_rad) < np.deg2rad(1.0)


def test_board_width_slope_sees_a_crest_of_a_hidden_down_slope():
    spec = SceneSpec(focal_px=520.0, pitch_rad=0.1)
    seg = _plank_path(spec, -12.0, 7.0)
    bw = _board_width(spec, seg)
    assert bw.kind == 'crest'
    # The bound: the crest ray's depression below the near plane, a down-slope steeper
    # than it hides itself.
    delta = np.arctan(spec.camera_height_m / 7.0)
    assert bw.slope_rad == pytest.approx(-delta, abs=np.deg2rad(1.0))
    assert np.deg2rad(-12.0) <= bw.slope_rad < -np.deg2rad(2.0)


def test_merge_row_fragments_joins_a_broken_board_and_not_unrelated_structures():
    from bendpath_ros.core.slope import merge_row_fragments

    seg = np.array([[100.0, 200, 140, 200.4], [150, 200.6, 220, 200.2],     # one board
                    [10, 300, 40, 300], [500, 300.5, 560, 300.2]])          # far apart
    out = merge_row_fragments(seg, 1.5, 0.5)
    assert out.shape == (2, 3)
    np.testing.assert_allclose(out[0, 1:], [100, 220])
    np.testing.assert_allclose(out[1, 1:], [500, 560])        # the longer fragment only


@pytest.mark.parametrize('slope_deg,start_m', [(8.0, 6.0), (-10.0, 6.0)])
def test_near_board_plane_is_not_captured_by_many_far_boards(slope_deg, start_m):
    from bendpath_ros.core.slope import board_edge_planes

    spec = SceneSpec(focal_px=520.0, pitch_rad=0.1)
    seg = _plank_path(spec, slope_deg, start_m, z_end=40.0)   # far boards outnumber near
    mvp = _vp(spec, [0, 0, 1])
    planes = board_edge_planes(seg, (spec.height, spec.width), horizon_row=mvp[1] / mvp[2])
    np.testing.assert_allclose(planes[0].vp[:2], mvp[:2] / mvp[2], atol=3.0)


def _painted_path(spec, z_path_end):
    """Image ``(H, W, 3)`` of a flat path (brown) on ground (ochre), path drawn to ``z_path_end``.

    The path is 1.6 m wide (as :func:`_plank_path`); beyond ``z_path_end`` only ground is
    seen (a crest hides what follows) or, with a large ``z_path_end``, the path reaches the
    horizon (flat ahead).
    """
    import cv2

    cam = camera_of(spec)
    img = np.zeros((spec.height, spec.width, 3), np.uint8)
    img[:] = (60, 150, 190)                                          # ground
    z = np.array([1.0, z_path_end])
    left = cam.project(np.stack([np.full(2, -0.8), np.zeros(2), z], axis=1))
    right = cam.project(np.stack([np.full(2, 0.8), np.zeros(2), z], axis=1))
    poly = np.array([left[0], left[1], right[1], right[0]])
    cv2.fillPoly(img, [np.round(poly).astype(np.int32)], (40, 70, 110))   # path
    return img


@pytest.mark.parametrize('far_path', [True, False])
def test_crest_needs_the_path_to_end_in_the_image(far_path):
    """Far boards missed by LSD on a flat path: no crest; a path that ends is one."""
    from bendpath_ros.core.slope import board_edge_planes, board_width_slope, path_coverage

    spec = SceneSpec(focal_px=520.0, pitch_rad=0.1)
    seg = _plank_path(spec, 0.0, 8.0, z_end=7.0)          # boards up to 7 m only
    shape = (spec.height, spec.width)
    mvp = _vp(spec, [0, 0, 1])
    planes = board_edge_planes(seg, shape, horizon_row=mvp[1] / mvp[2])
    args = (seg, planes[0], _vp(spec, [0, 1, 0]), _vp(spec, [1, 0, 0]), shape, spec.focal_px)
    assert board_width_slope(*args).kind == 'crest'       # without the image: a crest
    img = _painted_path(spec, 500.0 if far_path else 7.0)
    cov = path_coverage(img, planes[0], planes[0].y_range[0])
    bw = board_width_slope(*args, image=img)
    if far_path:
        assert cov >= SlopeConfig().crest_path_frac
        assert bw.kind == 'none' and bw.slope_rad is None
    else:
        assert cov < 0.2
        assert bw.kind == 'crest' and bw.slope_rad < -np.deg2rad(2.0)


def test_path_coverage_without_contrast_is_no_evidence():
    from bendpath_ros.core.slope import board_edge_planes, path_coverage

    spec = SceneSpec(focal_px=520.0, pitch_rad=0.1)
    seg = _plank_path(spec, 0.0, 8.0, z_end=7.0)
    mvp = _vp(spec, [0, 0, 1])
    planes = board_edge_planes(seg, (spec.height, spec.width), horizon_row=mvp[1] / mvp[2])
    grey = np.full((spec.height, spec.width), 120, np.uint8)
    assert path_coverage(grey, planes[0], planes[0].y_range[0]) is None


@pytest.mark.parametrize('rise_deg', [0.0, 6.0])
def test_an_up_slope_must_show_its_path_above_the_near_horizon(rise_deg):
    """A flat path ends at the near horizon (no rise); a rising one continues above it."""
    import cv2

    from bendpath_ros.core.slope import (
        DominantSlope,
        board_edge_planes,
        path_above_horizon,
        without_unseen_rise,
    )

    spec = SceneSpec(focal_px=520.0, pitch_rad=0.1)
    seg = _plank_path(spec, 0.0, 8.0, z_end=7.0)
    mvp = _vp(spec, [0, 0, 1])
    planes = board_edge_planes(seg, (spec.height, spec.width), horizon_row=mvp[1] / mvp[2])
    img = _painted_path(spec, 500.0)                      # flat to the horizon
    if rise_deg:
        cam = camera_of(spec)
        s = np.array([0.0, 300.0])                          # arc length from 8 m on
        g = np.deg2rad(rise_deg)
        z, y = 8.0 + s * np.cos(g), s * np.sin(g)
        left = cam.project(np.stack([np.full(2, -0.8), y, z], axis=1))
        right = cam.project(np.stack([np.full(2, 0.8), y, z], axis=1))
        poly = np.array([left[0], left[1], right[1], right[0]])
        cv2.fillPoly(img, [np.round(poly).astype(np.int32)], (40, 70, 110))
    above = path_above_horizon(img, planes[0], planes[0].y_range[0])
    up = DominantSlope(np.deg2rad(5.0), 'accelerate', 0.8, 100.0, None)
    down = DominantSlope(np.deg2rad(-5.0), 'brake', 0.8, 100.0, None)
    kept = without_unseen_rise(up, above)
    assert without_unseen_rise(down, above) is down          # only up-slopes are checked
    if rise_deg:
        assert above >= SlopeConfig().rise_min_px
        assert kept is up
    else:
        assert above < SlopeConfig().rise_min_px
        assert kept.slope_rad == 0.0 and kept.motion == 'maintain'


def test_slope_harness_lists_exactly_the_wrong_frames(capsys):
    from bendpath_ros.evaluation.bending_slope import _print_misses

    def row(seed, true_deg, est_deg):
        est = None if est_deg is None else np.deg2rad(est_deg)
        return (np.deg2rad(true_deg), {'rays': est}, 'rails', True, False, 'profile', seed, '')
    db = np.deg2rad(1.0)
    rows = [row(1, 5.0, 4.0), row(2, 5.0, -4.0), row(3, -6.0, 0.5), row(4, 0.0, 0.4),
            row(5, 0.0, -2.0), row(6, 2.0, -5.0), row(7, 8.0, None)]
    _print_misses(rows, db)
    listed = {int(line.split('|')[1]) for line in capsys.readouterr().out.splitlines()
              if line.startswith('| ') and line.split('|')[1].strip().isdigit()}
    # wrong sign, inside the dead band on a slope, flat not kept flat, no estimate;
    # a 1-3 deg frame (seed 6) is neither sloped nor flat
    assert listed == {2, 3, 5, 7}


def test_slope_harness_is_the_same_in_parallel(capsys):
    from bendpath_ros.evaluation.bending_slope import main

    main(['--frames', '2', '--seed', '7000'])
    serial = capsys.readouterr().out
    main(['--frames', '2', '--seed', '7000', '--jobs', '2'])
    assert capsys.readouterr().out == serial and '| rays | all > 3 |' in serial
