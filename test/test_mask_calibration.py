"""The mask confidence as a probability: the map's shape and its fit on constructed records.

Known answers: a pool-adjacent-violators fit is non-decreasing and reproduces the rates of
data whose rate already rises with the score; frames of a source count with the source's
weight, not their number; a frame is right when its mask overlaps the truth by the event
IoU or is empty where the truth has no path; a path surface is right when the event share
of its polygon lies on the true path.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bendpath_ros.core.mask_calibration import (
    MASK_EVENT_IOU,
    PATH_KINDS,
    SURFACE_EVENT_PRECISION,
    mask_probability,
    surface_probability,
)
from bendpath_ros.evaluation.mask_calibration import fit_method, frame_samples, isotonic_knots


@pytest.mark.parametrize('method', ['auto', 'forest', 'bending'])
def test_the_shipped_maps_are_probabilities_that_rise_with_the_score(method):
    scores = np.linspace(-0.5, 1.5, 201)
    p = np.array([mask_probability(method, s) for s in scores])
    assert np.all((p >= 0.0) & (p <= 1.0))
    assert np.all(np.diff(p) >= -1e-12)


def test_no_map_or_no_score_is_no_probability():
    assert math.isnan(mask_probability('auto', float('nan')))
    assert math.isnan(mask_probability('a method nobody fitted', 0.5))


def test_isotonic_knots_keep_rising_rates_and_pool_a_violation():
    # rates 0.2, 0.5, 0.8 at scores 0.1, 0.5, 0.9 (ten frames each): already rising
    x = np.repeat([0.1, 0.5, 0.9], 10)
    y = np.concatenate([np.arange(10) < k for k in (2, 5, 8)])
    kx, kp = isotonic_knots(x, y, np.ones(x.size), prior=0.5)
    assert kx == pytest.approx([0.1, 0.5, 0.9])
    # each block pulled by one frame towards the prior: (2 + 0.5) / 11 ...
    assert kp == pytest.approx([2.5 / 11, 5.5 / 11, 8.5 / 11])
    # a falling pair is pooled into one block at the mean score
    x2 = np.repeat([0.2, 0.4], 10)
    y2 = np.concatenate([np.arange(10) < 8, np.arange(10) < 2])
    kx2, kp2 = isotonic_knots(x2, y2, np.ones(x2.size), prior=0.5)
    assert kx2 == pytest.approx([0.3]) and kp2 == pytest.approx([(10 + 0.5) / 21])


def _records(frames):
    """mask_robustness-style records: (id, confidence, (tp, fp, fn, tn))."""
    return {'sequence': [0] * len(frames), 'held_out': [True] * len(frames),
            'records': [{'id': i, 'confidence': {'auto': c}, 'orig': {'auto': {'path': list(k)}}}
                        for i, c, k in frames]}


def test_a_frame_is_right_by_the_event_iou_or_an_empty_mask_without_path():
    frames = [('hit', 0.9, (60, 20, 20, 900)),          # IoU 0.6
              ('miss', 0.9, (40, 30, 30, 900)),         # IoU 0.4
              ('empty', 0.1, (0, 0, 0, 1000)),          # no path, none found
              ('false', 0.1, (0, 50, 0, 950))]          # no path, some found
    s = {r['id']: r['right'] for r in frame_samples(_records(frames), 'auto', 'set')}
    assert MASK_EVENT_IOU == 0.5
    assert s == {'hit': True, 'miss': False, 'empty': True, 'false': False}
    # one sequence: the records' held_out flags do not apply; ids and files do
    rows = frame_samples(_records(frames), 'auto', 'set', holdout=('mis',))
    assert [r['held_out'] for r in rows] == [False, True, False, False]
    assert all(r['held_out'] for r in frame_samples(_records(frames), 'auto', 'set',
                                                    held_out_file=True))


def test_every_source_weighs_the_same_whatever_its_frame_count():
    # source A: 90 frames at score 0.5, all right; source B: 10 frames at 0.5, all wrong
    a = [{'source': 'A', 'confidence': 0.5, 'right': True, 'held_out': False}] * 90
    b = [{'source': 'B', 'confidence': 0.5, 'right': False, 'held_out': False}] * 10
    fit = fit_method(a + b)
    assert fit['confidence'] == [0.5]
    assert fit['probability'][0] == pytest.approx(0.5, abs=0.01)
    assert fit['sources'] == ['A', 'B'] and fit['frames'] == 100


def test_the_command_reports_fitted_and_held_out_frames_without_writing(tmp_path, capsys):
    import json

    from bendpath_ros.evaluation.mask_calibration import TABLE_FILE, main
    before = TABLE_FILE.read_text()
    good = [(f'f{i:03d}', 0.2 + 0.006 * i, (80, 10, 10, 900)) for i in range(100)]
    (tmp_path / 'one.json').write_text(json.dumps(_records(good)))
    (tmp_path / 'two.json').write_text(json.dumps(_records(good[:20])))
    assert main([str(tmp_path / 'one.json'), '--holdout-file', str(tmp_path / 'two.json'),
                 '--holdout', 'f09', '--methods', 'auto']) == 0
    out = capsys.readouterr().out
    assert 'auto, one, fitted (90 frames, 1.00 right)' in out
    assert 'auto, one, held out (10 frames' in out and 'auto, two, held out (20 frames' in out
    assert TABLE_FILE.read_text() == before


def test_a_camera_variation_is_scored_from_its_own_masks_and_scores():
    data = _records([('f000', 0.9, (60, 20, 20, 900))])
    data['records'][0]['variants'] = {'hood cut 15%': {'auto': {
        'confidence': 0.2, 'path': [[10, 80, 10, 900], [60, 20, 20, 900]]}}}
    (row,) = frame_samples(data, 'auto', 'set', variant='hood cut 15%')
    assert row['confidence'] == 0.2 and row['right'] is False      # IoU 0.1 on the cut frame
    assert frame_samples(data, 'auto', 'set', variant='roll +5') == []


@pytest.mark.parametrize('method, kind', [('auto', 'floor'), ('auto', 'bending'),
                                          ('auto', 'road'), ('forest', 'road'),
                                          ('bending', 'floor'), ('bending', 'bending')])
def test_the_shipped_surface_maps_are_probabilities_that_rise_with_the_score(method, kind):
    scores = np.linspace(-0.5, 1.5, 201)
    p = np.array([surface_probability(method, kind, s) for s in scores])
    assert np.all((p >= 0.0) & (p <= 1.0))
    assert np.all(np.diff(p) >= -1e-12)


@pytest.mark.parametrize('kind', ['left', 'right', 'overhead', 'no such kind'])
def test_side_and_overhead_surfaces_have_no_probability(kind):
    assert kind not in PATH_KINDS
    assert math.isnan(surface_probability('auto', kind, 0.9))
    assert math.isnan(surface_probability('a method nobody fitted', 'road', 0.9))


def test_a_surface_is_right_when_most_of_its_polygon_lies_on_the_path():
    from bendpath_ros.evaluation.mask_calibration import surface_samples
    rec = _records([('f000', 0.9, (60, 20, 20, 900)), ('f001', 0.9, (60, 20, 20, 900))])
    k = SURFACE_EVENT_PRECISION
    rec['records'][0]['surfaces'] = {'auto': [['road', 0.8, int(k * 100), 100],
                                              ['road', 0.7, int(k * 100) - 1, 100],
                                              ['floor', 0.6, 100, 100],
                                              ['road', 0.5, 0, 0]]}   # nothing scored
    rec['records'][1]['surfaces'] = {'auto': [['road', 0.4, 0, 50]]}
    rows = surface_samples(rec, 'auto', 'road', 'set', holdout=('f001',))
    assert [(r['confidence'], r['right'], r['held_out']) for r in rows] == [
        (0.8, True, False), (0.7, False, False), (0.4, False, True)]
    assert [r['right'] for r in surface_samples(rec, 'auto', 'floor', 'set')] == [True]
    assert surface_samples(rec, 'forest', 'road', 'set') == []


def test_surface_counts_score_the_polygon_on_the_path_without_ignored_pixels():
    from bendpath_ros.core.types import Label, SceneUnderstanding, Surface
    from bendpath_ros.evaluation.mask_robustness import surface_counts
    path = np.zeros((100, 100), bool)
    path[:, :50] = True                                   # the left half is path
    ignore = np.zeros_like(path)
    ignore[90:] = True                                    # a hood row band, not scored
    square = np.array([[30.0, 0.0], [69.0, 0.0], [69.0, 99.0], [30.0, 99.0]])
    result = SceneUnderstanding('auto', path.shape, np.zeros(path.shape, np.uint8), surfaces=(
        Surface('road', Label.PATH_FLOOR, square, confidence=0.7),
        Surface('left', Label.LEFT_SIDE, square, confidence=0.9)))
    ((kind, conf, on_path, scored),) = surface_counts(result, path, ignore)
    assert (kind, conf) == ('road', 0.7)
    assert scored == 40 * 90 and on_path == 20 * 90       # columns 30-69, rows 0-89
