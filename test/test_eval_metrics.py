"""Confusion counts, the papers' scores and their aggregation on hand-made masks."""

import math

import numpy as np
import pytest

from bendpath_ros.evaluation.metrics import Confusion, confusion, label_confusion, summarise


def test_confusion_counts_on_a_hand_made_mask():
    truth = np.array([[1, 1, 1, 0],
                      [1, 1, 0, 0],
                      [0, 0, 0, 0]], bool)
    pred = np.array([[1, 1, 0, 0],
                     [0, 1, 1, 1],
                     [0, 0, 0, 0]], bool)
    c = confusion(pred, truth)
    assert (c.tp, c.fp, c.fn, c.tn) == (3, 2, 2, 5)
    assert c.iou == pytest.approx(3 / 7)
    assert c.error == pytest.approx(4 / 7)
    assert c.error == pytest.approx(1 - c.iou)
    assert c.f1 == pytest.approx(6 / 10)
    assert c.precision == pytest.approx(3 / 5) and c.recall == pytest.approx(3 / 5)


def test_ignored_pixels_are_not_counted():
    truth = np.array([[1, 1, 0, 0]], bool)
    ignore = np.array([[0, 1, 1, 0]], bool)
    for pred in (np.array([[1, 0, 0, 0]], bool), np.array([[1, 1, 1, 0]], bool)):
        # whatever is predicted on ignored pixels, the counts are the same
        c = confusion(pred, truth, ignore)
        assert (c.tp, c.fp, c.fn, c.tn) == (1, 0, 0, 1)
    c = confusion(np.zeros((1, 4), bool), truth, ignore)
    assert (c.tp, c.fp, c.fn, c.tn) == (0, 0, 1, 1)


def test_label_confusion_uses_class_sets_and_ignore_labels():
    truth = np.array([[0, 1, 3, 2, 5]])
    pred = np.array([[1, 2, 1, 0, 1]])
    # ycor style: path = truth {1, 3}, label 0 ignored; prediction path = {1, 2}
    c = label_confusion(np.isin(pred, [1, 2]) * 1, np.isin(truth, [1, 3]) * 1, [1],
                        ignore_ids=())
    assert (c.tp, c.fp, c.fn) == (2, 2, 0)  # pixels 1, 2 tp; 0 and 4 fp
    c = label_confusion(pred, truth, [1, 2], ignore_ids=[0])
    # pixel 0 ignored; pixel 1 tp (1 vs 2 both in set); pixel 2 fp; pixel 3 fn; pixel 4 fp
    assert (c.tp, c.fp, c.fn, c.tn) == (1, 2, 1, 0)


def test_shape_mismatch_is_a_value_error():
    with pytest.raises(ValueError, match='shape'):
        confusion(np.zeros((2, 3), bool), np.zeros((3, 2), bool))
    with pytest.raises(ValueError, match='ignore'):
        confusion(np.zeros((2, 3), bool), np.zeros((2, 3), bool), np.zeros((3, 3), bool))


def test_dataset_level_and_per_image_mean_differ_as_defined():
    frames = [Confusion(tp=90, fp=10, fn=0), Confusion(tp=1, fp=0, fn=9),
              Confusion(tp=0, fp=0, fn=0, tn=100)]
    s = summarise(frames)
    assert s.n_frames == 3 and s.n_undefined == 1
    assert s.total == Confusion(tp=91, fp=10, fn=9, tn=100)
    assert s.dataset_iou == pytest.approx(91 / 110)
    assert s.dataset_error == pytest.approx(19 / 110)
    assert s.mean_iou == pytest.approx((0.9 + 0.1) / 2)  # the empty frame is left out
    assert s.mean_error == pytest.approx(0.5)
    assert s.mean_f1 == pytest.approx((180 / 190 + 2 / 11) / 2)
    assert s.median_iou == pytest.approx(0.5)
    empty = summarise([Confusion(tn=5)])
    assert math.isnan(empty.mean_iou) and math.isnan(empty.dataset_iou)
    assert empty.as_dict()['mean_iou'] is None
