"""``bendpath synth`` + ``bendpath eval`` end to end on a tiny generated data set."""

import json
import shutil

import cv2
import numpy as np
import pytest

from bendpath_ros.cli import eval as eval_cli
from bendpath_ros.cli.main import build_parser, main
from bendpath_ros.evaluation.baselines import average_mask
from bendpath_ros.evaluation.datasets import open_dataset
from bendpath_ros.evaluation.runner import evaluate


@pytest.fixture(scope='module')
def synth_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp('synth')
    assert main(['synth', '--out', str(out), '--frames', '5', '--seed', '11',
                 '--width', '160', '--height', '120']) == 0
    return out


def _oracle(dataset):
    """Build a method that returns the true labels (looked up by image content)."""
    table = {f.load_image().tobytes(): cv2.imread(str(f.truth_path), cv2.IMREAD_GRAYSCALE)
             for f in dataset.frames}
    return lambda image: table[image.tobytes()]


def test_synth_writes_the_documented_layout(synth_dir):
    manifest = json.loads((synth_dir / 'synth.json').read_text())
    assert manifest['frames'] == [f'f{i:06d}' for i in range(5)]
    f0 = synth_dir / 'f000000'
    img = cv2.imread(str(f0 / 'image.png'))
    labels = cv2.imread(str(f0 / 'labels.png'), cv2.IMREAD_UNCHANGED)
    assert img.shape == (120, 160, 3) and labels.shape == (120, 160)
    assert set(np.unique(labels)) <= {0, 1, 2, 3, 4, 5}
    truth = json.loads((f0 / 'truth.json').read_text())
    assert {'slope_rad', 'focal_px', 'vp_path', 'camera', 'spec'} <= truth.keys()
    surface = cv2.imread(str(f0 / 'side_surface.png'), cv2.IMREAD_UNCHANGED)
    assert surface.shape == (120, 160) and set(np.unique(surface)) <= {0, 3, 4}
    ds = open_dataset(synth_dir)
    assert ds.layout == 'synth' and ds.has_side and ds.has_slope and len(ds.frames) == 5
    t = ds.frames[0].load_truth()
    np.testing.assert_array_equal(t.path, np.isin(labels, [1, 2]))
    assert t.slope_rad == pytest.approx(truth['slope_rad'])


def test_baselines_in_the_run_match_an_independent_computation(synth_dir):
    ds = open_dataset(synth_dir)
    res = evaluate(ds, {'oracle': _oracle(ds)})
    assert res.summaries[('oracle', 'path')].dataset_iou == pytest.approx(1.0)
    assert res.summaries[('oracle', 'side')].mean_iou == pytest.approx(1.0)
    assert res.class_sets == ('path', 'side', 'side_surface')
    # the oracle knows the material only: the surfaces are larger
    assert res.summaries[('oracle', 'side_surface')].total.fn > 0
    assert res.summaries[('oracle', 'side_surface')].total.fp == 0
    truths = [f.load_truth() for f in ds.frames]
    base = average_mask((t.path, None) for t in truths)
    assert res.baselines['path'].threshold == pytest.approx(base.threshold)
    fixed = base.mask(truths[0].shape)
    tp = sum(int((fixed & t.path).sum()) for t in truths)
    union = sum(int((fixed | t.path).sum()) for t in truths)
    s = res.summaries[('average mask (in-sample)', 'path')]
    assert s.dataset_iou == pytest.approx(tp / union)
    loo = res.summaries[('average mask (leave-one-out)', 'path')]
    assert loo.dataset_iou < s.dataset_iou
    # slope truth flows through: the oracle has no slope estimate
    assert res.slope['oracle']['n'] == 5
    assert all(b['n_none'] == b['n'] for b in res.slope['oracle']['by_range'])
    # parallel workers give the same scores
    res2 = evaluate(ds, {'oracle': _oracle(ds)}, jobs=2)
    assert [f['scores'] for f in res2.frames] == [f['scores'] for f in res.frames]


def test_eval_cli_writes_table_json_and_contact_sheet(synth_dir, tmp_path):
    out = tmp_path / 'ev'
    args = build_parser(only='eval').parse_args(['eval', str(synth_dir), '--out', str(out),
                                                 '--quiet'])
    ds = open_dataset(synth_dir)
    empty = {'empty': lambda image: np.zeros(image.shape[:2], np.uint8)}
    assert eval_cli.run(args, methods={'oracle': _oracle(ds), **empty}) == 0
    md = (out / 'eval.md').read_text()
    for row in ('| oracle |', '| empty |', 'average mask (in-sample), t=',
                'average mask (leave-one-out), t=', 'bottom trapezoid', '## side',
                '## slope'):
        assert row in md
    js = json.loads((out / 'eval.json').read_text())
    assert len(js['frames']) == 5
    assert js['summaries']['oracle|path']['dataset_iou'] == pytest.approx(1.0)
    assert js['summaries']['empty|path']['dataset_iou'] == pytest.approx(0.0)
    sheet = cv2.imread(str(out / 'contact_sheet.png'))
    assert sheet is not None and sheet.shape[0] >= 3 * 100


def test_eval_cli_runs_the_pipeline_and_reports_bad_input(synth_dir, tmp_path):
    out = tmp_path / 'ev2'
    assert main(['eval', str(synth_dir), '--method', 'bending', '--limit', '2', '--out',
                 str(out), '--quiet']) == 0
    js = json.loads((out / 'eval.json').read_text())
    assert len(js['frames']) == 2 and js['methods'] == ['bending']
    assert main(['eval', str(tmp_path / 'nowhere'), '--out', str(out), '--quiet']) == 2
    boom = {'boom': lambda image: 1 / 0}
    args = build_parser(only='eval').parse_args(['eval', str(synth_dir), '--out',
                                                 str(tmp_path / 'ev3'), '--quiet'])
    assert eval_cli.run(args, methods=boom) == 1
    js = json.loads((tmp_path / 'ev3' / 'eval.json').read_text())
    assert 'ZeroDivisionError' in js['frames'][0]['errors']['boom']


def test_eval_cli_strict_variant_on_ycor_layout(tmp_path):
    data = tmp_path / 'ycor'
    labels = np.zeros((20, 30), np.uint8)
    labels[10:, 5:25] = 1       # smooth trail
    labels[10:, 25:30] = 3      # rough trail: path, but not in the strict variant
    labels[:4] = 8              # sky
    labels[-2:] = 0             # hood: ignored
    for i in range(3):
        d = data / f'iid{i:06d}'
        d.mkdir(parents=True)
        cv2.imwrite(str(d / 'labels.png'), np.roll(labels, i, axis=1))
        cv2.imwrite(str(d / 'rgb.jpg'), np.full((20, 30, 3), 90, np.uint8))
    smooth_only = {'smooth': lambda image: labels * (labels == 1)}
    out = tmp_path / 'ev'
    args = build_parser(only='eval').parse_args(['eval', str(data), '--out', str(out),
                                                 '--quiet'])
    assert eval_cli.run(args, methods=smooth_only) == 0
    js = json.loads((out / 'eval.json').read_text())
    assert js['class_sets'] == ['path', 'path_strict']
    # frame 0: the method is exactly the strict truth; the normal truth adds rough trail
    f0 = js['frames'][0]['scores']['smooth']
    assert f0['path_strict']['iou'] == pytest.approx(1.0)
    assert f0['path']['iou'] == pytest.approx(160 / 200)  # 8 rows x 20 of 8 rows x 25
    args = build_parser(only='eval').parse_args(['eval', str(data), '--out', str(out),
                                                 '--quiet', '--strict'])
    assert eval_cli.run(args, methods=smooth_only) == 0
    js = json.loads((out / 'eval.json').read_text())
    assert js['class_sets'] == ['path_strict']
    assert '## path, strict variant' in (out / 'eval.md').read_text()


def test_synth_sequence_and_bad_arguments(tmp_path, capsys):
    out = tmp_path / 'seq'
    assert main(['synth', '--out', str(out), '--frames', '6', '--seed', '2', '--sequence',
                 '--width', '160', '--height', '120']) == 0
    manifest = json.loads((out / 'synth.json').read_text())
    assert manifest['mode'] == 'sequence' and len(manifest['frames']) == 6
    names = [json.loads((out / f / 'truth.json').read_text())['name']
             for f in manifest['frames']]
    slopes = [json.loads((out / f / 'truth.json').read_text())['slope_rad']
              for f in manifest['frames']]
    for name, slope in zip(names, slopes, strict=True):
        assert np.sign(slope) == {'up': 1, 'down': -1}.get(name, 0)
    assert 'up' in names and 'down' in names
    assert main(['synth', '--out', str(out), '--frames', '0']) == 2
    assert '--frames' in capsys.readouterr().err


def test_unreadable_frame_is_reported_by_name(synth_dir, tmp_path):
    data = tmp_path / 'copy'
    shutil.copytree(synth_dir, data)
    (data / 'f000002' / 'image.png').write_bytes(b'not a png')
    args = build_parser(only='eval').parse_args(['eval', str(data), '--out',
                                                 str(tmp_path / 'ev'), '--quiet'])
    empty = {'empty': lambda image: np.zeros(image.shape[:2], np.uint8)}
    assert eval_cli.run(args, methods=empty) == 2
    with pytest.raises(ValueError, match='f000002'):
        evaluate(open_dataset(data), empty)
    with pytest.raises(ValueError, match='baseline'):
        evaluate(open_dataset(synth_dir), {'bottom trapezoid': empty['empty']})
