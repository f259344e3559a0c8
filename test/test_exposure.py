"""Exposure normalisation (``core.exposure``): an under-exposed frame read as a normal one."""

import dataclasses

import numpy as np
import pytest

from bendpath_ros.core.exposure import ExposureConfig, exposure_gain, normalise_exposure
from bendpath_ros.core.pipeline import PipelineConfig, understand
from bendpath_ros.core.slope import motion_for_slope
from bendpath_ros.core.synthetic import random_spec, render_scene


def _frame(bright: int, shape=(48, 64)) -> np.ndarray:
    """Return a frame whose brightest channel is ``bright`` on a quarter of it, dim elsewhere."""
    img = np.full(shape + (3,), bright // 4, np.uint8)
    img[:, : shape[1] // 4] = (bright // 2, bright, bright // 3)
    return img


def test_a_normally_exposed_frame_is_returned_as_it_is():
    img = _frame(230)
    assert exposure_gain(img) == 1.0
    assert normalise_exposure(img) is img
    # highlights within min_gain of the target: no gain either (the stages were tuned there)
    assert exposure_gain(_frame(110)) == 1.0


def test_the_gain_brings_the_bright_end_to_the_target_and_is_capped():
    cfg = ExposureConfig()
    assert exposure_gain(_frame(60), cfg) == pytest.approx(cfg.target / 60, rel=0.02)
    assert exposure_gain(_frame(20), cfg) == cfg.max_gain          # nearly black: capped
    assert exposure_gain(np.zeros((40, 40, 3), np.uint8), cfg) == cfg.max_gain
    assert exposure_gain(_frame(60), dataclasses.replace(cfg, enabled=False)) == 1.0
    assert exposure_gain(_frame(60).astype(np.uint16)) == 1.0     # scaled by prepare_bgr
    assert exposure_gain(np.zeros((0, 0, 3), np.uint8)) == 1.0


def test_one_gain_keeps_the_colours_ratios_and_the_alpha():
    img = _frame(60)
    out = normalise_exposure(img)
    g = exposure_gain(img)
    assert out.dtype == np.uint8 and out.shape == img.shape
    assert np.abs(out.astype(float) - img * g).max() <= 0.5 + 1e-9
    grey = normalise_exposure(img[..., 1])                 # 2-D grey frames too
    assert grey.shape == img.shape[:2] and grey.max() == out[..., 1].max()
    bgra = np.dstack([img, np.full(img.shape[:2], 77, np.uint8)])
    out4 = normalise_exposure(bgra)
    assert (out4[..., 3] == 77).all() and (out4[..., :3] == out).all()


@pytest.mark.parametrize('seed', [7003, 7004, 7011, 7021])
def test_a_darkened_scene_gets_the_motion_of_its_true_slope(seed):
    # known geometry: a generated path whose slope (brake, maintain, accelerate) the clean
    # frame gets right; at 0.3 of the light every gradient is 0.3 as strong, the geometry
    # the same -- the darkened frame must give the same Table 3 motion
    spec = random_spec(seed)
    image = render_scene(spec).image
    truth = motion_for_slope(spec.slope_rad)
    assert understand(image, 'auto').motion == truth
    dark = (image * 0.3).astype(np.uint8)
    assert understand(dark, 'auto').motion == truth
    # without the gain most of the frame's lines fall below the detector's gradient bound
    off = PipelineConfig()
    off = dataclasses.replace(off, exposure=dataclasses.replace(off.exposure, enabled=False))
    unlit = understand(dark, 'auto', off)
    assert len(unlit.segments) < 0.6 * len(understand(dark, 'auto').segments)
