"""Tests of the VP scoring convention and of the ``vp`` / ``eval-vp`` / ``bench`` commands."""

import json
import math

import cv2
import numpy as np
import pytest

from bendpath_ros.cli.main import main
from bendpath_ros.evaluation.vp_accuracy import (
    YudFrame,
    angular_accuracy,
    load_yud,
    vp_errors_deg,
)
from bendpath_ros.evaluation.vp_scenes import render_scene, rotation


def _frame(dirs, f=500.0, pp=(320.0, 240.0)):
    d = np.asarray(dirs, float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return YudFrame(name='x', image_path=None, focal=f, principal_point=pp, dirs=d,
                    vertical=int(np.argmax(np.abs(d[:, 1]))))


def test_angular_accuracy_known_values():
    assert angular_accuracy([0, 0, 0], 5) == pytest.approx(1.0, abs=1e-3)
    assert angular_accuracy([20, 30], 10) == 0.0
    # one perfect, one at 2.5 degrees: (1 * 5 + 0.5 * ... ) -> (5 + 2.5) / 10 = 0.75
    assert angular_accuracy([0, 2.5], 5) == pytest.approx(0.75, abs=1e-3)


def test_scoring_convention_y_up_and_infinity():
    # ground truth in the camera frame with y UP: a point above the centre has Y > 0
    fr = _frame([[0, 1, 0], [1, 0, 0], [0, 0.2, 1]])
    up_in_image = np.array([[320.0, 240.0 - 500 * 0.2, 1.0]])    # y down in the image
    assert vp_errors_deg(up_in_image, fr)[2] == pytest.approx(0.0, abs=1e-5)
    flipped = np.array([[320.0, 240.0 + 500 * 0.2, 1.0]])
    assert vp_errors_deg(flipped, fr)[2] == pytest.approx(math.degrees(2 * math.atan(0.2)))
    # a vertical point at infinity, either sign, and undirected lines
    e = vp_errors_deg(np.array([[0.0, -1.0, 0.0]]), fr)
    assert e[0] == pytest.approx(0.0, abs=1e-5) and e[1] == pytest.approx(90.0)
    assert np.all(vp_errors_deg(np.zeros((0, 3)), fr) == 90.0)


def _scene_folder(tmp_path, n=2):
    for i in range(n):
        sc = render_scene('boxes', rot=rotation(8 * i, 4, 0), seed=i)
        cv2.imwrite(str(tmp_path / f'img{i}.png'), sc.image)
        k_f, cx, cy = sc.focal, (640 - 1) / 2, (480 - 1) / 2
        dirs = sc.rotation.T.copy()           # rows: camera directions of world axes
        dirs[:, 1] *= -1                      # y up, as the data set stores them
        (tmp_path / f'img{i}.json').write_text(json.dumps({
            'image': f'img{i}.png', 'focal_px': k_f, 'principal_point': [cx, cy],
            'vp_dirs_camera': dirs.tolist()}))
    return tmp_path


def test_vp_command_json_contract(tmp_path, capsys):
    _scene_folder(tmp_path)
    (tmp_path / 'bad.png').write_bytes(b'not an image')
    out = tmp_path / 'vp.json'
    status = main(['vp', str(tmp_path), '--json', str(out)])
    assert status == 1                                   # bad.png reported, others done
    assert 'bad.png' in capsys.readouterr().err
    data = json.loads(out.read_text())
    assert set(data) == {'img0', 'img1'}
    for rec in data.values():
        assert set(rec) == {'vps', 'mvp', 'vp2', 'vp3'}
        assert rec['vps'][:3] == [rec['mvp'], rec['vp2'], rec['vp3']]
        assert all(len(p) == 3 for p in rec['vps'])


def test_eval_vp_on_rendered_ground_truth(tmp_path, capsys):
    _scene_folder(tmp_path)
    out = tmp_path / 'scores.json'
    assert main(['eval-vp', str(tmp_path), '--json', str(out)]) == 0
    scores = json.loads(out.read_text())['scores']
    assert scores['n_images'] == 2
    assert scores['aa5'] > 0.6 and scores['median'] < 2.0
    assert len(load_yud(tmp_path)) == 2
    assert main(['eval-vp', str(tmp_path / 'missing')]) == 2


def test_bench_runs_and_reports_stages(tmp_path, capsys):
    out = tmp_path / 'bench.json'
    assert main(['bench', '--count', '2', '--repeat', '1', '--geometry-only',
                 '--json', str(out)]) == 0
    rep = json.loads(out.read_text())
    for label in ('input size', '640x480'):
        st = rep[label]['stages_ms']
        assert set(st) == {'lines', 'vanishing', 'angle_projections', 'geometry'}
        assert st['geometry']['median'] >= st['lines']['median']
        assert rep[label]['segments_per_frame'] > 10
    assert 'median ms' in capsys.readouterr().out


def test_bench_stream_times_a_sequence_beside_a_baseline(tmp_path, capsys):
    """--stream: every frame of the drive once per pass, this release and the baseline."""
    from bendpath_ros.cli.bench import _package_root

    out = tmp_path / 'stream.json'
    assert main(['bench', '--stream', '--count', '3', '--repeat', '2', '--baseline',
                 str(_package_root()), '--json', str(out)]) == 0
    rep = json.loads(out.read_text())['stream']
    assert rep['mode'] == 'stream' and rep['frames'] == 3 and rep['repeat'] == 2
    for side in ('this', 'baseline'):
        st = rep[side]
        assert st['total_cpu_ms']['median'] > 0
        assert st['total_wall_ms']['p95'] >= st['total_wall_ms']['median']
        # each frame's best pass is at most its CPU time in any pass
        assert st['best_cpu_ms']['median'] <= st['total_cpu_ms']['p95']
        assert 'bending.lines' in st['stages_ms'] and 'fusion' in st['stages_ms']
    text = capsys.readouterr().out
    assert 'baseline median ms' in text and 'total (CPU)' in text
    assert main(['bench', '--stream', '--count', '2', '--baseline',
                 str(tmp_path / 'nothing')]) == 2
