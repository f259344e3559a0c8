"""Slope sets and their scoring (``evaluation.slope_sets``, ``bendpath eval-slope``)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from bendpath_ros.core.synthetic import random_spec, render_scene
from bendpath_ros.evaluation.slope_calibration import fit_logistic, source_weights
from bendpath_ros.evaluation.slope_sets import (
    open_slope_set,
    reliability_table,
    rendered_frames,
    score,
    truth_motion,
)


def rec(truth, motion, conf, slope=None, cand=None):
    return {'set': 's', 'key': 'k', 'split': 'a', 'truth_deg': truth, 'motion': motion,
            'confidence': conf, 'slope_deg': slope,
            'candidate_motion': motion if cand is None else cand}


def test_truth_motion_leaves_the_dead_band_edge_unscored():
    assert [truth_motion(g) for g in (5.0, -4.0, 0.5, -1.5, 2.0, -2.9, None)] == [
        'accelerate', 'brake', 'maintain', 'maintain', None, None, None]


def test_score_counts_right_flat_false_alarms_and_dangerous_errors():
    records = [rec(8.0, 'accelerate', 0.9, 7.0),            # right, error 1
               rec(-6.0, 'accelerate', 0.8, 5.0),           # dangerous, confident
               rec(-5.0, None, 0.2, None, 'brake'),          # abstained: not right
               rec(0.5, 'maintain', 0.9, 0.0),               # flat kept
               rec(0.2, 'brake', 0.1, -4.0),                 # false alarm, not confident
               rec(2.0, 'brake', 0.9, -4.0)]                 # not scored (dead band edge)
    s = score(records, min_confidence=0.5)
    assert (s['scored'], s['sloped'], s['flat']) == (5, 3, 2)
    assert math.isclose(s['motion_right'], 1 / 3) and math.isclose(s['flat_kept'], 0.5)
    assert (s['false_alarms'], s['dangerous'], s['answered']) == (1, 1, 4)
    assert s['median_error'][(6.0, 9.0)] == (6.0, 2)            # errors 1 and 11 deg
    # the abstained frame enters the reliability table with its candidate motion (right)
    table = {(lo, hi): (n, frac) for lo, hi, n, frac in s['reliability']}
    assert table[(0.0, 0.3)] == (2, 0.5)


def test_reliability_table_bins_by_confidence():
    rows = reliability_table([0.1, 0.95, 0.92, 0.55], [False, True, False, True])
    got = {(lo, hi): (n, frac) for lo, hi, n, frac in rows if n}
    assert got == {(0.0, 0.3): (1, 0.0), (0.9, 1.0): (2, 0.5), (0.5, 0.6): (1, 1.0)}


def test_the_logistic_fit_recovers_a_known_model():
    import numpy as np
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4000, 2))
    p = 1 / (1 + np.exp(-(1.5 * x[:, 0] - 1.0 * x[:, 1] + 0.5)))
    y = (rng.random(4000) < p).astype(float)
    w, b = fit_logistic(x, y, np.ones(4000), l2=0.0)
    assert np.allclose(w, [1.5, -1.0], atol=0.15) and abs(b - 0.5) < 0.15
    # equal weight per source: 3 samples of A and 1 of B carry the same total weight
    sw = source_weights(np.array(['A', 'A', 'A', 'B'], object))
    assert math.isclose(sw[:3].sum(), sw[3:].sum())
    # a scaled source (by name prefix) carries that fraction of another's total weight
    sw = source_weights(np.array(['gen:1', 'gen:1', 'B'], object), {'gen': 0.25})
    assert math.isclose(sw[:2].sum(), 0.25 * sw[2])


@pytest.fixture(scope='module')
def level_folder(tmp_path_factory):
    """Write a kitti-level-dev style folder of four generated frames (truth: their slopes)."""
    root = tmp_path_factory.mktemp('level')
    truth = {}
    for i in range(4):
        sc = render_scene(random_spec(7000 + i, width=320, height=240))
        cv2.imwrite(str(root / f'{i:06d}.png'), sc.image)
        truth[f'{i:06d}'] = {'slope_deg': math.degrees(sc.slope_rad), 'motion': 'maintain'}
    (root / 'truth.json').write_text(json.dumps(truth))
    return root, truth


def test_open_slope_set_reads_both_layouts(level_folder):
    root, truth = level_folder
    frames = open_slope_set(str(root))
    assert [f.key for f in frames] == sorted(truth)
    assert [f.split for f in frames] == ['a', 'a', 'b', 'b']
    assert frames[0].load().shape == (240, 320, 3)
    gen = open_slope_set('gen:7000:3')
    assert [f.key for f in gen] == ['7000', '7001', '7002']
    assert math.isclose(gen[1].truth_deg, math.degrees(random_spec(7001).slope_rad))
    with pytest.raises(ValueError, match='truth.json'):
        open_slope_set(str(root.parent))


def test_generator_frames_at_another_camera_size(tmp_path):
    # gen:SEED:N:WxH: the same scenes through a camera of that size, the same horizontal
    # field of view (focal scaled with the width), the same truth
    (small,) = open_slope_set('gen:7002:1:320x180')
    (native,) = open_slope_set('gen:7002:1')
    assert small.truth_deg == native.truth_deg and small.key == native.key
    img = small.load()
    assert img.shape == (180, 320, 3)
    spec = random_spec(7002)
    assert native.load().shape == (spec.height, spec.width, 3)
    for bad in ('gen:7002:1:320', 'gen:7002:1:8x8', 'gen:7002:1:axb', 'gen:1:2:3x4:5'):
        with pytest.raises(ValueError, match='WxH'):
            open_slope_set(bad)
    # a baseline renders by seed at its own size: such frames reach it as files
    (copy,) = rendered_frames([small], tmp_path)
    assert copy.gen_seed == -1 and copy.image_path
    np.testing.assert_array_equal(copy.load(), img)
    assert rendered_frames([native], tmp_path) == [native]


def test_eval_slope_command_prints_and_writes_the_scores(level_folder, tmp_path):
    root, _ = level_folder
    out = tmp_path / 'scores.json'
    res = subprocess.run([sys.executable, '-m', 'bendpath_ros.cli.main', 'eval-slope',
                          str(root), '--json', str(out), '--by-source'],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert '| level' in res.stdout and 'reliability' in res.stdout
    data = json.loads(out.read_text())
    entry = data[str(root)]
    assert entry['score']['frames'] == 4 and len(entry['records']) == 4
    bad = subprocess.run([sys.executable, '-m', 'bendpath_ros.cli.main', 'eval-slope',
                          str(tmp_path / 'missing')], capture_output=True, text=True)
    assert bad.returncode == 1 and 'not a folder' in bad.stderr
    # the pipeline file of segment / perceive: a valid one is used, a broken one refused
    (tmp_path / 'p.yaml').write_text('skyline:\n  enabled: false\n')
    ok = subprocess.run([sys.executable, '-m', 'bendpath_ros.cli.main', 'eval-slope', str(root),
                         '--pipeline-config', str(tmp_path / 'p.yaml')],
                        capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0 and '| level' in ok.stdout, ok.stderr
    (tmp_path / 'q.yaml').write_text('skyline:\n  enabled: 7\n')
    broken = subprocess.run([sys.executable, '-m', 'bendpath_ros.cli.main', 'eval-slope',
                             str(root), '--pipeline-config', str(tmp_path / 'q.yaml')],
                            capture_output=True, text=True, timeout=300)
    assert broken.returncode == 2 and 'q.yaml' in broken.stderr


def test_a_baseline_scores_the_same_sized_generator_frames(tmp_path):
    # the baseline renders generator frames by seed at its own default size; frames of
    # another size must reach it as the same pixels: this checkout as its own baseline
    # gives the same records
    out = tmp_path / 'scores.json'
    repo = Path(__file__).resolve().parents[1]
    res = subprocess.run([sys.executable, '-m', 'bendpath_ros.cli.main', 'eval-slope',
                          'gen:7002:2:320x240', '--baseline', str(repo), '--json', str(out)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    entry = json.loads(out.read_text())['gen:7002:2:320x240']
    assert entry['score']['frames'] == 2
    assert entry['baseline'] == {k: v for k, v in entry['score'].items()
                                 if k in entry['baseline']}
