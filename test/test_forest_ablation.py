"""``bendpath ablation`` on a tiny drawn trail data set (trail_mask layout)."""

import json

import cv2
import numpy as np
from test_forest_pipeline import forest_scene, road_truth

from bendpath_ros.cli.main import main
from bendpath_ros.evaluation.ablation import CUMULATIVE


def _dataset(root, n=3):
    for i in range(n):
        d = root / f'f{i:03d}'
        d.mkdir(parents=True)
        shift = 20 * (i - 1)
        cv2.imwrite(str(d / 'rgb.png'), np.roll(forest_scene(seed=i), shift, axis=1))
        truth = np.roll(road_truth(), shift, axis=1).astype(np.uint8) * 255
        cv2.imwrite(str(d / 'trail_mask.png'), truth)


def test_ablation_table_has_every_stage_and_the_baselines(tmp_path, capsys):
    data, out = tmp_path / 'data', tmp_path / 'out'
    _dataset(data)
    assert main(['ablation', str(data), '--out', str(out), '--quiet']) == 0
    text = (out / 'ablation.md').read_text()
    for row in CUMULATIVE + ('average mask (in-sample)', 'bottom trapezoid',
                             'bending (seed 000 alone)'):
        assert f'| {row}' in text, row
    report = json.loads((out / 'ablation.json').read_text())
    assert report
    # The full forest method finds the drawn road far better than the paper-only row.
    rows = {line.split('|')[1].strip(): line.split('|')[2].strip()
            for line in text.splitlines() if line.startswith('| ') and '---' not in line}
    assert float(rows[CUMULATIVE[5]]) > 0.8
    assert float(rows[CUMULATIVE[5]]) > float(rows[CUMULATIVE[0]])


def test_ablation_bad_data_dir_is_exit_status_2(tmp_path, capsys):
    assert main(['ablation', str(tmp_path / 'missing'), '--out', str(tmp_path)]) == 2
    assert 'bendpath ablation' in capsys.readouterr().err
