"""Fixed average-mask / trapezoid baselines and the dataset readers."""

import struct
import zlib

import cv2
import numpy as np
import pytest

from bendpath_ros.evaluation.baselines import (
    THRESHOLD_GRID,
    average_mask,
    best_threshold,
    trapezoid_mask,
)
from bendpath_ros.evaluation.datasets import open_dataset, read_label_png
from bendpath_ros.evaluation.metrics import confusion, summarise


def _random_truths(n=7, shape=(12, 16), seed=0):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:shape[0], :shape[1]]
    out = []
    for _ in range(n):
        cx = rng.uniform(4, 12)
        truth = (np.abs(xx - cx) < (yy + 2) * rng.uniform(0.2, 0.6)) & (yy > 3)
        truth ^= rng.random(shape) < 0.05
        ignore = (yy >= shape[0] - 2) & (rng.random(shape) < 0.7)
        out.append((truth, ignore))
    return out


def test_threshold_and_in_sample_iou_match_brute_force():
    truths = _random_truths()
    base = average_mask(truths)
    avg = base.average()
    tau = _brute_best(truths, avg)
    assert base.threshold == pytest.approx(tau)
    s = summarise([confusion(avg >= tau, t, ig) for t, ig in truths])
    assert base.in_sample_iou == pytest.approx(s.dataset_iou)
    fixed = base.mask(truths[0][0].shape)
    s = summarise([confusion(fixed, t, ig) for t, ig in truths])
    assert s.dataset_iou == pytest.approx(base.in_sample_iou)


def _brute_best(truths, avg):
    best = (-1.0, None)
    for tau in THRESHOLD_GRID:
        s = summarise([confusion(avg >= tau, t, ig) for t, ig in truths])
        if s.dataset_iou > best[0] + 1e-12:
            best = (s.dataset_iou, tau)
    return best[1]


def test_leave_one_out_uses_only_the_other_frames():
    truths = _random_truths(n=5, seed=3)
    base = average_mask(truths)
    for i, (t, ig) in enumerate(truths):
        others = [p for j, p in enumerate(truths) if j != i]
        pos = sum((tt & ~ii).astype(float) for tt, ii in others)
        cnt = sum((~ii).astype(float) for _, ii in others)
        avg = np.where(cnt > 0, pos / np.maximum(cnt, 1), 0.0)
        tau = _brute_best(others, avg)
        mask, got_tau = base.leave_one_out(t, ig)
        assert got_tau == pytest.approx(tau)
        np.testing.assert_array_equal(mask, avg >= tau - 1e-12)
        # the same as building the baseline from the other frames alone
        np.testing.assert_array_equal(mask, average_mask(others).mask(t.shape))
    single = average_mask(truths[:1])
    mask, tau = single.leave_one_out(*truths[0])
    assert not mask.any() and tau != tau


def test_best_threshold_prefers_the_majority_pixels():
    # 4 frames: pixel A always path, pixel B path in 1 of 4, pixel C never
    pos = np.array([[4.0, 1.0, 0.0]])
    count = np.array([[4.0, 4.0, 4.0]])
    tau, iou = best_threshold(pos, count)
    assert 0.25 < tau <= 1.0 and iou == pytest.approx(4 / 5)
    with pytest.raises(ValueError):
        average_mask([])


def test_trapezoid_is_fixed_bottom_centre():
    m = trapezoid_mask((100, 200))
    assert not m[:50].any()
    assert m[99, 100] and m[99, 30] and not m[99, 10] and not m[99, 190]
    assert m[55, 100] and not m[55, 60]
    assert m.sum() == trapezoid_mask((100, 200)).sum()


def _palette_png(indices: np.ndarray, palette: np.ndarray) -> bytes:
    def chunk(kind, data):
        return (struct.pack('>I', len(data)) + kind + data
                + struct.pack('>I', zlib.crc32(kind + data) & 0xffffffff))
    h, w = indices.shape
    raw = b''.join(b'\x00' + indices[r].astype(np.uint8).tobytes() for r in range(h))
    return (b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 3, 0, 0, 0))
            + chunk(b'PLTE', palette.astype(np.uint8).tobytes())
            + chunk(b'IDAT', zlib.compress(raw)) + chunk(b'IEND', b''))


YCOR_PALETTE = np.array([[255, 255, 255], [178, 176, 153], [128, 255, 0], [156, 76, 30],
                         [255, 0, 128], [255, 0, 0], [0, 160, 0], [40, 80, 0], [1, 88, 255]])


def test_palette_label_png_reads_back_as_indices(tmp_path):
    idx = np.arange(9 * 4).reshape(4, 9) % 9
    p = tmp_path / 'labels.png'
    p.write_bytes(_palette_png(idx, YCOR_PALETTE))
    # OpenCV alone gives colours, not class ids
    assert cv2.imread(str(p), cv2.IMREAD_UNCHANGED).ndim == 3
    np.testing.assert_array_equal(read_label_png(p), idx)
    grey = tmp_path / 'grey.png'
    cv2.imwrite(str(grey), idx.astype(np.uint8))
    np.testing.assert_array_equal(read_label_png(grey), idx)
    with pytest.raises(ValueError, match='bad.png'):
        read_label_png(tmp_path / 'bad.png')


def test_ycor_layout_path_strict_and_ignore(tmp_path):
    labels = np.array([[0, 1, 3, 2],
                       [8, 1, 1, 3]])
    d = tmp_path / 'iid000001'
    d.mkdir()
    (d / 'labels.png').write_bytes(_palette_png(labels, YCOR_PALETTE))
    cv2.imwrite(str(d / 'rgb.jpg'), np.zeros((2, 4, 3), np.uint8))
    ds = open_dataset(tmp_path)
    assert ds.layout == 'ycor' and ds.has_strict and not ds.has_side
    t = ds.frames[0].load_truth()
    np.testing.assert_array_equal(t.path, np.isin(labels, [1, 3]))
    np.testing.assert_array_equal(t.path_strict, labels == 1)
    np.testing.assert_array_equal(t.ignore, labels == 0)
    assert ds.frames[0].load_image().shape == (2, 4, 3)
    with pytest.raises(ValueError, match='no frames'):
        open_dataset(tmp_path / 'iid000001')
    with pytest.raises(ValueError, match='not a directory'):
        open_dataset(tmp_path / 'missing')


def test_trail_mask_layout(tmp_path):
    for i, col in enumerate((2, 5)):
        d = tmp_path / f'x{i}'
        d.mkdir()
        m = np.zeros((6, 8), np.uint8)
        m[3:, col:col + 3] = 255
        cv2.imwrite(str(d / 'trail_mask.png'), m)
        cv2.imwrite(str(d / 'rgb.jpg'), np.zeros((6, 8, 3), np.uint8))
    ds = open_dataset(tmp_path, limit=2)
    assert ds.layout == 'trail_mask' and not ds.has_strict and len(ds.frames) == 2
    t = ds.frames[1].load_truth()
    assert t.ignore is None and t.path.sum() == 9 and t.path[3:, 5:8].all()
    with pytest.raises(ValueError, match='limit'):
        open_dataset(tmp_path, limit=0)
