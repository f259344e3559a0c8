"""Motion persistence of the session: flickers are not published, a lasting slope is."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bendpath_ros.core.session import PerceptionSession, SessionConfig
from bendpath_ros.core.slope import motion_for_slope
from bendpath_ros.core.types import SceneUnderstanding

UP, DOWN, LEVEL = math.radians(8.0), math.radians(-8.0), 0.0
DT = 0.1  # 10 Hz


def scene(slope, confidence=0.8):
    """Return a per-frame result as the pipeline gives it (slope, motion, confidence)."""
    return SceneUnderstanding('auto', (4, 4), np.zeros((4, 4), np.uint8), slope_rad=slope,
                              motion=motion_for_slope(slope), slope_confidence=confidence)


def published(slopes, persist, stamps=None, smoothing_tau=0.3):
    """Feed per-frame slopes through ``process``; return the published (motion, confidence)."""
    frames = iter([scene(s) for s in slopes])
    session = PerceptionSession(config=SessionConfig(persist_frames=persist,
                                                     smoothing_tau=smoothing_tau),
                                understand=lambda image, method, config: next(frames))
    image = np.zeros((4, 4), np.uint8)
    stamps = stamps if stamps is not None else [1.0 + k * DT for k in range(len(slopes))]
    out = []
    for t in stamps:
        r = session.process(image, t)
        out.append((motion_for_slope(r.slope_rad), r.confidence))
    return out


def motions(results):
    return [m for m, _ in results]


def test_a_flickering_false_slope_is_not_published():
    # 12 deg flickers: one frame of the 0.3 s smoothing at 10 Hz moves the slope by 28 %
    # of a step (3.4 deg), beyond the dead band, so without persistence they are published
    up, down = math.radians(12.0), math.radians(-12.0)
    slopes = [LEVEL, LEVEL, up, LEVEL, down, LEVEL, up, LEVEL]
    gated = published(slopes, persist=2)
    assert motions(gated) == ['maintain'] * len(slopes)
    # a flicker frame is a frame without evidence: the level slope held, its confidence
    # fading over hold_time (0.5 s), so the advisor is not told "level" with full trust
    assert gated[2][1] == pytest.approx(0.8 * (1 - DT / 0.5))
    # the session as it was publishes the flickers (smoothed, still outside the dead band)
    assert 'accelerate' in motions(published(slopes, persist=0))


@pytest.mark.parametrize('persist', [2, 3, 4])
def test_a_persistent_slope_is_published_after_persist_frames(persist):
    slopes = [LEVEL] * 3 + [DOWN] * 6
    got = motions(published(slopes, persist))
    first = got.index('brake')
    assert first == 3 + persist - 1                       # persist - 1 frames = the added delay
    assert got[first:] == ['brake'] * (len(slopes) - first)
    # the average restarts from the agreeing frames: the published slope is theirs, not
    # dragged through the dead band by the level frames before
    frames = iter([scene(s) for s in slopes])
    session = PerceptionSession(config=SessionConfig(persist_frames=persist),
                                understand=lambda *a, **k: next(frames))
    slope = [session.process(np.zeros((4, 4), np.uint8), 1.0 + k * DT).slope_rad
             for k in range(len(slopes))]
    assert slope[first] == pytest.approx(DOWN)


def test_returning_to_level_needs_the_same_run_and_is_then_immediate():
    slopes = [UP] * 4 + [LEVEL] * 4
    gated = motions(published(slopes, persist=2))
    # the start of a stream counts as level: the first up frame waits (nothing published)
    assert gated == [None] + ['accelerate'] * 4 + ['maintain'] * 3
    # the moving average alone trails the old slope for several frames
    baseline = motions(published(slopes, persist=0))
    assert baseline[4:6] == ['accelerate', 'accelerate']


def test_frames_without_evidence_neither_break_nor_extend_the_run():
    slopes = [LEVEL, LEVEL, DOWN, None, DOWN, DOWN]
    assert motions(published(slopes, persist=2)) == ['maintain'] * 4 + ['brake'] * 2
    # a frame of a third motion starts a new run
    slopes = [LEVEL, LEVEL, DOWN, UP, DOWN, DOWN]
    assert motions(published(slopes, persist=2)) == ['maintain'] * 5 + ['brake']


def test_a_cut_in_the_stream_resets_the_pending_run():
    slopes = [LEVEL, LEVEL, DOWN, DOWN, DOWN]
    # stamps going back (a bag looping) between the two down frames: a new stream
    back = [1.0, 1.1, 1.2, 0.0, 0.1]
    assert motions(published(slopes, 2, back)) == ['maintain', 'maintain', 'maintain',
                                                  None, 'brake']
    # a jump forward longer than hold_time: the run starts over, the stale state is gone
    jump = [1.0, 1.1, 1.2, 5.0, 5.1]
    assert motions(published(slopes, 2, jump)) == ['maintain', 'maintain', 'maintain',
                                                  None, 'brake']


def test_off_by_default_and_one_frame_is_off():
    assert SessionConfig().persist_frames == 0
    slopes = [LEVEL, UP, UP, LEVEL, DOWN]
    for persist in (0, 1):
        assert published(slopes, persist, smoothing_tau=0.0) == published(slopes, 0, None, 0.0)
    assert motions(published(slopes, 0, smoothing_tau=0.0)) == [
        'maintain', 'accelerate', 'accelerate', 'maintain', 'brake']
    for bad in (-1, 21, 2.5, True):
        with pytest.raises(ValueError):
            SessionConfig(persist_frames=bad)


def test_the_motion_of_a_frame_uses_the_pipeline_dead_band():
    from types import SimpleNamespace
    wide = SimpleNamespace(slope=SimpleNamespace(dead_band_rad=math.radians(5.0)))
    four = math.radians(4.0)
    for band, expected in ((None, (math.nan, 0.0)), (wide, (four, 0.8))):
        session = PerceptionSession(band, SessionConfig(persist_frames=2),
                                    understand=lambda *a, **k: None)
        slope, conf = session.update(1.0, four, 0.8)
        # 4 deg is a slope with the default 2 deg band (pending: nothing published yet),
        # level with a 5 deg band (published at once)
        assert (slope, conf) == pytest.approx(expected, nan_ok=True)
