"""No input makes a frame's work unbounded: the stages' inputs are capped, counted.

A large frame drawn full of short segments (thousands of lines, hundreds of corners) goes
through ``understand(auto)``; every stage whose cost grows with the number of segments or
of segment pairs is spied on, and what it was handed is checked against its cap. Counting
work, not timing it, keeps the test independent of the machine's load.
"""

import cv2
import numpy as np
import pytest

from bendpath_ros.core import angle_projections as ap_module
from bendpath_ros.core import lines as lines_module
from bendpath_ros.core.angle_projections import AngleProjectionConfig
from bendpath_ros.core.forest import road_vp as road_vp_module
from bendpath_ros.core.forest import trunks as trunks_module
from bendpath_ros.core.forest.road_vp import RoadVPConfig
from bendpath_ros.core.forest.trunks import TrunkConfig
from bendpath_ros.core.lines import LineConfig
from bendpath_ros.core.pipeline import PipelineConfig, understand


def _clutter(h: int = 1080, w: int = 1920, n: int = 6000, seed: int = 0) -> np.ndarray:
    """Return a frame of ``n`` random short strokes plus a fine grid (many corners)."""
    rng = np.random.default_rng(seed)
    img = np.full((h, w, 3), 120, np.uint8)
    p = rng.uniform((0, 0), (w, h), (n, 2))
    a = rng.uniform(0, np.pi, n)
    length = rng.uniform(12, 60, n)
    q = p + length[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
    grey = rng.integers(0, 256, n)
    for (x0, y0), (x1, y1), g in zip(p.astype(int), q.astype(int), grey, strict=True):
        cv2.line(img, (int(x0), int(y0)), (int(x1), int(y1)), (int(g),) * 3, 2)
    img[::40, :] = 250
    img[:, ::40] = 10
    return img


@pytest.fixture(scope='module')
def spied():
    """Run ``auto`` on the clutter frame with spies on the capped stages; return their log."""
    log: dict[str, list[int]] = {'segments': [], 'endpoint_pairs': [], 'trunks': [],
                                 'road_vp': []}
    mp = pytest.MonkeyPatch()
    real_filter = lines_module.filter_segments

    def filter_segments(seg, config=None):
        out = real_filter(seg, config)
        log['segments'].append(len(out))
        return out

    real_pairs = ap_module._endpoint_pairs

    def endpoint_pairs(ends, weight, cell, per_cell, max_candidates):
        ea, eb = real_pairs(ends, weight, cell, per_cell, max_candidates)
        log['endpoint_pairs'].append(len(ea))
        return ea, eb

    real_trunks = trunks_module.find_trunk_pairs

    def find_trunk_pairs(segments, *args, **kwargs):
        out = real_trunks(segments, *args, **kwargs)
        log['trunks'].append(len(out.pairs))
        return out

    mp.setattr(lines_module, 'filter_segments', filter_segments)
    mp.setattr(ap_module, '_endpoint_pairs', endpoint_pairs)
    mp.setattr(trunks_module, 'find_trunk_pairs', find_trunk_pairs)
    import bendpath_ros.core.forest.understand as forest_understand
    if hasattr(forest_understand, 'find_trunk_pairs'):
        mp.setattr(forest_understand, 'find_trunk_pairs', find_trunk_pairs)
    real_vp = road_vp_module.road_vanishing_point

    def road_vanishing_point(segments, *args, **kwargs):
        log['road_vp'].append(len(segments))
        return real_vp(segments, *args, **kwargs)

    mp.setattr(road_vp_module, 'road_vanishing_point', road_vanishing_point)
    if hasattr(forest_understand, 'road_vanishing_point'):
        mp.setattr(forest_understand, 'road_vanishing_point', road_vanishing_point)
    try:
        result = understand(_clutter(), 'auto')
    finally:
        mp.undo()
    return log, result


def test_the_clutter_frame_is_hard_enough_to_reach_the_caps(spied):
    log, _ = spied
    # the frame must actually saturate the line cap, or the test checks nothing
    assert max(log['segments']) == PipelineConfig().lines.max_segments


def test_every_detection_returns_at_most_its_segment_cap(spied):
    log, _ = spied
    caps = {PipelineConfig().lines.max_segments, LineConfig().max_segments}
    assert log['segments'] and max(log['segments']) <= max(caps)


def test_corner_candidates_stay_under_their_cap(spied):
    log, _ = spied
    assert log['endpoint_pairs'], 'the angle projections never ran'
    assert max(log['endpoint_pairs']) <= AngleProjectionConfig().max_candidates


def test_trunk_pairs_and_road_votes_stay_bounded(spied):
    log, _ = spied
    # a trunk pair is a mutual best partner: at most one pair per two capped segments
    assert all(n <= TrunkConfig().max_segments // 2 for n in log['trunks'])
    # the road vanishing point's voters are capped inside; what it is handed is at most
    # one detection's segments
    assert all(n <= LineConfig().max_segments for n in log['road_vp'])
    assert RoadVPConfig().max_segments <= LineConfig().max_segments


def test_the_frame_still_gives_a_complete_answer(spied):
    _, result = spied
    assert result.mask.shape == (1080, 1920)
    assert result.slope_rad is None or np.isfinite(result.slope_rad)
