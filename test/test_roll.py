"""Camera roll: read from the vanishing points, the frame levelled and the result mapped back.

Known geometry: the generator renders a camera rolled by ``roll_rad`` (positive turns the
image clockwise), so the roll the pipeline reads must be that angle, counter-clockwise
positive, and the slope's motion that of the scene.
"""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from bendpath_ros.core.pipeline import PipelineConfig, understand, understand_bending
from bendpath_ros.core.roll import (
    RollConfig,
    camera_roll_deg,
    level_rotation,
    map_back,
    roll_to_correct,
    rotate_image,
    rotate_segments,
    vertical_lean_deg,
)
from bendpath_ros.core.slope import motion_for_slope
from bendpath_ros.core.synthetic import random_spec, render_scene
from bendpath_ros.core.types import Label, SceneUnderstanding, Surface, VanishingPoints

SHAPE = (480, 640)


def _vps(vp3) -> VanishingPoints:
    return VanishingPoints(mvp=np.array([320.0, 200.0, 1.0]), vp2=np.array([1.0, 0.0, 0.0]),
                           vp3=np.asarray(vp3, float), vps=np.eye(3),
                           segment_vp=np.zeros(0, int), confidence=1.0)


@pytest.mark.parametrize('degrees', [-12.0, -3.0, 0.0, 4.0, 9.0])
def test_the_roll_of_a_turned_vertical_vanishing_point(degrees):
    # turn an upright camera's VP3 (straight below, at infinity or finite) by `degrees`
    # with OpenCV's rotation (counter-clockwise positive) about the image centre
    affine = cv2.getRotationMatrix2D(((SHAPE[1] - 1) / 2, (SHAPE[0] - 1) / 2), degrees, 1.0)
    at_infinity = np.r_[affine[:, :2] @ [0.0, 1.0], 0.0]
    finite = np.r_[affine @ [319.5, 239.5 + 3000.0, 1.0], 1.0]
    for vp3 in (at_infinity, finite, -at_infinity):             # up or down: the same roll
        assert camera_roll_deg(_vps(vp3), SHAPE) == pytest.approx(degrees, abs=1e-6)
    assert camera_roll_deg(None, SHAPE) is None


def test_the_lean_of_near_vertical_segments():
    lean = math.radians(5.0)
    x = np.arange(8) * 60.0 + 40.0
    # counter-clockwise in the image (y down): the top of a post moves left
    seg = np.stack([x, np.full(8, 300.0), x - 100 * math.sin(lean),
                    np.full(8, 300.0 - 100 * math.cos(lean))], 1)
    horizontal = np.array([[0.0, 400.0, 600.0, 410.0]] * 5)
    assert vertical_lean_deg(np.vstack([seg, horizontal]), SHAPE) == pytest.approx(5.0, abs=1e-6)
    assert vertical_lean_deg(seg[:2], SHAPE) is None                 # too few
    assert vertical_lean_deg(horizontal, SHAPE) is None


def test_a_roll_is_corrected_only_when_both_readings_agree_within_the_bounds():
    def vps(degrees, confidence=1.0):
        affine = cv2.getRotationMatrix2D(((SHAPE[1] - 1) / 2, (SHAPE[0] - 1) / 2), degrees, 1.0)
        return replace(_vps(np.r_[affine[:, :2] @ [0.0, 1.0], 0.0]), confidence=confidence)

    def posts(degrees):
        lean = math.radians(degrees)
        x = np.arange(8) * 60.0 + 40.0
        return np.stack([x, np.full(8, 300.0), x - 100 * math.sin(lean),
                         np.full(8, 300.0 - 100 * math.cos(lean))], 1)

    assert roll_to_correct(vps(6.0), posts(6.5), SHAPE) == pytest.approx(6.0)
    assert roll_to_correct(vps(-6.0), posts(-5.0), SHAPE) == pytest.approx(-6.0)
    assert roll_to_correct(vps(6.0), posts(1.0), SHAPE) is None        # the readings disagree
    assert roll_to_correct(vps(6.0), posts(6.0)[:2], SHAPE) is None    # too few verticals
    assert roll_to_correct(vps(2.0), posts(2.0), SHAPE) is None        # a level mount's
    assert roll_to_correct(vps(30.0), posts(30.0), SHAPE) is None      # beyond max_deg
    assert roll_to_correct(vps(6.0, 0.3), posts(6.0), SHAPE) is None   # weak vanishing points
    assert roll_to_correct(vps(6.0), posts(6.0), SHAPE, RollConfig(enabled=False)) is None
    assert roll_to_correct(None, posts(6.0), SHAPE) is None


def test_map_back_undoes_the_levelling():
    roll = 7.0
    level = level_rotation(SHAPE, roll)
    back = cv2.invertAffineTransform(level)
    poly = np.array([[100.0, 400.0], [500.0, 420.0], [330.0, 250.0]])
    levelled_poly = poly @ level[:, :2].T + level[:, 2]
    mask = np.zeros(SHAPE, np.uint8)
    cv2.fillPoly(mask, [np.round(levelled_poly).astype(np.int32)], int(Label.PATH_FLOOR))
    quad = np.array([[1.0, 2.0, 10.0], [-1.0, 2.0, 10.0], [-1.0, 2.0, 20.0], [1.0, 2.0, 20.0]])
    result = SceneUnderstanding(
        'bending', SHAPE, mask, surfaces=(Surface('floor', Label.PATH_FLOOR, levelled_poly,
                                                  0.0, quad),),
        segments=np.hstack([levelled_poly[:2], levelled_poly[1:]]).reshape(-1, 4),
        vanishing=_vps(np.r_[level[:, :2] @ [0.0, 1.0], 0.0]),
        details={'outline_slope': object(), 'outline_surface': None})
    out = map_back(result, back, roll)
    np.testing.assert_allclose(out.surfaces[0].polygon, poly, atol=1e-9)
    np.testing.assert_allclose(out.segments.reshape(-1, 2)[[0, 1, 3]], poly, atol=1e-9)
    assert camera_roll_deg(out.vanishing, SHAPE) == pytest.approx(0.0, abs=1e-6)
    # the 3D quad turns about the optical axis: depths and the distances in it stay
    np.testing.assert_allclose(out.surfaces[0].quad_3d[:, 2], quad[:, 2])
    np.testing.assert_allclose(np.linalg.norm(out.surfaces[0].quad_3d[:, :2], axis=1),
                               np.linalg.norm(quad[:, :2], axis=1))
    expected = np.zeros(SHAPE, np.uint8)
    cv2.fillPoly(expected, [np.round(poly).astype(np.int32)], 1)
    path = out.mask == Label.PATH_FLOOR
    assert (path & (expected > 0)).sum() / (path | (expected > 0)).sum() > 0.97
    assert out.details['outline_slope'] is None and out.details['roll_deg'] == roll
    assert rotate_image(mask, level, nearest=True).dtype == np.uint8


def test_rotated_segments_are_turned_and_cut_at_the_frame():
    """A rotation about the centre keeps lengths; what leaves the frame is cut at its edge."""
    h, w = SHAPE
    level = level_rotation(SHAPE, 10.0)
    centre = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    inside = np.array([[300.0, 220.0, 340.0, 260.0]])            # near the centre: stays whole
    out = rotate_segments(inside, level, SHAPE)
    assert out.shape == (1, 4)
    np.testing.assert_allclose(np.hypot(*(out[0, 2:] - out[0, :2])), math.hypot(40, 40))
    np.testing.assert_allclose(out[0, :2], level[:, :2] @ inside[0, :2] + level[:, 2])
    # a horizontal line through the centre across the whole width: turned by 10 degrees
    # it leaves the frame at the side edges, so its ends lie on x = 0 and x = W - 1
    across = np.array([[-200.0, centre[1], w + 200.0, centre[1]]])
    cut = rotate_segments(across, level, SHAPE)[0]
    np.testing.assert_allclose(sorted([cut[0], cut[2]]), [0.0, w - 1], atol=1e-9)
    turned = math.degrees(math.atan2(cut[3] - cut[1], cut[2] - cut[0]))
    assert abs(abs(turned) - 10.0) < 1e-6
    # wholly outside after the turn, or cut shorter than min_length: dropped
    far = np.array([[-500.0, -500.0, -400.0, -450.0]])
    assert rotate_segments(far, level, SHAPE).shape == (0, 4)
    above = np.array([[10.0, -3.0, 200.0, -3.0]])                # parallel to the top edge
    assert rotate_segments(above, level_rotation(SHAPE, 0.0), SHAPE).shape == (0, 4)
    corner = np.array([[w - 1.0, 0.0, w + 50.0, -50.0]])         # only its first end inside
    assert rotate_segments(corner, level_rotation(SHAPE, 0.0), SHAPE, min_length=8.0).shape \
        == (0, 4)
    both = rotate_segments(np.vstack([inside, across]), level, SHAPE)
    lengths = np.hypot(both[:, 2] - both[:, 0], both[:, 3] - both[:, 1])
    assert np.all(np.diff(lengths) <= 0)                          # longest first


def test_turned_segments_match_a_detection_on_the_levelled_frame():
    """The turned segments lie on the edges a detection on the levelled image finds."""
    from bendpath_ros.core.lines import detect_segments
    cfg = PipelineConfig()
    image = render_scene(replace(random_spec(7009), roll_rad=0.1)).image
    level = level_rotation(image.shape[:2], math.degrees(0.1))
    turned = rotate_segments(detect_segments(image, cfg.lines), level, image.shape[:2])
    found = detect_segments(rotate_image(image, level), cfg.lines)[:20]
    # distance of each detected segment's two ends from the nearest turned segment's line,
    # among turned segments within 2 degrees of its direction
    def direction(s):
        return np.arctan2(s[:, 3] - s[:, 1], s[:, 2] - s[:, 0]) % np.pi
    dang = np.abs(direction(found)[:, None] - direction(turned)[None, :])
    dang = np.minimum(dang, np.pi - dang)
    d = turned[:, 2:] - turned[:, :2]
    n = np.stack([-d[:, 1], d[:, 0]], 1) / np.hypot(d[:, 0], d[:, 1])[:, None]
    off = [np.abs(((found[:, None, 2 * k:2 * k + 2] - turned[None, :, :2]) * n[None]).sum(-1))
           for k in (0, 1)]
    dist = np.where(dang < math.radians(2.0), np.maximum(off[0], off[1]), np.inf).min(axis=1)
    assert np.mean(dist < 1.0) >= 0.9


@pytest.mark.parametrize('roll_rad', [0.1, -0.1])
def test_a_rolled_camera_is_levelled_and_reads_the_scene_slope(roll_rad):
    spec = replace(random_spec(7009), roll_rad=roll_rad)
    scene = render_scene(spec)
    result = understand_bending(scene.image, PipelineConfig())
    # the generator's positive roll turns the image clockwise: -roll counter-clockwise
    assert result.details['roll_deg'] == pytest.approx(-math.degrees(roll_rad), abs=1.0)
    assert result.motion == motion_for_slope(spec.slope_rad) == 'brake'
    assert result.mask.shape == scene.image.shape[:2]
    assert 'roll' in result.timings_ms


def test_a_rolled_frame_runs_the_stages_after_its_vanishing_points_once(monkeypatch):
    """The later stages of a rolled frame run on the levelled frame alone.

    The roll needs the segments and vanishing points only: the angle projections and the
    seeded outline's colour model run once, and the segments are detected once (the
    levelled frame's are the rolled frame's, turned).
    """
    from bendpath_ros.core import path_outline, pipeline
    calls = {'lines': 0, 'angles': 0, 'seed': 0}

    def counted(name, fn):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return fn(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(pipeline, 'detect_segments', counted('lines', pipeline.detect_segments))
    monkeypatch.setattr(pipeline, 'find_angle_projections',
                        counted('angles', pipeline.find_angle_projections))
    monkeypatch.setattr(path_outline, '_seed_distance',
                        counted('seed', path_outline._seed_distance))
    image = render_scene(replace(random_spec(7009), roll_rad=0.1)).image
    result = understand_bending(image, PipelineConfig())
    assert 'roll_deg' in result.details
    assert calls['lines'] == 1 and calls['angles'] == 1 and calls['seed'] <= 1
    calls.update(lines=0, angles=0)
    upright = understand_bending(render_scene(random_spec(7009)).image, PipelineConfig())
    assert 'roll_deg' not in upright.details
    assert calls['lines'] == 1 and calls['angles'] == 1


def test_an_upright_camera_is_not_levelled():
    for seed in (7002, 7009):
        image = render_scene(replace(random_spec(seed), roll_rad=0.0)).image
        assert 'roll_deg' not in understand_bending(image, PipelineConfig()).details
        assert 'roll_deg' not in understand(image, 'auto').details['bending']
