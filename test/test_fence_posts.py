"""Fence-post slope stage (core.fence_posts): known posts in, known heights and G out."""

import math

import numpy as np
import pytest

from bendpath_ros.core.fence_posts import (
    FencePosts,
    PostConfig,
    detect_posts,
    post_height_slope,
    rectified_rows,
)
from bendpath_ros.core.pipeline import PipelineConfig, slope_source, understand
from bendpath_ros.core.render import overlay
from bendpath_ros.core.slope import SlopeConfig
from bendpath_ros.core.synthetic import CameraParams, SceneSpec, random_spec, render_scene

POST_H, CAM_H, Z0 = 1.1, 1.25, 12.0


def _camera(pitch=0.12, roll=0.0):
    return CameraParams(width=640, height=480, focal_px=520.0, cx=319.5, cy=239.5,
                        height_m=CAM_H, pitch_rad=pitch, roll_rad=roll, yaw_rad=0.0)


def _posts(cam, slope_deg, z_far=30.0, pieces=False):
    """Project posts every 1.5 m on both fences: near plane up to Z0, a plane beyond."""
    z = np.arange(3.0, z_far, 1.5)
    ground = np.where(z > Z0, (z - Z0) * math.tan(math.radians(slope_deg)), 0.0)
    feet, tops = [], []
    for x in (-1.6, 1.6):
        pts = np.stack([np.full_like(z, x), ground, z], axis=1)
        feet.append(cam.project(pts))
        tops.append(cam.project(pts + [0.0, POST_H, 0.0]))
    foot, top = np.concatenate(feet), np.concatenate(tops)
    if pieces:  # the piece below a rail of every third post
        piece_top = foot[::3] + 0.3 * (top[::3] - foot[::3])
        foot, top = np.concatenate([foot, foot[::3]]), np.concatenate([top, piece_top])
    return FencePosts(x=foot[:, 0], foot=foot[:, 1], top=top[:, 1])


def _horizon_row(cam):
    vp = cam.vanishing_point(np.array([0.0, 0.0, 1.0]))
    return float(vp[1] / vp[2])


@pytest.mark.parametrize('slope_deg', [8.0, 4.0, -5.0])
def test_slope_from_post_heights_of_a_pitched_camera(slope_deg):
    cam = _camera()
    res = post_height_slope(_posts(cam, slope_deg), _horizon_row(cam), cam.focal_px, cam.cy)
    assert res is not None and res.decides
    assert math.degrees(res.slope_rad) == pytest.approx(slope_deg, abs=0.3)
    assert res.near_ratio == pytest.approx(POST_H / CAM_H, rel=0.02)
    assert res.n_near >= 2 and res.n_far >= 3


def test_flat_posts_give_no_verdict_and_pieces_are_dropped():
    cam = _camera()
    flat = post_height_slope(_posts(cam, 0.0, pieces=True), _horizon_row(cam), cam.focal_px,
                             cam.cy)
    assert flat is not None and not flat.decides
    up = post_height_slope(_posts(cam, 8.0, pieces=True), _horizon_row(cam), cam.focal_px,
                           cam.cy)
    assert up.decides and math.degrees(up.slope_rad) == pytest.approx(8.0, abs=0.5)


def test_rectified_rows_put_the_horizon_at_zero_and_keep_row_order():
    rows = np.array([100.0, 200.0, 300.0, 400.0])
    r = rectified_rows(rows, 200.0, 500.0, 239.5)
    assert r[1] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.diff(r) > 0)


def _bar_image():
    img = np.full((240, 320), 140, np.uint8)
    img[60:181, 50:53] = 60             # a post from row 60 to 180
    img[120:126, 0:320] = 60            # a rail across it (same colour): splits the bar
    img[80:151, 200:202] = 230          # a light post, rows 80-150
    img[0:100, 300:303] = 60            # cut by the image top: not a post
    img[150:230, 100:130] = 60          # 30 px wide: not a post
    return img


def test_detect_posts_finds_bars_and_joins_the_pieces_a_rail_cuts():
    posts = detect_posts(_bar_image())
    got = sorted(zip(np.round(posts.x), posts.foot, posts.top, strict=True))
    assert len(got) == 2
    (x1, f1, t1), (x2, f2, t2) = got
    assert x1 == pytest.approx(51, abs=1) and (f1, t1) == (180, 60)
    assert x2 == pytest.approx(200.5, abs=1) and (f2, t2) == (150, 80)
    bgr = np.dstack([_bar_image()] * 3)
    assert len(detect_posts(bgr)) == 2
    deep = _bar_image().astype(np.uint16) * 257          # mono16 of the same scene
    again = detect_posts(deep)
    assert sorted(zip(again.foot, again.top, strict=True)) == sorted(
        zip(posts.foot, posts.top, strict=True))


def test_detected_posts_of_a_rendered_fence_have_the_scene_height_ratio():
    spec = SceneSpec(fence_style='rails', slope_rad=0.0, bend_curvature=0.0, seed=3,
                     noise_sigma=2.0)
    scene = render_scene(spec)
    cam = scene.camera
    posts = detect_posts(scene.image)
    yf = rectified_rows(posts.foot, _horizon_row(cam), cam.focal_px, cam.cy)
    yt = rectified_rows(posts.top, _horizon_row(cam), cam.focal_px, cam.cy)
    tall = (yf - yt) > 30
    assert tall.sum() >= 3
    ratio = float(np.median((yf - yt)[tall] / yf[tall]))
    assert ratio == pytest.approx((spec.fence_height_m + 0.1) / spec.camera_height_m, rel=0.1)


def test_bad_input_gives_an_error_or_no_verdict():
    with pytest.raises(ValueError):
        detect_posts(np.zeros((2, 2), np.uint8))
    with pytest.raises(ValueError):
        detect_posts(np.zeros((4, 4, 3, 2), np.uint8))
    assert len(detect_posts(np.zeros((50, 60, 3), np.uint8))) == 0
    noise = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    assert len(detect_posts(noise, PostConfig(max_posts=10))) <= 10
    stripes = np.zeros((480, 640, 3), np.uint8)
    stripes[50:400, 8:-8:24] = 255                 # 26 bars: capped to the 10 tallest
    assert len(detect_posts(stripes, PostConfig(max_posts=10))) == 10
    stripes[50:400, 8:-8:4] = 255                  # a striped texture is no post
    assert len(detect_posts(stripes)) == 0
    same = FencePosts(np.arange(8.0), np.full(8, 300.0), np.full(8, 200.0))
    res = post_height_slope(same, 100.0, 500.0, 240.0)   # one foot row: no hinge to find
    assert res is None or not res.decides
    empty = FencePosts(np.zeros(0), np.zeros(0), np.zeros(0))
    assert post_height_slope(empty, 100.0, 500.0, 120.0) is None
    cam = _camera()
    assert post_height_slope(_posts(cam, 8.0), float('nan'), cam.focal_px, cam.cy) is None
    # pieces only (ratio far below any post / camera height ratio): no verdict
    short = _posts(cam, 0.0)
    short = FencePosts(short.x, short.foot, short.foot - 0.2 * (short.foot - short.top))
    assert post_height_slope(short, _horizon_row(cam), cam.focal_px, cam.cy) is None


def test_pipeline_uses_the_posts_where_the_outline_leaves_a_bend_undecided():
    # random_spec(17096): a down-slope of 5.4 deg beyond a bend; the outline's profile is
    # weak there (the track stops at the bend), the posts beyond the bend are shorter.
    scene = render_scene(random_spec(17096))
    res = understand(scene.image, 'bending', PipelineConfig())
    assert math.degrees(scene.slope_rad) == pytest.approx(-5.39, abs=0.01)
    assert res.details['post_slope'] is not None and res.details['post_slope'].decides
    assert res.motion == 'brake' and slope_source(res) == 'fence posts'
    post = res.details['post_slope']
    assert (post.role == 2).sum() == post.n_far and (post.role == 1).sum() == post.n_near
    # the overlay draws the far posts in magenta at their columns
    drawn = np.all(overlay(scene.image, res) == (255, 0, 255), axis=2)
    for x, top in zip(post.posts.x[post.role == 2], post.posts.top[post.role == 2],
                      strict=True):
        assert drawn[int(top) + 2, int(round(x)) - 1:int(round(x)) + 2].any()
    off = PipelineConfig(posts=PostConfig(enabled=False))
    res_off = understand(scene.image, 'bending', off)
    assert res_off.details['post_slope'] is None


def test_robust_grid_lsq_finds_the_break_and_drops_the_outlier():
    from bendpath_ros.core._fit import robust_grid_lsq
    u = np.linspace(0.0, 1.0, 41)
    r = 1.0 + 2.0 * np.clip(u - 0.6, 0.0, None)
    r[5] = 9.0                                   # one bar that is no post
    grid = np.linspace(0.1, 0.9, 17)             # contains the break 0.6
    basis = np.stack([np.ones((grid.size, u.size)),
                      np.clip(u[None, :] - grid[:, None], 0.0, None)], axis=2)
    coef, rss, best, keep = robust_grid_lsq(basis, r, min_keep=5, iters=4, mad_floor=0.03)
    assert grid[best] == pytest.approx(0.6)
    assert coef[best] == pytest.approx([1.0, 2.0], abs=1e-6)
    assert not keep[5] and keep.sum() == u.size - 1 and rss[best] < 1e-12
    with pytest.raises(ValueError):
        robust_grid_lsq(basis, r, min_keep=5, iters=0, mad_floor=0.03)


def test_level_posts_overrule_a_board_width_slope():
    from bendpath_ros.core.fence_posts import posts_say_level
    cam = _camera()
    db = math.radians(2.0)
    flat = post_height_slope(_posts(cam, 0.0), _horizon_row(cam), cam.focal_px, cam.cy)
    up = post_height_slope(_posts(cam, 6.0), _horizon_row(cam), cam.focal_px, cam.cy)
    assert posts_say_level(flat, dead_band_rad=db) and not posts_say_level(up, dead_band_rad=db)
    # random_spec(13116): flat, the board widths read +15.6 deg where their slopes may
    # decide (slope.board_width_slopes); the posts keep it level
    scene = render_scene(random_spec(13116))
    boards = SlopeConfig(board_width_slopes=True)
    res = understand(scene.image, 'bending', PipelineConfig(slope=boards))
    assert scene.slope_rad == 0.0 and res.motion == 'maintain'
    assert res.details['posts_level'] and slope_source(res) == 'fence posts level'
    off = understand(scene.image, 'bending',
                     PipelineConfig(slope=boards, posts=PostConfig(enabled=False)))
    assert off.motion == 'accelerate'
    # by default the board widths' slope is no verdict: no accelerate on this level path
    assert understand(scene.image, 'bending', PipelineConfig()).motion != 'accelerate'
