"""The mask-smoothing evaluation: path IoU by hand, and a short drive end to end."""

from __future__ import annotations

import numpy as np

from bendpath_ros.evaluation.mask_smoothing import drive_ious, main, path_iou


def test_path_iou_counts_labels_1_and_2_as_path():
    a = np.zeros((4, 4), np.uint8)
    b = np.zeros((4, 4), np.uint8)
    a[:2] = 1          # 8 path pixels
    b[1:3] = 2         # 8 path pixels, 4 shared
    b[3] = 3           # side: not path
    assert path_iou(a, b) == 4 / 12
    assert path_iou(np.zeros((2, 2)), np.full((2, 2), 4)) == 1.0   # no path on either


def test_a_drive_scores_every_frame_per_time_constant(capsys):
    ious = drive_ious(3, seed=1, method='bending', taus=[0.0, 0.144], rate_hz=10.0)
    assert sorted(ious) == [0.0, 0.144] and all(len(v) == 3 for v in ious.values())
    # the first frame starts the average: both give the frame's own mask
    assert ious[0.0][0] == ious[0.144][0]
    assert all(0.0 < x <= 1.0 for v in ious.values() for x in v)
    assert main(['--frames', '2', '--seeds', '1', '--method', 'bending', '--taus', '0.2']) == 0
    out = capsys.readouterr().out
    assert 'tau 0.2' in out and 'weight of tau 0.2: 0.39' in out
