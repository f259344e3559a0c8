"""Slope from the path outline (core.path_outline): constructed geometry in, known answer out."""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from bendpath_ros.core.path_outline import (
    TRACK_MODES,
    OutlineConfig,
    OutlineSlope,
    PathTrack,
    WidthProfile,
    _crest_vetoed,
    _g_between_rows,
    _hinge_fit,
    _run_through,
    choose_slope,
    combine_verdicts,
    far_section_polygon,
    fit_width_profile,
    outline_slope,
    path_score,
    profile_reach,
    seed_plane,
    seeded_outline,
    track_outline,
)
from bendpath_ros.core.slope import (
    DominantSlope,
    EdgePlane,
    SlopeCandidates,
    SlopeConfig,
    _edge_x,
)
from bendpath_ros.core.slope_cues.verdict import outline_verdict

W, H = 640, 480
CX, CY = (W - 1) / 2.0, (H - 1) / 2.0
F = SlopeConfig().focal_frac * W           # the focal prior the estimator uses
VP2 = np.array([1.0, 0.0, 0.0])             # horizon parallel to the rows
HALF_BOTTOM = 150.0                         # half width of the path at the image bottom
Y_HORIZON = 190.0


def _line_through(p, q):
    line = np.cross([p[0], p[1], 1.0], [q[0], q[1], 1.0])
    return line / line[0]


def _edges(y, y_vp, y_ref, half_ref):
    """Left/right x of a straight path whose edges meet at (CX, y_vp), half width at y_ref."""
    half = half_ref * (y - y_vp) / (y_ref - y_vp)
    return CX - half, CX + half


def _draw(y_break=None, y_psi=None, crest_row=None, seed=0):
    """Draw a path of two planes: near edges meet at Y_HORIZON, far ones (above y_break) at y_psi.

    ``crest_row``: the path ends there (nothing beyond).  Returns the BGR image and the
    near EdgePlane (what board_edge_planes would give).
    """
    rng = np.random.default_rng(seed)
    img = np.empty((H, W, 3), np.uint8)
    img[:] = (40, 120, 60)                                   # grass (BGR)
    img[:int(Y_HORIZON) - 60] = (200, 170, 140)              # sky
    rows = np.arange(H, dtype=float)
    near_l, near_r = _edges(rows, Y_HORIZON, H - 1.0, HALF_BOTTOM)
    left, right = near_l.copy(), near_r.copy()
    if y_break is not None:
        bl, br = _edges(y_break, Y_HORIZON, H - 1.0, HALF_BOTTOM)
        far_l, far_r = _edges(rows, y_psi, y_break, (br - bl) / 2.0)
        above = rows < y_break
        left[above], right[above] = far_l[above], far_r[above]
    top = y_psi if y_break is not None and y_psi is not None else Y_HORIZON
    if crest_row is not None:
        top = crest_row
    cols = np.arange(W, dtype=float)[None, :]
    on = (cols >= left[:, None]) & (cols <= right[:, None]) & (rows[:, None] > top + 1)
    img[on] = (60, 100, 150)                                  # planks (brown)
    noise = rng.normal(0.0, 4.0, img.shape)
    img = np.clip(img + noise, 0, 255).astype(np.uint8)
    near = EdgePlane(vp=np.array([CX, Y_HORIZON, 1.0]),
                     left=_line_through((CX, Y_HORIZON), (near_l[H - 1], H - 1.0)),
                     right=_line_through((CX, Y_HORIZON), (near_r[H - 1], H - 1.0)),
                     n_left=8, n_right=8, y_range=(380.0, 470.0))
    return img, near


@pytest.mark.parametrize('y_psi', [130.0, 160.0, 215.0, 240.0])
def test_two_planes_give_the_angle_between_their_vanishing_rows(y_psi):
    img, near = _draw(y_break=300.0, y_psi=y_psi)
    out = outline_slope(img, near, VP2)
    assert out.kind == 'profile'
    want = _g_between_rows(Y_HORIZON, y_psi, CX, F, np.array([CX, CY]))
    assert out.slope_rad == pytest.approx(want, abs=math.radians(0.6))
    assert np.sign(out.slope_rad) == np.sign(Y_HORIZON - y_psi)   # up when Psi is higher
    assert out.profile.near_row == pytest.approx(Y_HORIZON, abs=3.0)
    assert out.profile.break_row == pytest.approx(300.0, abs=12.0)


def test_a_flat_path_is_horizontal():
    img, near = _draw()
    out = outline_slope(img, near, VP2)
    assert out.kind == 'profile'
    assert abs(out.slope_rad) < SlopeConfig().dead_band_rad
    assert out.profile.near_row == pytest.approx(Y_HORIZON, abs=3.0)


def test_a_path_ending_wide_below_its_horizon_is_a_crest():
    img, near = _draw(crest_row=280.0)
    out = outline_slope(img, near, VP2)
    assert out.kind == 'crest'
    depression = _g_between_rows(Y_HORIZON, 280.0, CX, F, np.array([CX, CY]))
    # at least the sight line to the crest (its row measured to a pixel)
    assert out.slope_rad <= depression + math.radians(0.3) and depression < 0


def test_a_path_ending_near_its_horizon_is_no_crest():
    # drop = 30 px < crest_min_drop_frac * H (about 41 px): the path thins out, not a crest
    img, near = _draw(crest_row=Y_HORIZON + 30.0)
    out = outline_slope(img, near, VP2)
    assert out.kind != 'crest'


def test_the_track_follows_both_edges():
    img, near = _draw(y_break=300.0, y_psi=160.0)
    score = path_score(img, near)
    assert score is not None and score[470, int(CX)] > 0 > score[470, 5]
    track = track_outline(score, near)
    assert track.rows[0] == 470 and np.all(np.diff(track.rows) < 0)
    rows = track.rows.astype(float)
    near_rows = rows > 310
    want_l, want_r = _edges(rows[near_rows], Y_HORIZON, H - 1.0, HALF_BOTTOM)
    assert np.median(np.abs(track.left[near_rows] - want_l)) < 1.5
    assert np.median(np.abs(track.right[near_rows] - want_r)) < 1.5


def test_hinge_fit_recovers_a_known_break():
    y = np.arange(150.0, 470.0)
    w = np.where(y >= 300.0, 1.2 * (y - 190.0), 1.2 * (300.0 - 190.0) + 2.0 * (y - 300.0))
    (a, b, c), y_b, rss, keep = _hinge_fit(y, w, np.linspace(160.0, 400.0, 241))
    assert y_b == pytest.approx(300.0, abs=1.0)
    assert b == pytest.approx(1.2, abs=1e-3) and c == pytest.approx(1.2 - 2.0, abs=1e-3)
    assert rss < 1e-6 and keep.all()


def test_uniform_or_tiny_images_give_no_verdict_and_no_error():
    _, near = _draw()
    for img in (np.zeros((H, W, 3), np.uint8), np.full((H, W), 128, np.uint8),
                np.random.default_rng(3).integers(0, 255, (H, W, 3)).astype(np.uint8)):
        out = outline_slope(img, near, VP2)
        assert isinstance(out, OutlineSlope)
        assert out.kind in ('none', 'profile', 'crest')
    small = cv2.resize(_draw()[0], (40, 30))
    tiny_plane = EdgePlane(near.vp * [40 / W, 30 / H, 1], near.left, near.right, 4, 4,
                           (25.0, 29.0))
    assert outline_slope(small, tiny_plane, VP2).kind in ('none', 'profile', 'crest')


def test_large_images_are_tracked_at_a_bounded_scale():
    img, near = _draw(y_break=300.0, y_psi=160.0)
    big = cv2.resize(img, (2 * W, 2 * H), interpolation=cv2.INTER_NEAREST)
    s = 2.0
    big_plane = EdgePlane(near.vp * [s, s, 1.0], near.left * [1, 1, s], near.right * [1, 1, s],
                          8, 8, (near.y_range[0] * s, near.y_range[1] * s))
    out = outline_slope(big, big_plane, VP2, OutlineConfig(max_rows=H))
    assert out.track.rows.max() <= H
    want = _g_between_rows(Y_HORIZON, 160.0, CX, F, np.array([CX, CY]))
    assert out.slope_rad == pytest.approx(want, abs=math.radians(0.8))


def _profile(far_rows=20, gain=0.9):
    return WidthProfile(near_row=190.0, near_slope=1.0, far_row=150.0, break_row=300.0,
                        hinge=0.5, gain=gain, far_rows=far_rows, deviation_px=20.0,
                        sigma_px=1.0, slope_rad=0.08,
                        used=np.ones(50, bool), heading=np.zeros(50))


def _dom(g):
    cands = SlopeCandidates(np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0, int))
    return DominantSlope(g, None, 0.7, 10.0, cands)


def test_choose_slope_rules():
    track = PathTrack(np.arange(50), np.zeros(50), np.ones(50), np.zeros(50, bool), 'lost')
    strong = OutlineSlope(0.08, 'profile', 50.0, track, _profile())
    weak = OutlineSlope(0.08, 'profile', 50.0, track, _profile(far_rows=2))
    crest = OutlineSlope(-0.1, 'crest', 50.0, track, _profile(gain=0.0))
    assert choose_slope(_dom(-0.05), strong, 'far', 1.0).slope_rad == pytest.approx(0.08)
    assert choose_slope(_dom(-0.05), strong, 'far', 1.0).motion == 'accelerate'
    assert choose_slope(_dom(-0.05), weak, 'far', 1.0).slope_rad == -0.05   # board verdict
    assert choose_slope(_dom(-0.05), weak, 'none', 1.0).slope_rad == 0.0    # horizontal
    assert choose_slope(_dom(0.02), crest, None, 1.0).motion == 'brake'
    assert choose_slope(_dom(0.04), None, None, 1.0).slope_rad == 0.04      # no outline
    none = OutlineSlope(None, 'none', 0.0, reason='x')
    assert choose_slope(_dom(0.04), none, None, 1.0).slope_rad == 0.04


def test_fit_width_profile_needs_rows():
    short = PathTrack(np.arange(400, 390, -1), np.zeros(10), np.full(10, 50.0),
                      np.zeros(10, bool), 'lost')
    assert fit_width_profile(short, np.array([CX, Y_HORIZON, 1.0]), VP2, F,
                             np.array([CX, CY])) is None


def test_the_track_starts_on_the_path_when_the_board_lines_are_too_narrow():
    # board ends that miss the edges (a plane half as wide, vanishing lower) must not pull
    # the track inside the path: the start comes from the path run of the first row
    img, near = _draw(y_break=300.0, y_psi=160.0)
    wrong = EdgePlane(vp=np.array([CX, 260.0, 1.0]),
                      left=_line_through((CX, 260.0), (CX - 0.5 * HALF_BOTTOM, H - 1.0)),
                      right=_line_through((CX, 260.0), (CX + 0.5 * HALF_BOTTOM, H - 1.0)),
                      n_left=8, n_right=8, y_range=(380.0, 470.0))
    track = track_outline(path_score(img, near), wrong)
    rows = track.rows.astype(float)
    near_rows = rows > 310
    want_l, want_r = _edges(rows[near_rows], Y_HORIZON, H - 1.0, HALF_BOTTOM)
    assert near_rows.sum() > 100
    assert np.median(np.abs(track.left[near_rows] - want_l)) < 1.5
    assert np.median(np.abs(track.right[near_rows] - want_r)) < 1.5


def test_slope_source_names_the_deciding_stage():
    from bendpath_ros.core.pipeline import slope_source, understand
    from bendpath_ros.core.synthetic import SceneSpec, render_scene
    up = render_scene(SceneSpec(slope_rad=math.radians(8.0), slope_start_m=7.0, seed=0))
    assert slope_source(understand(up.image, 'bending')) == 'outline profile'
    assert slope_source(understand(up.image, 'auto')) == 'outline profile'   # auto reads it
    assert slope_source(understand(np.full((120, 160), 128, np.uint8), 'bending')) == 'none'


def _trapezoid_score(y_vp=Y_HORIZON, half_bottom=HALF_BOTTOM, top=None, inside=4.0):
    """Return a clean path score: ``inside`` on a straight path meeting at (CX, y_vp), -4 off."""
    rows = np.arange(H, dtype=float)[:, None]
    cols = np.arange(W, dtype=float)[None, :]
    left, right = _edges(rows, y_vp, H - 1.0, half_bottom)
    on = (cols >= left) & (cols <= right) & (rows > (y_vp + 2 if top is None else top))
    return np.where(on, inside, -4.0).astype(np.float32)


def _near_plane():
    return _draw()[1]


def test_dp_track_carries_through_a_band_that_hides_both_edges():
    # a path-coloured rope across the whole image for 8 rows: no edge step on either side;
    # the row-by-row tracker ends after max_miss_rows, the DP tracker goes on beyond it
    score = _trapezoid_score()
    score[340:348] = 4.0
    near = _near_plane()
    steps = track_outline(score, near, OutlineConfig(track_mode='steps'))
    dp = track_outline(score, near, OutlineConfig(track_mode='dp'))
    assert steps.rows.min() >= 340
    assert dp.rows.min() < 250
    rows = dp.rows.astype(float)
    want_l, want_r = _edges(rows, Y_HORIZON, H - 1.0, HALF_BOTTOM)
    meas = ~dp.held
    assert np.median(np.abs(dp.left[meas] - want_l[meas])) < 1.0
    assert np.median(np.abs(dp.right[meas] - want_r[meas])) < 1.0


def test_dp_track_is_not_pulled_away_by_a_rail_touching_the_edge():
    # a diagonal rail, more path-like than the path itself, starts on the right edge at row
    # 360 and runs outwards upwards to row 250: its step is the stronger one on each of those
    # rows, but the whole-column optimum of the DP stays on the path edge (which goes on
    # above the rail); the row-by-row tracker follows the rail and then loses the path
    score = _trapezoid_score(inside=1.5)
    rows = np.arange(H)
    _, right = _edges(rows.astype(float), Y_HORIZON, H - 1.0, HALF_BOTTOM)
    for y in range(250, 360):
        x0 = int(right[360] + 0.8 * (360 - y))
        score[y, max(x0 - 3, 0):min(x0 + 3, W)] = 4.0

    def max_error(mode):
        track = track_outline(score, _near_plane(), OutlineConfig(track_mode=mode))
        sel = (track.rows < 350) & (track.rows > 260) & ~track.held
        assert sel.sum() > 20
        return np.max(np.abs(track.right[sel] - right[track.rows[sel]]))
    assert max_error('dp') < 2.0
    assert max_error('steps') > 20.0


def test_both_trackers_agree_on_the_constructed_planes():
    img, near = _draw(y_break=300.0, y_psi=160.0)
    want = _g_between_rows(Y_HORIZON, 160.0, CX, F, np.array([CX, CY]))
    for mode in TRACK_MODES:
        out = outline_slope(img, near, VP2, OutlineConfig(track_mode=mode))
        assert out.slope_rad == pytest.approx(want, abs=math.radians(0.6)), mode
    with pytest.raises(ValueError):
        OutlineConfig(track_mode='zigzag')


def test_a_crest_is_vetoed_when_the_other_track_goes_on_beyond_it():
    cfg = OutlineConfig()
    short = PathTrack(np.arange(470, 300, -1), np.zeros(170), np.full(170, 50.0),
                      np.zeros(170, bool), 'lost')
    long = PathTrack(np.arange(470, 200, -1), np.zeros(270), np.full(270, 50.0),
                     np.zeros(270, bool), 'lost')
    crest = OutlineSlope(-0.1, 'crest', 50.0, short, _profile(gain=0.0))
    other = OutlineSlope(0.0, 'profile', 50.0, long, _profile(far_rows=2))
    vetoed = _crest_vetoed(crest, other, cfg)
    assert vetoed.kind == 'profile' and vetoed.slope_rad == 0.0
    assert _crest_vetoed(crest, replace(other, track=short), cfg).kind == 'crest'
    held = replace(long, held=long.rows < 300)          # beyond the crest only held rows
    assert _crest_vetoed(crest, replace(other, track=held), cfg).kind == 'crest'


def test_seed_plane_finds_the_path_in_front_of_the_camera():
    img, _ = _draw()
    plane = seed_plane(img)
    assert plane is not None
    vp = plane.vp / plane.vp[2]
    assert vp[0] == pytest.approx(CX, abs=3.0) and vp[1] == pytest.approx(Y_HORIZON, abs=6.0)
    y = np.array([plane.y_range[1]])
    want_l, want_r = _edges(y, Y_HORIZON, H - 1.0, HALF_BOTTOM)
    # the seed's edges are those of the colour region on the image halved (blurred): within
    # about one half-resolution pixel
    assert float(_edge_x(plane.left, y)[0]) == pytest.approx(want_l[0], abs=3.0)
    assert float(_edge_x(plane.right, y)[0]) == pytest.approx(want_r[0], abs=3.0)
    # and the outline seeded from it measures the constructed slope
    img, _ = _draw(y_break=300.0, y_psi=160.0)
    out = outline_slope(img, seed_plane(img), VP2)
    want = _g_between_rows(Y_HORIZON, 160.0, CX, F, np.array([CX, CY]))
    assert out.slope_rad == pytest.approx(want, abs=math.radians(0.8))


def test_seed_plane_needs_a_converging_path():
    assert seed_plane(np.full((H, W, 3), 90, np.uint8)) is None        # no edges at all
    band = np.full((H, W, 3), (40, 120, 60), np.uint8)
    band[:, 200:440] = (60, 100, 150)                                   # parallel edges
    assert seed_plane(band) is None
    assert seed_plane(np.zeros((20, 20, 3), np.uint8)) is None          # too small


def test_combine_verdicts_rules():
    track = PathTrack(np.arange(470, 300, -1), np.zeros(170), np.full(170, 50.0),
                      np.zeros(170, bool), 'lost')
    up = OutlineSlope(0.08, 'profile', 50.0, track, _profile())
    up_dp = replace(up, slope_rad=0.07)
    down = replace(up, slope_rad=-0.06)
    crest = OutlineSlope(-0.1, 'crest', 50.0, track, _profile(gain=0.0))
    weak = OutlineSlope(0.08, 'profile', 50.0, track, _profile(far_rows=2))
    assert combine_verdicts(up, up_dp).slope_rad == 0.07          # same sign: the DP one
    assert combine_verdicts(up, down).slope_rad == 0.0            # opposite profiles
    assert combine_verdicts(up, crest).kind == 'crest'            # a crest outweighs
    assert combine_verdicts(crest, up).kind == 'crest'
    assert combine_verdicts(weak, down).slope_rad == -0.06        # only one decides
    assert combine_verdicts(up, weak).slope_rad == 0.08


@pytest.mark.parametrize('seed', [13148, 11109])
def test_without_a_board_plane_the_seeded_outline_decides(seed):
    # generated frames whose boards give no near plane (random_spec(13148): +10.5 deg from
    # far away; 11109: the crest of a -5.6 deg down-slope): the outline seeded from the
    # colour in front of the camera gives the right sign; without it only the vanishing
    # points remain, which miss it
    from bendpath_ros.core.pipeline import PipelineConfig, slope_source, understand
    from bendpath_ros.core.synthetic import random_spec, render_scene
    scene = render_scene(random_spec(seed))
    res = understand(scene.image, 'bending')
    assert res.details['board_planes'] == []
    assert slope_source(res).startswith('outline')
    assert np.sign(res.slope_rad) == np.sign(scene.slope_rad)
    assert abs(res.slope_rad) > SlopeConfig().dead_band_rad
    base = PipelineConfig()
    off = replace(base, outline=replace(base.outline, seed_fallback=False))
    res_off = understand(scene.image, 'bending', off)
    assert not slope_source(res_off).startswith('outline')
    g_off = res_off.slope_rad or 0.0
    assert not (np.sign(g_off) == np.sign(scene.slope_rad)
                and abs(g_off) > SlopeConfig().dead_band_rad)


def _fill(poly, shape=(H, W)):
    m = np.zeros(shape, np.uint8)
    cv2.fillPoly(m, [np.round(poly).astype(np.int32)], 1)
    return m.astype(bool)


def test_far_section_polygon_covers_the_far_plane():
    img, near = _draw(y_break=300.0, y_psi=160.0)
    out = outline_slope(img, near, VP2)
    poly = far_section_polygon(out)
    assert poly is not None and poly.shape[1] == 2
    assert poly[:, 1].max() <= 300.0 + 12.0 and poly[:, 1].min() < 250.0
    rows = np.arange(H, dtype=float)
    bl, br = _edges(300.0, Y_HORIZON, H - 1.0, HALF_BOTTOM)
    far_l, far_r = _edges(rows, 160.0, 300.0, (br - bl) / 2.0)
    cols = np.arange(W, dtype=float)[None, :]
    lo, hi = poly[:, 1].min(), poly[:, 1].max()
    want = ((cols >= far_l[:, None]) & (cols <= far_r[:, None])
            & (rows[:, None] >= lo) & (rows[:, None] <= hi))
    got = _fill(poly)
    assert (got & want).sum() / (got | want).sum() > 0.85


def test_far_section_polygon_is_in_full_image_pixels():
    img, near = _draw(y_break=300.0, y_psi=160.0)
    big = cv2.resize(img, (2 * W, 2 * H), interpolation=cv2.INTER_NEAREST)
    big_plane = EdgePlane(near.vp * [2, 2, 1.0], near.left * [1, 1, 2], near.right * [1, 1, 2],
                          8, 8, (near.y_range[0] * 2, near.y_range[1] * 2))
    small = far_section_polygon(outline_slope(img, near, VP2))
    large = far_section_polygon(outline_slope(big, big_plane, VP2, OutlineConfig(max_rows=H)))
    assert large[:, 1].max() == pytest.approx(2 * small[:, 1].max(), abs=4.0)
    assert large[:, 1].min() == pytest.approx(2 * small[:, 1].min(), abs=4.0)


def test_no_far_section_without_a_deciding_profile():
    track = PathTrack(np.arange(400, 350, -1), np.full(50, 200.0), np.full(50, 400.0),
                      np.zeros(50, bool), 'lost')
    prof = replace(_profile(), break_row=380.0)
    strong = OutlineSlope(0.08, 'profile', 50.0, track, prof)
    assert far_section_polygon(strong).shape == (2 * 30, 2)     # rows 380 .. 351
    assert far_section_polygon(replace(strong, kind='crest')) is None
    assert far_section_polygon(replace(strong, profile=_profile(far_rows=2))) is None
    assert far_section_polygon(replace(strong, slope_rad=0.0, reason='trackers disagree')) is None
    assert far_section_polygon(replace(strong, profile=replace(prof, break_row=352.0))) is None
    assert far_section_polygon(None) is None


def test_the_track_starts_when_the_nearest_board_row_is_a_plank_gap():
    # Six rows at the nearest board end show the ground through a gap between planks,
    # but for a sliver of plank near the centre: the first row's run must still be the
    # whole path (from the vertically closed score), not the sliver.
    img, near = _draw(y_break=300.0, y_psi=160.0)
    y0 = int(near.y_range[1])
    gap = img.copy()
    for y in range(y0 - 3, y0 + 3):
        gap[y, int(_edge_x(near.left, y)) + 1:int(_edge_x(near.right, y))] = (40, 120, 60)
        gap[y, int(CX) - 20:int(CX) + 30] = (60, 100, 150)
    raw = outline_slope(img, near, VP2)
    out = outline_slope(gap, near, VP2)
    assert out.kind == 'profile' and out.track.rows.size > 200
    assert out.slope_rad == pytest.approx(raw.slope_rad, abs=math.radians(0.5))
    width = out.track.right[0] - out.track.left[0]
    assert width > 0.8 * (raw.track.right[0] - raw.track.left[0])

# --- a boardless path (seeded_outline) -------------------------------------------------
# A pinhole camera (focal length = the estimator's prior F, no pitch) CAM_H above a dirt
# path of constant width 2 HALF between grass verges, so wide that its near edges leave the
# image in the bottom rows.  The path is level, or level up to a hinge and then sloped by a
# known G; every image row is drawn from the exact projection, so the near width line
# vanishes at CY and the far one at CY - F tan G (Eq. 33 with D = f gives G back).

CAM_H, HALF = 0.5, 1.5                      # camera height, path half width (m)


def _boardless_half_width(slope_rad: float, hinge_m: float) -> np.ndarray:
    """Half width of the path in pixels per image row (0 where no path is seen)."""
    z = np.linspace(0.3, 400.0, 200000)
    t = math.tan(slope_rad)
    height = np.where(z > hinge_m, (z - hinge_m) * t, 0.0)     # ground above the near plane
    v = CY + F * (CAM_H - height) / z
    half = F * HALF / z
    if t < 0:           # a down-slope: rows hidden behind the crest keep the nearer ground
        keep = v <= np.minimum.accumulate(v)
        v, half = v[keep], half[keep]
    order = np.argsort(v)
    rows = np.arange(H, dtype=float)
    out = np.interp(rows, v[order], half[order], left=0.0, right=half[order][-1])
    out[rows < v.min()] = 0.0
    return out


def _render_boardless(slope_rad: float = 0.0, hinge_m: float = 6.0, seed: int = 0
                      ) -> np.ndarray:
    """BGR image of the constructed scene (dirt path, grass verges, sky)."""
    rng = np.random.default_rng(seed)
    img = np.empty((H, W, 3), np.float32)
    img[:] = (45.0, 115.0, 55.0)                                # grass
    img[:int(CY) - 40] = (210.0, 180.0, 150.0)                  # sky
    half = _boardless_half_width(slope_rad, hinge_m)
    cols = np.arange(W, dtype=float)[None, :]
    on = np.abs(cols - CX) <= half[:, None]
    img[on] = (85.0, 120.0, 150.0)                              # dirt
    img += rng.normal(0.0, 6.0, img.shape).astype(np.float32)   # texture / sensor noise
    return np.clip(img, 0, 255).astype(np.uint8)


def test_the_constructed_path_leaves_the_image_at_the_bottom():
    # wider than the image on the rows below 74 % of the height: what seed_plane searched
    # before (rows 72-97 %) holds too few rows with both edges inside
    half = _boardless_half_width(0.0, 6.0)
    assert (half[int(0.74 * H):] > W / 2).all() and half[int(0.65 * H)] < W / 2


def test_seed_found_when_the_near_edges_leave_the_image():
    plane = seed_plane(_render_boardless())
    assert plane is not None
    vp = plane.vp / plane.vp[2]
    assert vp[0] == pytest.approx(CX, abs=4.0) and vp[1] == pytest.approx(CY, abs=4.0)
    # the track starts on a row where both edges are inside the image
    y0 = plane.y_range[1]
    assert _boardless_half_width(0.0, 6.0)[int(round(y0))] < W / 2


def test_a_level_boardless_path_is_level():
    out = seeded_outline(_render_boardless(), VP2)
    assert out is not None
    assert abs(out.profile.near_row - CY) < 4.0
    assert profile_reach(out) > 0.75
    v = outline_verdict(out, OutlineConfig(), SlopeConfig())
    assert v.kind == 'level' and v.slope_rad == 0.0


@pytest.mark.parametrize('deg', [4.0, 8.0, 12.0])
def test_a_known_hinge_gives_its_sign_and_slope(deg):
    g = math.radians(deg)
    out = seeded_outline(_render_boardless(g, hinge_m=5.0), VP2)
    assert out is not None and out.kind == 'profile'
    v = outline_verdict(out, OutlineConfig(), SlopeConfig())
    assert v.kind == 'slope'
    assert v.slope_rad == pytest.approx(g, abs=math.radians(1.0))


def test_a_down_slope_behind_its_crest_brakes():
    # the camera 0.5 m high sees the hinge 5 m ahead 5.7 deg below the horizon: a 6 deg
    # down-slope is hidden behind the crest, whose bound is the sight line's depression
    g = math.radians(-6.0)
    out = seeded_outline(_render_boardless(g, hinge_m=5.0), VP2)
    assert out is not None and out.kind == 'crest'
    v = outline_verdict(out, OutlineConfig(), SlopeConfig())
    assert v.kind == 'crest'
    assert v.slope_rad == pytest.approx(-math.atan(CAM_H / 5.0), abs=math.radians(1.0))


def _path_with_a_trunk_of_its_colour() -> np.ndarray:
    """Draw the level path of :func:`_draw` with a trunk of the planks' colour at the left border.

    A root of the same colour joins the trunk's foot to the path below the rows
    :func:`seed_plane` searches, so the path's colour region reaches the left border on
    every row the trunk spans.
    """
    img, _ = _draw()
    rng = np.random.default_rng(1)
    trunk = np.zeros((H, W), bool)
    trunk[int(0.3 * H):, :30] = True
    trunk[int(0.975 * H):, :W // 2] = True
    colour = np.array([60.0, 100.0, 150.0]) + rng.normal(0.0, 4.0, (int(trunk.sum()), 3))
    img[trunk] = np.clip(colour, 0, 255).astype(np.uint8)
    return img


def test_a_trunk_of_the_path_colour_does_not_hide_the_seed():
    img = _path_with_a_trunk_of_its_colour()
    # the path's colour region reaches the border on every row: no row has two edges
    assert seed_plane(img) is None
    assert seeded_outline(img, VP2, OutlineConfig(seed_run=False)) is None
    # each row's run of path pixels through the centre stops at the grass before the trunk
    out = seeded_outline(img, VP2, OutlineConfig(seed_run=True))
    assert out is not None
    assert out.profile.near_row == pytest.approx(Y_HORIZON, abs=4.0)
    assert outline_verdict(out, OutlineConfig(), SlopeConfig()).kind == 'level'


def _path_behind_a_hood() -> tuple[np.ndarray, np.ndarray]:
    """Draw the level path of :func:`_draw` behind a dark hood; return it and the hood.

    The hood (an ellipse over the bottom 15 % in the middle) covers the seed box; its
    outline converges upwards like a path's edges, to a point far below the horizon.
    """
    img, _ = _draw()
    yy, xx = np.mgrid[0:H, 0:W]
    hood = ((xx - W / 2) / (0.7 * W)) ** 2 + ((yy - 1.25 * H) / (0.4 * H)) ** 2 < 1
    rng = np.random.default_rng(2)
    colour = np.array([60.0, 60.0, 70.0]) + rng.normal(0.0, 3.0, (int(hood.sum()), 3))
    img[hood] = np.clip(colour, 0, 255).astype(np.uint8)
    return img, hood


def test_an_excluded_hood_is_neither_seed_colour_nor_edge():
    img, hood = _path_behind_a_hood()
    # seeded in the hood, the near plane is the hood's outline (vanishing far below the
    # horizon) and the level path reads as a slope
    plane = seed_plane(img)
    assert plane is None or abs(plane.vp[1] / plane.vp[2] - Y_HORIZON) > 50.0
    # with the hood excluded (a static region of the stream) the seed is the path above it
    plane = seed_plane(img, exclude=hood)
    assert plane is not None
    vp = plane.vp / plane.vp[2]
    assert vp[0] == pytest.approx(CX, abs=4.0) and vp[1] == pytest.approx(Y_HORIZON, abs=6.0)
    assert plane.y_range[1] < np.flatnonzero(hood[:, W // 2])[0]
    out = seeded_outline(img, VP2, exclude=hood)
    assert out is not None
    assert outline_verdict(out, OutlineConfig(), SlopeConfig()).kind == 'level'
    # nothing excluded: the same as no exclusion
    none = np.zeros((H, W), bool)
    a, b = seed_plane(img, exclude=none), seed_plane(img)
    assert (a is None) == (b is None) and (a is None or np.array_equal(a.vp, b.vp))


def test_the_run_through_the_centre_column():
    m = np.array([[1, 1, 0, 1, 1, 1, 0, 1],
                  [1, 1, 1, 1, 1, 1, 1, 1],
                  [1, 1, 1, 0, 1, 1, 1, 1]], bool)
    a, b = _run_through(m, 4)
    assert a.tolist() == [3, 0, 4] and b.tolist() == [6, 8, 8]
    a, b = _run_through(m, 3)               # an empty run where the centre is off
    assert b[2] <= a[2]


def test_no_seed_without_a_path_in_front():
    img = np.full((H, W, 3), (45, 115, 55), np.uint8)
    assert seed_plane(img) is None
    assert seeded_outline(img, VP2) is None


@pytest.mark.parametrize('deg, motion', [(0.0, 'maintain'), (8.0, 'accelerate'),
                                         (-6.0, 'brake')])
def test_the_pipeline_decides_a_boardless_frame_by_its_outline(deg, motion):
    from bendpath_ros.core.pipeline import understand
    res = understand(_render_boardless(math.radians(deg), hinge_m=5.0 if deg else 6.0), 'bending')
    d = res.slope_decision
    assert res.details['board_planes'] == []
    assert d.verdict.cue == 'outline' and d.candidate_motion == motion


@pytest.mark.parametrize('method', ['bending', 'auto'])
def test_the_pipeline_hands_the_static_region_to_the_seeded_outline(method):
    from bendpath_ros.core.pipeline import understand
    img, hood = _path_behind_a_hood()
    d = understand(img, method, exclude=hood).slope_decision
    assert d.verdict.cue == 'outline' and d.candidate_motion == 'maintain'


def test_step_responses_by_blocks_follow_their_definition_in_any_order():
    from bendpath_ros.core.path_outline import _StepSums
    rng = np.random.default_rng(4)
    score = rng.uniform(-8.0, 8.0, (70, 90)).astype(np.float32)
    score[:, :20] = -8.0                                   # a clipped side, as path_score
    for k in (1, 3, 5):
        # the definition: inside minus outside box mean where inside > 0 > outside, the
        # columns beyond the image ground (-8)
        pad = np.pad(score.astype(np.float64), ((0, 0), (k, k)), constant_values=-8.0)
        x = np.arange(90)
        inner = np.stack([pad[:, k + x + i] for i in range(k)]).mean(0)     # x .. x+k-1
        outer = np.stack([pad[:, x + i] for i in range(k)]).mean(0)         # x-k .. x-1
        want_left = np.where((inner > 0) & (outer < 0), inner - outer, 0.0)
        r_in = np.stack([pad[:, x + 1 + i] for i in range(k)]).mean(0)      # x-k+1 .. x
        r_out = np.stack([pad[:, k + x + 1 + i] for i in range(k)]).mean(0)  # x+1 .. x+k
        want_right = np.where((r_in > 0) & (r_out < 0), r_in - r_out, 0.0)
        steps = _StepSums(score, k)
        lazy = [steps.rows(j) for j in (69, 40, 3)]         # bottom first, as the tracker
        left, right = steps.maps()
        assert np.allclose(left, want_left, atol=1e-4)
        assert np.allclose(right, want_right, atol=1e-4)
        for (lj, rj), j in zip(lazy, (69, 40, 3), strict=True):
            assert np.array_equal(lj, left[j]) and np.array_equal(rj, right[j])
        whole = _StepSums(score, k).maps()                  # all at once: the same values
        assert np.array_equal(whole[0], left) and np.array_equal(whole[1], right)
