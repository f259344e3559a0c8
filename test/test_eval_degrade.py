"""Degraded copies of slope sets: what each degradation does, and that the commands use them."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from bendpath_ros.evaluation.degrade import (
    DEGRADATIONS,
    degrade,
    degraded_frames,
    parse_degradations,
)
from bendpath_ros.evaluation.slope_sets import open_slope_set

STEP = np.full((60, 80, 3), 60, np.uint8)
STEP[:, 40:] = 200                      # a vertical edge between two flat regions


def test_each_degradation_does_what_its_name_says():
    rng_free = {name: degrade(STEP, name, 'k') for name in DEGRADATIONS}
    for name, out in rng_free.items():
        shape = {'soft': (120, 160, 3), 'grey': (60, 80)}.get(name, STEP.shape)
        assert out.shape == shape and out.dtype == np.uint8, name
        np.testing.assert_array_equal(out, degrade(STEP, name, 'k'))     # deterministic
    assert (rng_free['grey'] == cv2.cvtColor(STEP, cv2.COLOR_BGR2GRAY)).all()  # luminance
    soft = rng_free['soft'][:, :, 0].astype(int)
    assert soft[60, 70] == 60 and soft[60, 90] == 200                  # flat beyond the edge
    assert 60 < soft[60, 79] < 200 and (soft == soft[60]).all()         # one pixel's ramp
    blur = rng_free['blur'][:, :, 0].astype(int)
    assert blur[30, 35] == 60 and blur[30, 44] == 200                  # flat beyond 4 px
    assert 60 < blur[30, 39] < 200 and 60 < blur[30, 41] < 200         # the edge is smeared
    assert (blur == blur[30]).all()                                      # along rows only
    noise = rng_free['noise'].astype(float) - STEP
    assert 10.0 < noise[:, :30].std() < 14.0                            # sigma 12 on the flat
    assert not np.array_equal(degrade(STEP, 'noise', 'a'), degrade(STEP, 'noise', 'b'))
    assert abs(rng_free['dark'][:, 50:].mean() - 0.35 * 200) < 2.0
    assert (rng_free['bright'][:, 50:] == 255).all() and rng_free['bright'][:, :30].max() == 138
    texture = np.random.default_rng(3).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    lost = np.abs(degrade(texture, 'jpeg').astype(int) - texture).mean()
    assert lost > 20                                 # quality 15 keeps little fine detail
    smooth = cv2.GaussianBlur(texture, (0, 0), 3.0)   # camera-like detail, not pixel noise
    moved = np.abs(degrade(smooth, 'resave').astype(int) - smooth)
    assert 0 < moved.mean() < 1.5 and moved.max() <= 12   # quality 95: a change no one sees


def test_roll_turns_a_vertical_edge_and_zoom_only_scales_it():
    h, w = STEP.shape[:2]
    for name, tilt in (('roll', 6.0), ('zoom', 0.0)):
        grey = degrade(STEP, name)[:, :, 0].astype(float)
        rows = np.arange(10, h - 10)
        edge_x = np.array([np.argmax(grey[r] > 130) for r in rows], float)
        # the edge x(y) leans by tan(tilt): a counter-clockwise roll moves its top left
        slope = np.polyfit(rows, edge_x, 1)[0]
        assert abs(slope - np.tan(np.radians(tilt))) < 0.03, (name, slope)
        assert (grey > 0).all()                    # no empty corner


def test_unknown_names_and_images_are_refused():
    assert parse_degradations(' blur,noise ') == ('blur', 'noise')
    with pytest.raises(ValueError, match='unknown degradation fog'):
        parse_degradations('blur,fog')
    with pytest.raises(ValueError, match='unknown'):
        degrade(STEP, 'fog')
    with pytest.raises(ValueError, match='uint8'):
        degrade(STEP.astype(np.uint16), 'blur')


def test_degraded_frames_keep_key_truth_and_split_and_read_the_written_files(tmp_path):
    frames = open_slope_set('gen:7000:2')
    copies = degraded_frames(frames, 'blur', tmp_path)
    assert [c.key for c in copies] == [f.key for f in frames]
    assert [c.split for c in copies] == [f.split for f in frames]
    assert [c.truth_deg for c in copies] == [f.truth_deg for f in frames]
    assert all(c.set_name == 'gen:7000:2+blur' and c.gen_seed == -1 for c in copies)
    np.testing.assert_array_equal(copies[0].load(), degrade(frames[0].load(), 'blur',
                                                            'gen:7000:2/7000'))


def test_eval_slope_scores_the_degraded_copies(tmp_path):
    root = tmp_path / 'level'
    root.mkdir()
    frame = open_slope_set('gen:7001:1')[0]
    cv2.imwrite(str(root / '000000.png'), frame.load())
    (root / 'truth.json').write_text(json.dumps({'000000': {'slope_deg': frame.truth_deg}}))
    out = tmp_path / 'scores.json'
    res = subprocess.run([sys.executable, '-m', 'bendpath_ros.cli.main', 'eval-slope',
                          str(root), '--degrade', 'noise', '--json', str(out)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert '| level+noise |' in res.stdout
    record = json.loads(out.read_text())[str(root)]['records'][0]
    assert record['set'] == 'level+noise' and record['key'] == '000000'
    bad = subprocess.run([sys.executable, '-m', 'bendpath_ros.cli.main', 'eval-slope',
                          str(root), '--degrade', 'fog'], capture_output=True, text=True)
    assert bad.returncode == 2 and 'fog' in bad.stderr
