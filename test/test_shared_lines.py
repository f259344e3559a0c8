"""Line detections per frame of ``auto``, counted; with ``share_lines`` every stage reads one.

The detector is counted by wrapping :func:`bendpath_ros.core.lines._detector` (the one
place every caller of :func:`~bendpath_ros.core.lines.detect_segments` gets its LSD from).
"""

from dataclasses import replace

import numpy as np
import pytest

from bendpath_ros.core import lines as lines_module
from bendpath_ros.core.forest import understand_forest
from bendpath_ros.core.fusion import FusionConfig
from bendpath_ros.core.pipeline import PipelineConfig, understand, understand_bending
from bendpath_ros.core.synthetic import random_spec, render_scene


class _Counting:
    """A detector wrapper that records the shape of the image of every ``detect`` call."""

    def __init__(self, det, log):
        self._det, self._log = det, log

    def detect(self, image):
        out = self._det.detect(image)
        self._log.append(image.shape)
        return out


@pytest.fixture()
def detections(monkeypatch):
    log: list = []
    real = lines_module._detector
    monkeypatch.setattr(lines_module, '_detector',
                        lambda *a, **k: _Counting(real(*a, **k), log))
    return log


def _frames():
    # generated board walks (near board planes, so the slope cues and the far band run)
    # at 640x480, and a frame without any structure
    frames = [render_scene(random_spec(7000 + i)).image for i in range(4)]
    rng = np.random.default_rng(0)
    frames.append(rng.integers(0, 255, (480, 640, 3), dtype=np.uint8))
    return frames


def _far_band_rows(res, shape, cfg):
    """Rows of the far band :func:`~bendpath_ros.core.slope.far_band_segments` may crop."""
    planes = res.details['bending']['board_planes']
    near = planes[0]
    h = shape[0]
    y0 = max(0, int(np.floor(near.vp[1] / near.vp[2] - cfg.slope.far_band_above_frac * h)))
    y1 = min(h, int(np.ceil(near.y_range[0] + cfg.slope.far_band_below_frac * h)))
    return max(y1 - y0, 8)


def _calls(detections, cfg):
    """Per generated frame: (full-frame calls, other calls, result)."""
    out = []
    for img in _frames():
        before = len(detections)
        res = understand(img, 'auto', cfg)
        calls = detections[before:]
        out.append(([c for c in calls if c == img.shape[:2]],
                    [c for c in calls if c != img.shape[:2]], res, img.shape))
    return out


def _check_band(band, res, shape, cfg):
    """Check that a band call is the far band's crop: full width, its rows, not the frame."""
    assert res.details['bending']['board_planes']
    assert band[1] == shape[1]
    assert band[0] <= _far_band_rows(res, shape, cfg) < shape[0]


def _shared(**kw):
    return replace(PipelineConfig(), fusion=FusionConfig(share_lines=True, **kw))


def test_auto_with_shared_lines_detects_the_frame_once(detections):
    """share_lines: one detection of the whole frame; the only other is the far band's crop."""
    cfg = _shared()
    boards = bands = 0
    for full, other, res, shape in _calls(detections, cfg):
        assert len(full) == 1, f'{len(full)} full-frame line detections'
        assert len(other) <= 1
        boards += bool(res.details['bending']['board_planes'])
        for band in other:
            _check_band(band, res, shape, cfg)
            bands += 1
    assert boards >= 2, 'the frames must exercise the board-plane cues'
    assert bands >= 1, 'the frames must exercise the far band'


def test_auto_by_default_detects_once_per_scale(detections):
    """Default: the frame once (bending), the forest's working image once, the far band."""
    cfg = PipelineConfig()
    work = None
    for full, other, res, shape in _calls(detections, cfg):
        w = cfg.forest.work_width
        work = (int(round(shape[0] * w / shape[1])), w)
        assert len(full) == 1
        assert other.count(work) == 1, 'the forest detects once on its working image'
        rest = [c for c in other if c != work]
        assert len(rest) <= 1
        for band in rest:
            _check_band(band, res, shape, cfg)
    assert work is not None


def test_every_stage_sees_the_shared_segments(monkeypatch):
    """Both methods of ``auto`` get the one detection: the same array object."""
    from bendpath_ros.core import fusion, pipeline

    seen = {}
    real_bending, real_forest = pipeline.METHODS['bending'], fusion.understand_forest

    def bending(image, config, segments=None):
        seen['bending'] = segments
        return real_bending(image, config, segments=segments)

    def forest(image, config=None, segments=None, **kw):
        seen['forest'] = segments
        return real_forest(image, config, segments=segments, **kw)

    monkeypatch.setitem(pipeline.METHODS, 'bending', bending)
    monkeypatch.setattr(fusion, 'understand_forest', forest)
    cfg = _shared()
    img = render_scene(random_spec(7001)).image
    res = understand(img, 'auto', cfg)
    shared = seen['bending']
    assert shared is not None and shared is seen['forest']
    assert np.array_equal(shared, lines_module.detect_segments(img, cfg.lines))
    assert 'lines' in res.timings_ms                  # the shared detection's time
    # the bending half reads exactly the shared detection
    assert np.array_equal(understand_bending(img, cfg, segments=shared).segments,
                          understand(img, 'bending', cfg).segments)
    # the forest half keeps a subset of its rows: the long ones at its working scale
    view = understand_forest(img, cfg.forest, segments=shared).segments
    rows = {tuple(r) for r in np.round(shared, 6)}
    assert 0 < len(view) < len(shared)
    assert all(tuple(r) in rows for r in np.round(view, 6))
    s = cfg.forest.work_width / img.shape[1]
    assert np.all(np.hypot(view[:, 2] - view[:, 0], view[:, 3] - view[:, 1]) * s
                  >= cfg.forest.lines.min_length - 1e-6)


def test_single_methods_detect_their_own(detections):
    img = render_scene(random_spec(7002)).image
    for method in ('forest', 'bending'):
        before = len(detections)
        understand(img, method)
        assert len(detections) - before >= 1
