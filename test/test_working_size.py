"""Working size (``core.working_size``): a soft frame read at the resolution of its detail."""

import dataclasses

import cv2
import numpy as np
import pytest

from bendpath_ros.core.pipeline import PipelineConfig, understand
from bendpath_ros.core.render import overlay
from bendpath_ros.core.slope import motion_for_slope
from bendpath_ros.core.synthetic import random_spec, render_scene
from bendpath_ros.core.types import PATH_LABELS
from bendpath_ros.core.working_size import (
    WorkingSizeConfig,
    softness_ratio,
    to_working,
    working_scale,
)


def _texture(shape=(480, 640), seed=0) -> np.ndarray:
    """Return a sharp random texture (detail in every octave, down to single pixels)."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, shape + (3,), dtype=np.uint8)


def _up(image: np.ndarray, k: int = 2) -> np.ndarray:
    h, w = image.shape[:2]
    return cv2.resize(image, (k * w, k * h), interpolation=cv2.INTER_LINEAR)


def test_upsampling_by_two_empties_the_finest_octave():
    # a frame upsampled by 2 carries no detail finer than two pixels: its finest octave is
    # (nearly) empty against the next one, while a sharp frame has detail in both
    sharp = render_scene(random_spec(7003)).image
    assert softness_ratio(sharp) > 0.5
    assert softness_ratio(_up(sharp)) < WorkingSizeConfig().soft_ratio
    assert softness_ratio(np.full((64, 64), 9, np.uint8)) == 1.0      # no detail at all
    assert softness_ratio(np.zeros((4, 4), np.uint8)) == 1.0         # too small to measure


def test_only_soft_frames_with_room_are_halved():
    soft = _up(_texture())                                   # 1280x960, detail of 640x480
    assert working_scale(soft) == (0.5, 0.5)
    assert working_scale(_texture((960, 1280))) == (1.0, 1.0)             # sharp: as it is
    assert working_scale(_up(_texture((240, 320)))) == (1.0, 1.0)         # 640x480: never
    assert working_scale(_up(_up(_texture((240, 320)), 2), 2)) == (0.5, 0.5)  # stops at 640
    off = WorkingSizeConfig(enabled=False)
    assert working_scale(soft, off) == (1.0, 1.0)


def test_to_working_scales_the_frame_the_static_region_and_a_known_focal():
    img = _up(_texture((120, 160)))
    exclude = np.zeros(img.shape[:2], bool)
    exclude[-40:] = True
    small, ex, focal = to_working(img, exclude, 800.0, (0.5, 0.5))
    assert small.shape == (120, 160, 3) and ex.shape == (120, 160)
    assert ex[-20:].all() and not ex[:-20].any()
    assert focal == 400.0
    assert to_working(img, None, 0.0, (0.5, 0.5))[2] == 0.0       # unknown stays unknown
    grey1 = to_working(img[:, :, :1], None, 0.0, (0.5, 0.5))[0]
    assert grey1.shape == (120, 160, 1)


@pytest.mark.parametrize('seed', [7003, 7008, 7010, 7021, 7027])
def test_a_soft_copy_of_a_scene_gets_the_motion_of_its_true_slope(seed):
    # known geometry: a generated path at 640x480 and the same frame upsampled by 2 (a
    # camera whose pixels outnumber its detail) show the same scene -- the soft copy must
    # give the true Table 3 motion (brake, maintain, accelerate), and its geometry in the
    # copy's own pixels.  Read at 1280x960, 7008 and 7010 got no answer and 7027 (-7.4
    # deg) an accelerate.
    spec = random_spec(seed)
    image = render_scene(spec).image
    truth = motion_for_slope(spec.slope_rad)
    soft = _up(image)
    res = understand(soft, 'auto')
    assert res.motion == truth
    assert res.mask.shape == soft.shape[:2] and res.image_shape == soft.shape[:2]
    assert np.isin(res.mask, PATH_LABELS).mean() > 0.05
    # the vanishing point is the working frame's one in the copy's pixels (2x + 0.5)
    working = understand(to_working(soft, None, 0.0, (0.5, 0.5))[0], 'auto')
    mvp, ref = res.vanishing.mvp, working.vanishing.mvp
    if abs(ref[2]) > 1e-9:
        assert np.allclose(mvp[:2] / mvp[2], 2 * ref[:2] / ref[2] + 0.5, atol=1e-6)
    for s in res.surfaces:
        assert np.all(s.polygon >= -1e4) and np.all(s.polygon <= 1e4)
    assert res.details['work_scale'] == (0.5, 0.5)
    from bendpath_ros.cli.segment import result_json
    assert result_json(res)['work_scale'] == [0.5, 0.5]     # what segment --json reports


def test_the_overlay_of_a_halved_frame_has_the_frames_size():
    spec = random_spec(7011)
    soft = _up(render_scene(spec).image)
    cfg = PipelineConfig()
    res = understand(soft, 'bending', cfg)
    out = overlay(soft, res)
    assert out.shape == soft.shape
    # the stage drawings land in the frame (not in its top-left quarter only)
    changed = np.any(out != soft, axis=2)
    assert changed[soft.shape[0] // 2:, soft.shape[1] // 2:].any()
    unscaled = dataclasses.replace(cfg, working_size=WorkingSizeConfig(enabled=False))
    assert understand(soft, 'bending', unscaled).details.get('work_scale') is None


def test_a_known_focal_length_is_scaled_with_the_frame():
    # the camera's focal length (camera_info, --focal) is in the input's pixels: the halved
    # frame is the image of a camera with half that focal length, so the slope of the soft
    # copy is the slope of its working frame read with half the focal length
    spec = random_spec(7003)
    soft = _up(render_scene(spec).image)
    cfg = PipelineConfig()
    cfg = dataclasses.replace(cfg, slope=dataclasses.replace(cfg.slope,
                                                             focal_px=2.0 * spec.focal_px))
    res = understand(soft, 'auto', cfg)
    small, _, focal = to_working(soft, None, cfg.slope.focal_px, (0.5, 0.5))
    assert focal == spec.focal_px
    ref = understand(small, 'auto', dataclasses.replace(
        cfg, slope=dataclasses.replace(cfg.slope, focal_px=focal)))
    assert res.slope_rad is not None and res.slope_rad == ref.slope_rad
    assert res.motion == motion_for_slope(spec.slope_rad)
