"""The slope decision: cue verdicts, the one arbitration, the calibrated confidence.

Known verdicts in, known choice out; images without slope evidence give no slope.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bendpath_ros.core.pipeline import understand
from bendpath_ros.core.slope import DominantSlope, SlopeCandidates, SlopeConfig
from bendpath_ros.core.slope_cues import DecisionConfig, SlopeVerdict, arbitrate
from bendpath_ros.core.slope_cues.arbitrate import choose_verdict
from bendpath_ros.core.slope_cues.calibration import (
    FEATURE_NAMES,
    NEAR_DEAD_BAND_DEG,
    features,
    predict,
)
from bendpath_ros.core.slope_cues.verdict import level_without_rise, vanishing_verdict

DB = math.radians(2.0)
ANY = DecisionConfig(min_confidence=0.0)   # never abstain: tests the choice alone


def v(cue: str, kind: str, deg: float | None, source: str, **evidence) -> SlopeVerdict:
    return SlopeVerdict(cue, kind, None if deg is None else math.radians(deg), source,
                        evidence)


OUTLINE_UP = v('outline', 'slope', 8.0, 'outline profile', support=200.0, gain=0.95,
               far_rows=80.0)
WEAK_LEVEL = v('outline', 'level', 0.0, 'horizontal (weak outline)', weak=1.0)
BOARD_DOWN = v('board_width', 'slope', -6.0, 'board width far', support=300.0)
VP_UP = v('vanishing', 'slope', 5.0, 'vanishing points', support=120.0)
POSTS_LEVEL = v('posts', 'level', 0.0, 'fence posts level', n_far=4.0)
POSTS_DOWN = v('posts', 'slope', -7.0, 'fence posts', n_far=4.0)
SKY_CREST = v('skyline', 'crest', -5.0, 'skyline crest', support=400.0)
SKY_LEVEL = v('skyline', 'level', 0.0, 'skyline level', support=400.0)


def test_no_verdict_is_no_slope_with_zero_confidence():
    d = arbitrate({}, 1.0, DB)
    assert d.slope_rad is None and d.motion is None and d.confidence == 0.0
    assert d.source == 'none' and not d.abstained


def test_a_deciding_outline_wins_and_counts_who_agrees():
    d = arbitrate({'outline': OUTLINE_UP, 'vanishing': VP_UP, 'board_width': BOARD_DOWN},
                  1.0, DB, ANY)
    assert d.source == 'outline profile' and d.motion == 'accelerate'
    assert math.isclose(d.slope_rad, math.radians(8.0))
    assert (d.agree, d.disagree) == (1, 1)


def test_a_weak_outline_levels_the_consensus_but_not_the_board_widths():
    assert choose_verdict({'outline': WEAK_LEVEL, 'vanishing': VP_UP}) is WEAK_LEVEL
    assert choose_verdict({'outline': WEAK_LEVEL, 'vanishing': VP_UP,
                           'board_width': BOARD_DOWN}) is BOARD_DOWN


def test_posts_decide_an_undecided_frame_and_level_only_a_board_slope():
    assert choose_verdict({'outline': WEAK_LEVEL, 'posts': POSTS_DOWN}) is POSTS_DOWN
    assert choose_verdict({'board_width': BOARD_DOWN, 'posts': POSTS_LEVEL}) is POSTS_LEVEL
    # a level post verdict does not overrule a deciding outline
    assert choose_verdict({'outline': OUTLINE_UP, 'posts': POSTS_LEVEL}) is OUTLINE_UP


def test_the_skyline_speaks_last():
    assert choose_verdict({'outline': WEAK_LEVEL, 'skyline': SKY_CREST}) is SKY_CREST
    assert choose_verdict({'outline': OUTLINE_UP, 'skyline': SKY_CREST}) is OUTLINE_UP
    # its level verdict only where no cue spoke at all
    assert choose_verdict({'skyline': SKY_LEVEL}) is SKY_LEVEL
    assert choose_verdict({'outline': WEAK_LEVEL, 'skyline': SKY_LEVEL}) is WEAK_LEVEL


def test_a_decision_below_min_confidence_abstains_but_names_its_cue():
    d = arbitrate({'outline': OUTLINE_UP}, 1.0, DB, DecisionConfig(min_confidence=1.0))
    assert d.abstained and d.slope_rad is None and d.motion is None
    assert d.source == 'outline profile' and 0.0 < d.confidence < 1.0
    assert d.candidate_motion == 'accelerate'


def test_the_calibration_gives_probabilities_and_reads_its_features():
    x = features(OUTLINE_UP, 1, 0, 0.8, DB)
    assert x.shape == (len(FEATURE_NAMES),)
    assert x[FEATURE_NAMES.index('source=outline profile')] == 1.0
    assert math.isclose(x[FEATURE_NAMES.index('margin')], 6.0 / 15.0)
    assert x[FEATURE_NAMES.index('level')] == 0.0
    p = predict(np.vstack([x, features(VP_UP, 0, 0, 0.8, DB)]))
    assert np.all((p > 0.0) & (p < 1.0))
    # a hand-made table: the probability follows the logistic of the weighted sum
    table = {'intercept': -1.0, 'weights': {'agree': 2.0}}
    assert math.isclose(float(predict(x, table)), 1.0 / (1.0 + math.exp(-1.0)))


def test_a_slope_just_beyond_the_dead_band_reads_as_near_it():
    # near_dead_band: 1 at the dead band's edge, falling linearly to 0 NEAR_DEAD_BAND_DEG
    # beyond it; 0 for level verdicts (a level verdict is not near the band's edge)
    i = FEATURE_NAMES.index('near_dead_band')
    for deg, want in ((2.0, 1.0), (2.0 + NEAR_DEAD_BAND_DEG / 2, 0.5),
                      (2.0 + NEAR_DEAD_BAND_DEG, 0.0), (12.0, 0.0)):
        x = features(v('outline', 'slope', deg, 'outline profile'), 0, 0, 0.5, DB)
        assert math.isclose(x[i], want, abs_tol=1e-9), deg
    assert features(WEAK_LEVEL, 0, 0, 0.5, DB)[i] == 0.0
    # the shipped calibration trusts a read just beyond the band less than a clear one
    p = predict(np.vstack([features(v('outline', 'slope', s * deg, 'outline profile',
                                      support=200.0, gain=0.95, far_rows=80.0), 0, 0, 0.5, DB)
                           for deg in (2.3, 8.0) for s in (1, -1)]))
    assert p[0] < p[2] and p[1] < p[3]


def _dominant(deg: float, support: float) -> DominantSlope:
    empty = SlopeCandidates(np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0, int))
    return DominantSlope(math.radians(deg), None, 0.5, support, empty)


def test_no_sloped_vanishing_point_is_no_verdict_not_level():
    cfg = SlopeConfig()
    assert vanishing_verdict(_dominant(0.0, 0.0), cfg).kind == 'none'
    assert vanishing_verdict(_dominant(6.0, cfg.min_side_support_px - 1), cfg).kind == 'none'
    strong = vanishing_verdict(_dominant(6.0, cfg.min_side_support_px + 50), cfg)
    assert strong.kind == 'slope' and math.isclose(strong.slope_rad, math.radians(6.0))
    # a consensus at the slope limit is a fit that ran out of range, not a measurement
    limit = math.degrees(cfg.max_abs_slope_rad)
    assert vanishing_verdict(_dominant(limit, 1e4), cfg).kind == 'none'


def test_the_rise_check_levels_an_unseen_up_slope_only():
    cfg = SlopeConfig()
    assert level_without_rise(VP_UP, 0.0, cfg).kind == 'level'
    assert level_without_rise(VP_UP, 50.0, cfg) is VP_UP       # path seen above the horizon
    assert level_without_rise(VP_UP, None, cfg) is VP_UP       # not measured: unchanged
    assert level_without_rise(BOARD_DOWN, 0.0, cfg) is BOARD_DOWN


def _fog(h=480, w=640):
    rows = np.linspace(200, 150, h)[:, None, None]
    return np.broadcast_to(rows, (h, w, 3)).astype(np.uint8).copy()


@pytest.mark.parametrize('name, image', [
    ('uniform grey', np.full((480, 640, 3), 128, np.uint8)),
    ('fog', _fog()),
    ('noise', np.random.default_rng(3).integers(0, 256, (480, 640, 3), dtype=np.uint8)),
    ('black', np.zeros((240, 320, 3), np.uint8)),
])
@pytest.mark.parametrize('method', ['bending', 'auto'])
def test_images_without_slope_evidence_give_no_slope(name, image, method):
    r = understand(image, method)
    assert r.slope_rad is None and r.motion is None, (name, r.slope_rad,
                                                      r.slope_decision.source)
    assert r.slope_confidence < DecisionConfig().min_confidence


def _low_contrast_path(h=240, w=320, contrast=9):
    """Return a rising grey path ``contrast`` levels above its verges, and its near plane.

    The near plane's edges ``x = 160 -/+ 0.6 (y - 60)`` vanish at row 60; the path in the
    image narrows to row 30 instead, so it shows above the near horizon (Eq. 30).
    """
    from bendpath_ros.core.slope import EdgePlane
    rows, cols = np.mgrid[0:h, 0:w].astype(float)
    image = np.where(np.abs(cols - 160.0) < 0.6 * np.maximum(rows - 30.0, 0.0),
                     100 + contrast, 100).astype(np.uint8)
    left = np.cross([124.0, 120.0, 1.0], [64.0, 220.0, 1.0])
    right = np.cross([196.0, 120.0, 1.0], [256.0, 220.0, 1.0])
    return image, EdgePlane(np.array([160.0, 60.0, 1.0]), left, right, 10, 10, (120.0, 220.0))


def test_a_grey_frame_and_its_three_channel_copy_are_one_image_for_the_rise_check():
    # a mono8 camera (what perceive receives) and the same pixels read as BGR (a PNG loaded
    # in colour): the colour contrast must not depend on the channel count
    import cv2

    from bendpath_ros.core.slope import path_above_horizon
    for contrast in (9, 30):
        grey, near = _low_contrast_path(contrast=contrast)
        a = path_above_horizon(grey, near, 120.0)
        b = path_above_horizon(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), near, 120.0)
        assert a == b, (contrast, a, b)
    assert path_above_horizon(grey, near, 120.0) > 0          # contrast 30: the rise is seen


@pytest.mark.parametrize('seed', [7000, 7003, 7010])
def test_a_grey_frame_and_its_three_channel_copy_get_the_same_answer(seed):
    # a mono8 camera (what perceive receives) and the same pixels read as BGR (a PNG
    # loaded in colour) are one image: every stage must see them alike
    import cv2

    from bendpath_ros.core.synthetic import random_spec, render_scene
    grey = cv2.cvtColor(render_scene(random_spec(seed, width=320, height=240)).image,
                        cv2.COLOR_BGR2GRAY)
    a = understand(grey, 'auto')
    b = understand(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), 'auto')
    assert a.slope_rad == b.slope_rad and a.motion == b.motion
    assert a.slope_confidence == pytest.approx(b.slope_confidence)
    assert np.array_equal(a.mask, b.mask)


def test_an_outline_crest_is_no_verdict_on_a_monochrome_frame_unless_allowed():
    from bendpath_ros.core.path_outline import OutlineConfig, is_monochrome
    from bendpath_ros.core.pipeline import _crest_allowed
    rng = np.random.default_rng(0)
    colour = rng.integers(0, 256, (32, 48, 3), dtype=np.uint8)
    grey = colour[:, :, 1]
    assert not is_monochrome(colour)
    assert is_monochrome(grey) and is_monochrome(grey[:, :, None])
    assert is_monochrome(np.dstack([grey, grey, grey]))            # grey published as bgr8
    crest = v('outline', 'crest', -6.0, 'outline crest', support=200.0)
    off = OutlineConfig()
    dropped = _crest_allowed(crest, grey, off)
    assert not dropped.speaks and dropped.cue == 'outline' and dropped.slope_rad is None
    assert _crest_allowed(crest, colour, off) is crest              # colour: the crest stands
    assert _crest_allowed(OUTLINE_UP, grey, off) is OUTLINE_UP      # profiles still speak
    assert _crest_allowed(crest, grey, OutlineConfig(monochrome_crests=True)) is crest


@pytest.mark.parametrize('seed', [7024, 7098, 7130])
def test_a_level_path_seen_in_grey_gets_no_confident_brake(seed):
    # known geometry: level generated paths (truth within 1 deg); a monochrome camera sees
    # them by lightness alone, where the path / ground model loses the path before its end
    # (read as a crest: a confident brake when crests were allowed)
    import cv2

    from bendpath_ros.core.synthetic import random_spec, render_scene
    spec = random_spec(seed)
    assert abs(math.degrees(spec.slope_rad)) <= 1.0
    grey = cv2.cvtColor(render_scene(spec).image, cv2.COLOR_BGR2GRAY)
    r = understand(grey, 'auto')
    assert r.slope_decision.source != 'outline crest'
    assert not (r.motion in ('brake', 'accelerate') and r.slope_confidence >= 0.7)


def test_a_far_board_width_slope_is_no_verdict_unless_allowed():
    from bendpath_ros.core.pipeline import _board_slope_allowed
    board_level = v('board_width', 'level', 0.0, 'board width far', support=300.0)
    board_crest = v('board_width', 'crest', -4.0, 'board width crest', support=300.0)
    off = SlopeConfig()
    dropped = _board_slope_allowed(BOARD_DOWN, off)
    assert not dropped.speaks and dropped.slope_rad is None and dropped.cue == 'board_width'
    # the stage still speaks of a level path and of a crest
    assert _board_slope_allowed(board_level, off) is board_level
    assert _board_slope_allowed(board_crest, off) is board_crest
    # with the slopes allowed, the far line decides as before
    assert _board_slope_allowed(BOARD_DOWN, SlopeConfig(board_width_slopes=True)) is BOARD_DOWN
    # and no slope is left to choose where the board widths were the only cue
    assert arbitrate({'board_width': dropped}, 1.0, DB, ANY).slope_rad is None
    assert arbitrate({'board_width': BOARD_DOWN}, 1.0, DB, ANY).motion == 'brake'
