"""The mask-robustness evaluation (splits, camera variations, no-path) on a tiny data set."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from bendpath_ros.evaluation.mask_robustness import (
    BASELINE,
    VARIANTS,
    camera_variant,
    evaluate_masks,
    fixed_split,
    main,
    no_path_rows,
    open_frames,
    random_split,
    sequences_of,
    split_rows,
    summary_tables,
    variant_rows,
)

IDS = ('a000', 'a002', 'a004', 'a030', 'a032', 'a060', 'a062')
NO_ROAD = ('a032',)


def _frame(road: bool, seed: int, shape=(120, 200)):
    """Draw a brown road narrowing to the horizon between green verges (or only verges)."""
    rng = np.random.default_rng(seed)
    h, w = shape
    img = np.zeros((h, w, 3), np.float64)
    img[:h // 3] = (200, 170, 150)                       # sky
    img[h // 3:] = (50, 140, 70)                         # grass
    truth = np.zeros((h, w), np.uint8)
    if road:
        poly = np.array([[w * 0.15, h], [w * 0.85, h], [w * 0.52, h // 3], [w * 0.48, h // 3]])
        cv2.fillPoly(truth, [poly.astype(np.int32)], 1)
        img[truth > 0] = (95, 120, 150)
    img *= (1.0 + rng.normal(0.0, 0.05, (h, w)))[..., None]
    return np.clip(img, 0, 255).astype(np.uint8), truth


@pytest.fixture(scope='module')
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp('tiny')
    for k, i in enumerate(IDS):
        img, truth = _frame(i not in NO_ROAD, k)
        cv2.imwrite(str(root / f'{i}.png'), img)
        cv2.imwrite(str(root / f'{i}_mask.png'), truth)
    return root


def test_sequences_are_runs_of_ids_and_the_fixed_split_holds_out_every_third():
    seq = sequences_of(list(IDS))
    assert seq.tolist() == [0, 0, 0, 1, 1, 2, 2]
    assert fixed_split(seq).tolist() == [True] * 3 + [False] * 4
    assert sequences_of(['x', 'a001', 'a002']).tolist() == [1, 0, 0]   # no number: last, alone
    a = random_split(7)
    assert a.sum() == 3 and (random_split(7) == a).all()


@pytest.mark.parametrize('name', VARIANTS)
def test_camera_variations_move_image_and_labels_alike(name):
    h, w = 60, 160
    image_fn, label_fn = camera_variant(name, (h, w))
    img = np.zeros((h, w, 3), np.uint8)
    img[40:, 70:90] = 255
    lab = np.zeros((h, w), bool)
    lab[40:, 70:90] = True
    vi, vl = image_fn(img), label_fn(lab)
    assert vi.shape[:2] == vl.shape
    if name == 'dark':                       # the light changes, not the geometry
        assert (vl == lab).all() and vi.max() < 128
        assert vi[..., 0][lab].mean() > vi[..., 0][~lab].mean() + 60
        return
    # the label follows the image (nearest vs interpolated: the same pixels up to edges)
    agree = (vi[..., 0] > 127) == (vl > 0)
    assert agree.mean() > 0.97
    inside = label_fn(np.ones((h, w), np.uint8))
    expect = {'crop 4:3': (60, 80), 'resize 640x480': (480, 640),
              'resize 1280x720': (720, 1280), 'hood cut 15%': (51, 160),
              'soft 2x': (120, 320)}
    if name in expect:
        assert vl.shape == expect[name] and inside.all()
    else:                                     # a roll keeps the size, corners come from outside
        assert vl.shape == (h, w) and not inside[0, 0] and inside[h // 2, w // 2]
    with pytest.raises(ValueError):
        camera_variant('fisheye', (h, w))


def test_every_measurement_on_a_tiny_data_set(tiny):
    frames = open_frames(tiny)
    assert [f.id for f in frames] == list(IDS)
    data = evaluate_masks(frames, ['forest'], ('crop 4:3', 'roll +5'))
    assert len(data['records']) == len(IDS)
    splits = split_rows(data)
    assert set(splits) == {'all', 'development seq.', 'held-out seq.', 'random half A',
                           'random half B'}
    assert splits['held-out seq.']['forest']['n'] == 3
    assert splits['all']['forest']['path'] > splits['all'][BASELINE]['path'] - 0.5
    for v, rows in variant_rows(data).items():
        changed, unmodified = rows['forest']['path']
        assert 0.0 <= changed <= 1.0 and 0.0 <= unmodified <= 1.0, v
    np_rows = no_path_rows(data)['forest']
    assert np_rows['tp'] + np_rows['fn'] == len(NO_ROAD)
    assert np_rows['fp'] + np_rows['tn'] == len(IDS) - len(NO_ROAD)
    text = summary_tables(data)
    assert '| held-out seq. | 3 |' in text and '| roll +5 |' in text
    assert BASELINE in text and 'no-path' in text


def test_the_command_line_writes_the_records(tiny, tmp_path, capsys):
    out = tmp_path / 'r.json'
    assert main([str(tiny), '--method', 'forest', '--variants', 'hood cut 15%',
                 '--frames', 'held-out', '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    assert '## (a) splits' in printed and '| hood cut 15% |' in printed
    data = json.loads(out.read_text())
    assert [r['id'] for r in data['records']] == list(IDS[:3])
    assert main([str(tmp_path / 'missing')]) == 2
    # the methods run with a pipeline file's configuration when one is named
    cfg = tmp_path / 'p.yaml'
    cfg.write_text('forest:\n  use_colour: false\n')
    out2 = tmp_path / 'r2.json'
    assert main([str(tiny), '--method', 'forest', '--variants', 'none', '--frames',
                 'held-out', '--pipeline-config', str(cfg), '--json', str(out2)]) == 0
    capsys.readouterr()
    colour_off = json.loads(out2.read_text())['records']
    assert [r['orig']['forest'] for r in colour_off] != [r['orig']['forest']
                                                       for r in data['records']]
    # a misspelt variation is named on stderr with the known ones, not a traceback
    assert main([str(tiny), '--variants', 'hood_cut']) == 2
    assert "'hood_cut'" in capsys.readouterr().err


def test_help_prints(capsys):
    """--help formats every option's help (a bare % in one made argparse raise)."""
    from bendpath_ros.evaluation.mask_robustness import main as robustness_main

    with pytest.raises(SystemExit) as stop:
        robustness_main(['--help'])
    assert stop.value.code == 0
    assert 'hood cut 15%' in capsys.readouterr().out


def test_stream_mode_keeps_a_static_bonnet_out_of_the_path(tmp_path):
    """One sequence whose road moves sideways under a road-coloured static bonnet."""
    w = 200
    for k in range(20):
        img, truth = _frame(True, k)
        shift = int(round(12 * np.sin(k)))              # the scene moves, the bonnet stays
        img, truth = np.roll(img, shift, axis=1), np.roll(truth, shift, axis=1)
        img[100:] = (95, 120, 150)                       # the road's colour
        truth[100:] = 0
        cv2.imwrite(str(tmp_path / f'b{2 * k:03d}.png'), img)
        cv2.imwrite(str(tmp_path / f'b{2 * k:03d}_mask.png'), truth)
    frames = open_frames(tmp_path)
    single = evaluate_masks(frames, ['forest'], variants=())
    stream = evaluate_masks(frames, ['forest'], variants=(), stream=True)
    assert not any(r['static'] for r in single['records'])
    late = [r for r in stream['records'] if r['index'] >= 14]   # min_frames moving frames
    assert all(r['static'] > 0.1 for r in late)
    fp = {name: sum(r['orig']['forest']['path'][1] for r in d['records'] if r['index'] >= 14)
          for name, d in (('single', single), ('stream', stream))}
    assert fp['single'] > 6 * 20 * w * 0.5               # the bonnet taken as road ...
    assert fp['stream'] < fp['single'] / 4               # ... and kept out in a stream
