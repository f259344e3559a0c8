"""Replay report: clear-frame rule, statistics, the slope plot and contact sheet, restamping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bendpath_ros.bags.reader import cdr_header_stamp_ns
from bendpath_ros.replay.live import restamp
from bendpath_ros.replay.report import (
    MOTION_COLOURS,
    FrameRecord,
    contact_sheet,
    format_summary,
    mark_clear,
    slope_plot,
    summarize,
)

T0 = 1_700_000_000 * 10**9


def drive(slopes, motions, rate_hz=10.0):
    return [FrameRecord(i, T0 + round(i * 1e9 / rate_hz), s, m, 'seg')
            for i, (s, m) in enumerate(zip(slopes, motions, strict=True))]


def test_clear_frames_skip_transitions_and_small_slopes():
    slopes = [0.0] * 5 + [0.14] * 6 + [0.05] * 6
    motions = ['maintain'] * 5 + ['accelerate'] * 12
    records = drive(slopes, motions)
    mark_clear(records, clear_rad=0.07, settle_s=0.3)
    clear = [r.index for r in records if r.clear]
    # 0.3 s after the start / after the change to accelerate; 0.05 rad is not clear
    assert clear == [3, 4, 8, 9, 10]


def test_summary_counts_confusion_and_latency():
    records = drive([0.0, 0.14, -0.14, 0.0], ['maintain', 'accelerate', 'brake', 'maintain'])
    chosen = ['maintain', 'brake', 'brake', None]
    for record, motion, latency in zip(records, chosen, (10.0, 20.0, 30.0, math.nan),
                                       strict=True):
        record.processed = motion is not None
        record.motion = motion
        record.latency_ms = latency
        record.clear = True
        record.slope = record.true_slope + 0.01 if record.processed else math.nan
    summary = summarize(records, published=5)
    assert (summary.frames_in, summary.processed, summary.dropped) == (5, 3, 2)
    assert summary.latency_median == 20.0
    assert summary.latency_p95 == pytest.approx(29.0)
    assert summary.confusion[('accelerate', 'brake')] == 1
    assert summary.confusion[('maintain', 'maintain')] == 1
    assert (summary.clear_frames, summary.clear_agree) == (3, 2)
    assert summary.slope_mae_deg == pytest.approx(math.degrees(0.01))


def test_slope_plot_draws_bands_truth_and_strips():
    slopes = [0.0] * 10 + [0.14] * 10
    records = drive(slopes, ['maintain'] * 10 + ['accelerate'] * 10)
    for r in records:
        r.processed, r.motion, r.slope = True, r.true_motion, r.true_slope
    image = slope_plot(records, 0.035, 0.0175, width=1000, height=500)
    assert image.shape == (500, 1000, 3)
    # left, right, top, strip = 70, 20, 52, 22 -> plot area 52 .. 500 - 104
    top, plot_h = 52, 500 - 52 - 104
    g_max = math.radians(math.ceil(math.degrees(0.14 * 1.15)))

    def row(g):
        return int(round(top + (g_max - g) / (2 * g_max) * plot_h))
    x_flat, x_up = 100, 900
    # the accelerate band above +enter is green, the brake band below -enter is red
    assert tuple(image[row(0.1), x_flat]) == (225, 245, 220)
    assert tuple(image[row(-0.1), x_flat]) == (225, 225, 250)
    # the true slope is drawn at 0 on the left and at +0.14 rad on the right
    assert image[row(0.0) - 1:row(0.0) + 2, x_flat].min() < 120
    assert image[row(0.14) - 1:row(0.14) + 2, x_up].min() < 120
    # the truth strip: maintain colour left, accelerate colour right
    strip_y = top + plot_h + 8 + 11
    assert tuple(image[strip_y, x_flat]) == MOTION_COLOURS['maintain']
    assert tuple(image[strip_y, x_up]) == MOTION_COLOURS['accelerate']


def test_contact_sheet_layout():
    tiles = [(np.full((48, 64, 3), 40 * k, np.uint8), [f'frame {k}', 'x']) for k in range(5)]
    sheet = contact_sheet(tiles, columns=3, tile_width=128)
    caption = 18 * 2 + 6
    assert sheet.shape == (2 * (96 + caption), 3 * 128, 3)
    assert tuple(sheet[50, 128 + 60]) == (40, 40, 40)      # tile 1, row 0 column 1
    assert tuple(sheet[96 + caption + 50, 60]) == (120, 120, 120)  # tile 3, row 1
    with pytest.raises(ValueError):
        contact_sheet([])


@pytest.mark.parametrize('encapsulation', [b'\x00\x01\x00\x00', b'\x00\x00\x00\x00'])
def test_restamp_rewrites_only_the_header_stamp(encapsulation):
    order = 'little' if encapsulation[1] else 'big'
    raw = encapsulation + (12).to_bytes(4, order) + (34).to_bytes(4, order) + b'rest'
    assert cdr_header_stamp_ns(raw) == 12 * 10**9 + 34
    new = restamp(raw, 1_797_000_000_123_456_789)
    assert cdr_header_stamp_ns(new) == 1_797_000_000_123_456_789
    assert new[:4] == raw[:4] and new[12:] == raw[12:] and len(new) == len(raw)


def test_summary_text_uses_the_node_counters():
    records = drive([0.0] * 4, ['maintain'] * 4)
    for record in records[:3]:
        record.processed, record.motion, record.latency_ms = True, 'maintain', 5.0
    summary = summarize(records, published=5)
    counters = {'frames_received': 4, 'frames_processed': 4, 'frames_dropped': 0,
                'frames_malformed': 0}
    text = format_summary(summary, 'run', counters)
    assert 'frames in 5, processed 4, dropped 1 (stale, skipped by perceive: 0; lost ' \
        'before perceive: 1; malformed: 0)' in text
    assert 'outputs recorded for 3 of the 4 processed frames' in text
    assert 'median 5.0 ms' in text
    plain = format_summary(summary, 'run')
    assert 'frames in 5, processed 3, dropped 2' in plain
