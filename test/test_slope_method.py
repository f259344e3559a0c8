"""The slope without the mask (``core.fusion.slope_method``) and the session's method per frame."""

import dataclasses

import numpy as np
import pytest

from bendpath_ros.core.fusion import slope_method
from bendpath_ros.core.pipeline import PipelineConfig, understand
from bendpath_ros.core.session import PerceptionSession, SessionConfig
from bendpath_ros.core.synthetic import random_spec, render_scene
from bendpath_ros.core.types import Label


def _slope_of(result):
    d = result.slope_decision
    return (result.slope_rad, result.slope_confidence, result.motion,
            None if d is None else d.source)


def test_auto_runs_the_bending_method_for_its_slope_unless_gated():
    assert slope_method('auto', None) == 'bending'
    assert slope_method('auto', PipelineConfig()) == 'bending'
    gated = PipelineConfig()
    gated = dataclasses.replace(gated, fusion=dataclasses.replace(gated.fusion,
                                                                  bending_gate=0.3))
    assert slope_method('auto', gated) == 'auto'     # bending then depends on the forest
    assert slope_method('forest', None) == 'forest'
    assert slope_method('bending', None) == 'bending'


@pytest.mark.parametrize('share_lines', [False, True])
def test_the_slope_of_auto_is_the_slope_of_its_slope_method(share_lines):
    # generated plank walks, level and sloped: the forest road and the fusion shape the
    # mask only, so the slope, motion, confidence and deciding cue are the same
    cfg = PipelineConfig()
    cfg = dataclasses.replace(cfg, fusion=dataclasses.replace(cfg.fusion,
                                                              share_lines=share_lines))
    motions = set()
    for seed in (7003, 7004, 7011, 7016):
        image = render_scene(random_spec(seed)).image
        auto = understand(image, 'auto', cfg)
        alone = understand(image, slope_method('auto', cfg), cfg)
        assert _slope_of(auto) == _slope_of(alone)
        motions.add(auto.motion)
    assert len(motions) >= 2                     # not only frames without a slope


def test_the_session_runs_the_method_it_is_given_and_forgets_the_mask():
    calls = []
    h, w = 20, 30

    def fake(image, method, config, **kwargs):
        from bendpath_ros.core.types import SceneUnderstanding
        calls.append(method)
        mask = np.zeros((h, w), np.uint8)
        if method == 'bending':
            mask[:, :] = Label.PATH_FLOOR        # a mask unlike the other method's
        return SceneUnderstanding(method=method, image_shape=(h, w), mask=mask,
                                  surfaces=(), slope_rad=None, motion=None, confidence=1.0)

    s = PerceptionSession(None, SessionConfig(method='auto', mask_smoothing_tau=10.0,
                                              static_region=False), understand=fake)
    img = np.zeros((h, w, 3), np.uint8)
    s.process(img, 0.0, 'bending')
    out = s.process(img, 0.1)                    # smoothed over the bending mask
    assert calls == ['bending', 'auto']
    assert (out.scene.mask == Label.PATH_FLOOR).all()
    s.forget_mask()
    out = s.process(img, 0.2)                    # starts from this frame's own mask
    assert not (out.scene.mask == Label.PATH_FLOOR).any()
