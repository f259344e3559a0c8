"""Synthetic scene generator: determinism, mask/geometry consistency, VP and slope truth."""

import math
from dataclasses import replace

import numpy as np
import pytest

from bendpath_ros.core.synthetic import (
    SceneSpec,
    fence_point,
    generate_sequence,
    path_point,
    random_spec,
    render_scene,
    sequence_specs,
)
from bendpath_ros.core.types import Label

SMALL = dict(width=320, height=240, focal_px=260.0)


def _labels_at(scene, points):
    uv = scene.camera.project(np.asarray(points, float))
    assert np.isfinite(uv).all()
    cols = np.round(uv[:, 0]).astype(int)
    rows = np.round(uv[:, 1]).astype(int)
    h, w = scene.mask.shape
    assert ((cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)).all(), uv
    return scene.mask[rows, cols]


def test_render_is_deterministic_and_seed_dependent():
    spec = SceneSpec(**SMALL, seed=7, slope_rad=0.1, bend_curvature=0.05)
    a, b = render_scene(spec), render_scene(spec)
    assert a.image.dtype == np.uint8 and a.image.shape == (240, 320, 3)
    assert a.mask.dtype == np.uint8 and a.mask.shape == (240, 320)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.mask, b.mask)
    c = render_scene(replace(spec, seed=8))
    assert np.abs(a.image.astype(int) - c.image).mean() > 5.0
    # the seed changes the appearance, never the geometry
    np.testing.assert_array_equal(a.mask, c.mask)
    assert random_spec(3) == random_spec(3) and random_spec(3) != random_spec(4)


def test_known_points_land_on_their_labels_straight_flat():
    spec = SceneSpec(**SMALL, fence_style='rails', travel_m=0.0, post_spacing_m=2.0,
                     post_width_m=0.2, kerb_width_m=0.0, plank_end_jitter_m=0.0)
    scene = render_scene(spec)
    on_path = path_point(spec, np.array([3.15, 4.15, 6.15]), np.array([0.0, 0.3, -0.3]))
    assert (_labels_at(scene, on_path) == Label.PATH_FLOOR).all()
    # post centres: posts start every post_spacing_m along the fence
    s_post = np.array([4.0, 6.0]) + spec.post_width_m / 2
    left = fence_point(spec, 'left', s_post, 0.3)
    right = fence_point(spec, 'right', s_post, 0.3)
    assert (_labels_at(scene, left) == Label.LEFT_SIDE).all()
    assert (_labels_at(scene, right) == Label.RIGHT_SIDE).all()
    # grass between path edge and fence, between posts and below the lower rail
    grass = path_point(spec, np.array([5.0]), np.array([spec.path_width_m / 2 + 0.2]))
    assert _labels_at(scene, grass)[0] == Label.UNCLASSIFIED
    sky = np.array([[0.0, 300.0, 1000.0], [-200.0, 250.0, 1000.0]])
    assert (_labels_at(scene, sky) == Label.OVERHEAD).all()


@pytest.mark.parametrize('slope', [0.12, -0.06])
def test_slope_section_is_label_2_and_truth_sign_matches(slope):
    spec = SceneSpec(**SMALL, slope_rad=slope, slope_start_m=6.0, fence_style='none')
    scene = render_scene(spec)
    assert math.copysign(1.0, scene.slope_rad) == math.copysign(1.0, slope)
    assert scene.slope_rad == pytest.approx(slope)
    assert scene.surface_slopes == {'near': 0.0, 'ahead': pytest.approx(slope)}
    near = path_point(spec, np.array([3.0, 5.0]))
    far = path_point(spec, np.array([7.0, 8.0]))
    assert (_labels_at(scene, near) == Label.PATH_FLOOR).all()
    assert (_labels_at(scene, far) == Label.BENDING_SURFACE).all()
    # the sloped points really are above (uphill) / below (downhill) the near plane
    assert np.sign(far[:, 1]).tolist() == [np.sign(slope)] * 2
    # uphill: the far section's VP is higher in the image than the near path's
    vy_path = scene.vp_path[1] / scene.vp_path[2]
    vy_ahead = scene.vp_ahead[1] / scene.vp_ahead[2]
    assert (vy_ahead < vy_path) == (slope > 0)


def test_slope_changes_where_the_path_ends_in_the_image():
    base = SceneSpec(**SMALL, slope_start_m=5.0, fence_style='none')
    top_row = {}
    for slope in (-0.08, 0.0, 0.08):
        mask = render_scene(replace(base, slope_rad=slope)).mask
        rows = np.flatnonzero(np.isin(mask, [1, 2]).any(axis=1))
        top_row[slope] = rows.min()
    # uphill rises towards the top of the image, downhill drops behind a crest
    assert top_row[0.08] < top_row[0.0] < top_row[-0.08]
    flat = render_scene(replace(base, slope_rad=0.0))
    assert not (flat.mask == Label.BENDING_SURFACE).any() and flat.slope_rad == 0.0


def test_vanishing_point_of_flat_straight_planks_is_projection_of_path_direction():
    spec = SceneSpec(**SMALL, yaw_rad=0.08, pitch_rad=0.12, roll_rad=0.0, kerb_width_m=0.1,
                     fence_style='none')
    scene = render_scene(spec)
    vp = scene.vp_path[:2] / scene.vp_path[2]
    # looking right (yaw > 0) puts the path's VP left of the centre; pitch down: above
    assert vp[0] < scene.camera.cx and vp[1] < scene.camera.cy
    path = np.isin(scene.mask, [1, 2])
    rows = np.arange(150, 235)
    lefts = np.array([np.flatnonzero(path[r]).min() for r in rows], float)
    rights = np.array([np.flatnonzero(path[r]).max() for r in rows], float)
    # fit x = a*y + b to each edge of the mask and intersect the two lines
    al, bl = np.polyfit(rows, lefts, 1)
    ar, br = np.polyfit(rows, rights, 1)
    y = (br - bl) / (al - ar)
    x = al * y + bl
    assert np.hypot(x - vp[0], y - vp[1]) < 3.0
    far = scene.camera.project(np.array([[0.0, 0.0, 1e7]]))[0]
    np.testing.assert_allclose(far, vp, atol=0.05)


def test_roll_turns_the_horizon_clockwise():
    spec = SceneSpec(**SMALL, roll_rad=0.1, fence_style='none', pitch_rad=0.0)
    mask = render_scene(spec).mask
    sky = mask == Label.OVERHEAD
    left_edge = np.flatnonzero(~sky[:, 10]).min()
    right_edge = np.flatnonzero(~sky[:, -10]).min()
    assert right_edge > left_edge + 10


@pytest.mark.parametrize('curvature', [0.1, -0.1])
def test_bend_points_and_label(curvature):
    spec = SceneSpec(**SMALL, bend_curvature=curvature, bend_start_m=5.0, fence_style='rope',
                     post_spacing_m=2.5, post_width_m=0.2)
    scene = render_scene(spec)
    pts = path_point(spec, np.array([7.0, 9.0]))
    # a left bend (curvature > 0) goes to -X along the arc, a right bend to +X
    assert np.sign(pts[1, 0]) == -np.sign(curvature)
    assert abs(pts[1, 0]) > abs(pts[0, 0]) > 0.0
    # the arc keeps the arc length: consecutive centre-line points 0.5 m apart
    p = path_point(spec, np.array([6.0, 6.5]))
    assert np.linalg.norm(p[1] - p[0]) == pytest.approx(0.5, abs=1e-3)
    assert (_labels_at(scene, pts) == Label.BENDING_SURFACE).all()
    assert _labels_at(scene, path_point(spec, np.array([3.0])))[0] == Label.PATH_FLOOR
    # the outer fence's posts stand at multiples of post_spacing_m along that fence
    outer = 'right' if curvature > 0 else 'left'
    post = fence_point(spec, outer, np.array([7.5 + 0.1]), 0.3)
    assert _labels_at(scene, post)[0] == (Label.RIGHT_SIDE if curvature > 0
                                          else Label.LEFT_SIDE)


def test_sequence_phases_and_truth():
    specs = sequence_specs(24, seed=5)
    names = [s.name for s in specs]
    order = [n for i, n in enumerate(names) if i == 0 or names[i - 1] != n]
    assert order == ['flat', 'up', 'flat', 'down', 'bend_left', 'bend_right']
    frames = list(generate_sequence(6, seed=5, base=SceneSpec(**SMALL)))
    assert len(frames) == 6
    for spec, frame in zip(sequence_specs(6, seed=5, base=SceneSpec(**SMALL)), frames,
                           strict=True):
        sign = {'up': 1, 'down': -1}.get(spec.name, 0)
        assert np.sign(frame.slope_rad) == sign
    travel = [s.travel_m for s in specs]
    assert all(b > a for a, b in zip(travel, travel[1:], strict=False))


def test_bad_spec_raises_value_error():
    with pytest.raises(ValueError, match='focal_px'):
        SceneSpec(focal_px=-1.0)
    with pytest.raises(ValueError, match='fence_style'):
        SceneSpec(fence_style='wall')
    with pytest.raises(ValueError):
        render_scene('not a spec')
    with pytest.raises(ValueError):
        sequence_specs(0)


def test_canopy_is_overhead_and_darkens_the_sky():
    base = SceneSpec(**SMALL, pitch_rad=-0.05, seed=4)
    open_sky = render_scene(base)
    leafy = render_scene(replace(base, canopy_cover=0.6, canopy_height_m=5.0))
    # over flat ground the canopy only replaces sky: the same labels, label 5
    np.testing.assert_array_equal(open_sky.mask, leafy.mask)
    over = open_sky.mask == Label.OVERHEAD
    grey_open = open_sky.image[over].mean(axis=1)
    grey_leafy = leafy.image[over].mean(axis=1)
    darker = (grey_leafy < grey_open - 40).mean()
    assert 0.2 < darker < 0.95
    # more cover, more leaves
    denser = render_scene(replace(base, canopy_cover=0.9)).image[over].mean(axis=1)
    assert (denser < grey_open - 40).mean() > darker


def test_side_surface_contains_the_fence_material_and_the_gaps():
    spec = SceneSpec(**SMALL, fence_style='rope', post_spacing_m=2.0, post_width_m=0.1,
                     travel_m=0.0, kerb_width_m=0.1)
    scene = render_scene(spec)
    surf, mask = scene.side_surface, scene.mask
    for lab in (Label.LEFT_SIDE, Label.RIGHT_SIDE):
        # every material pixel is on the surface of the same side
        assert (surf[mask == lab] == lab).all()
    # a point between posts and between the ropes: grass behind the fence, surface in front
    gap = fence_point(spec, 'right', np.array([5.0]), 0.25)
    uv = np.round(scene.camera.project(gap)[0]).astype(int)
    assert mask[uv[1], uv[0]] == Label.UNCLASSIFIED
    assert surf[uv[1], uv[0]] == Label.RIGHT_SIDE
    # the planks and the sky are never fence surface
    assert not surf[np.isin(mask, [1, 2, 5])].any()
