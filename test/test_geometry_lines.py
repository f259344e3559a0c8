"""Tests of line-segment detection and segment geometry (Eq. 1, 4-8, 13)."""

import math
import threading

import cv2
import numpy as np
import pytest

from bendpath_ros.core import lines as lines_mod
from bendpath_ros.core.lines import (
    LineConfig,
    detect_segments,
    intersect_lines,
    projection_angle,
    segment_directions,
    segment_lengths,
    segment_midpoints,
    segments_to_lines,
)


def _square_image(size=400, lo=40, hi=200):
    img = np.full((size, size), lo, np.uint8)
    img[100:300, 100:300] = hi
    return img


def _near_square_edge(seg, tol=2.0):
    """Every endpoint lies within tol of an edge line of the square [100, 300)."""
    pts = seg.reshape(-1, 2)
    d = np.minimum(np.minimum(np.abs(pts[:, 0] - 99.5), np.abs(pts[:, 0] - 299.5)),
                   np.minimum(np.abs(pts[:, 1] - 99.5), np.abs(pts[:, 1] - 299.5)))
    return np.all(d < tol)


@pytest.mark.parametrize('max_side', [400, 100])
def test_square_edges_in_full_resolution(max_side):
    seg = detect_segments(_square_image(), LineConfig(max_side=max_side, min_length=20))
    assert seg.ndim == 2 and seg.shape[1] == 4 and seg.dtype == np.float64
    assert 4 <= len(seg) <= 8
    assert _near_square_edge(seg, tol=1.5 if max_side == 400 else 3.0)
    # sorted by decreasing length
    assert np.all(np.diff(segment_lengths(seg)) <= 1e-9)
    # the four sides are there: total length close to the perimeter (LSD sees each once)
    assert abs(segment_lengths(seg).sum() - 800) < 80


@pytest.mark.parametrize('raw', [None, np.zeros((0, 4), np.float32),
                                 np.zeros((0, 1, 4), np.float32)])
def test_normalise_empty_outputs(raw):
    assert lines_mod._as_segments(raw).shape == (0, 4)


def test_normalise_4x_and_5x_shapes():
    a = np.arange(8, dtype=np.float32).reshape(2, 1, 4)
    b = a.reshape(2, 4)
    np.testing.assert_array_equal(lines_mod._as_segments(a), lines_mod._as_segments(b))
    assert lines_mod._as_segments(a).dtype == np.float64


@pytest.mark.parametrize('image', [
    np.zeros((0, 0), np.uint8), np.zeros((0, 7, 3), np.uint8), np.zeros((1, 1), np.uint8),
    np.zeros((3, 500), np.uint8), np.full((64, 64), 255, np.uint8),
    np.full((64, 64, 3), 7, np.uint16), np.zeros((10, 10, 1), np.uint8),
    np.zeros((10, 10, 4), np.uint8), np.ones((20, 20), bool),
    np.full((30, 30), np.nan, np.float32),
])
def test_degenerate_images_give_no_segments(image):
    seg = detect_segments(image)
    assert seg.shape == (0, 4)


def test_noise_colour_16bit_and_large_images():
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    seg = detect_segments(noise)
    assert seg.shape[1] == 4 and np.all(np.isfinite(seg))
    sq16 = _square_image().astype(np.uint16) * 257
    seg16 = detect_segments(sq16, LineConfig(min_length=20))
    seg8 = detect_segments(_square_image(), LineConfig(min_length=20))
    assert len(seg16) == len(seg8) and _near_square_edge(seg16)
    big = cv2.resize(_square_image(), (6000, 6000), interpolation=cv2.INTER_NEAREST)
    segb = detect_segments(big, LineConfig(min_length=200))
    assert len(segb) >= 4 and np.all(segb <= 6000)
    # the square edges scale with the image (x15)
    pts = segb.reshape(-1, 2)
    d = np.minimum(np.abs(pts - 1500), np.abs(pts - 4500)).min(axis=1)
    assert np.all(d < 30)


@pytest.mark.parametrize('shape', [(5, 5, 2), (2, 3, 4, 5), (7,)])
def test_bad_shapes_raise_value_error(shape):
    with pytest.raises(ValueError):
        detect_segments(np.zeros(shape, np.uint8))


def test_lambda_l_keeps_longest_fraction_and_cap():
    rng = np.random.default_rng(1)
    seg = rng.uniform(0, 500, (101, 4))
    length = segment_lengths(seg)
    kept = lines_mod.filter_segments(seg, LineConfig(lambda_l=0.5, min_length=0))
    assert len(kept) == 51
    assert segment_lengths(kept).min() >= np.sort(length)[-51] - 1e-9
    assert len(lines_mod.filter_segments(seg, LineConfig(lambda_l=0.0, min_length=0))) == 0
    assert len(lines_mod.filter_segments(seg, LineConfig(lambda_l=1.0, min_length=0))) == 101
    assert len(lines_mod.filter_segments(seg, LineConfig(max_segments=7, min_length=0))) == 7
    assert detect_segments(_square_image(), LineConfig(lambda_l=0.0)).shape == (0, 4)
    for bad in ({'lambda_l': 1.5}, {'lsd_quant': 0.0}, {'max_side': 8}, {'refine_samples': 2},
                {'lsd_scale': 0.0}, {'max_segments': -1}):
        with pytest.raises(ValueError):
            LineConfig(**bad)


def test_segment_geometry():
    seg = np.array([[0, 0, 3, 4], [10, 10, 10, 2]], float)
    np.testing.assert_allclose(segment_midpoints(seg), [[1.5, 2], [10, 6]])
    np.testing.assert_allclose(segment_lengths(seg), [5, 8])
    np.testing.assert_allclose(segment_directions(seg), [[0.6, 0.8], [0, -1]])
    ln = segments_to_lines(seg)
    np.testing.assert_allclose(np.hypot(ln[:, 0], ln[:, 1]), 1)
    # endpoints lie on their lines; the point (13, 0) is 3 px from the vertical line x = 10
    ends = np.c_[seg[:, :2], np.ones(2)]
    np.testing.assert_allclose(np.sum(ln * ends, axis=1), 0, atol=1e-12)
    assert abs(abs(ln[1] @ [13, 0, 1]) - 3.0) < 1e-12


def test_intersection_gamma_eq13():
    a = segments_to_lines(np.array([[0, 0, 10, 10.]]))   # y = x
    b = segments_to_lines(np.array([[0, 8, 8, 0.]]))     # x + y = 8
    np.testing.assert_allclose(intersect_lines(a, b), [[4, 4, 1]])
    c = segments_to_lines(np.array([[0, 1, 10, 11.]]))   # parallel to a
    p = intersect_lines(a, c)[0]
    assert p[2] == 0 and abs(abs(p[0]) - math.sqrt(0.5)) < 1e-12 and p[0] * p[1] > 0
    np.testing.assert_allclose(intersect_lines(a, a), [[0, 0, 0]], atol=1e-12)
    # x = 3 and y = -2: asymmetric so that a swapped index would show
    v = segments_to_lines(np.array([[3, 0, 3, 5.]]))
    hz = segments_to_lines(np.array([[0, -2, 5, -2.]]))
    np.testing.assert_allclose(intersect_lines(v, hz), [[3, -2, 1]])


def test_projection_angle_quadrants_eq4_8():
    c = np.array([[100.0, 100.0]])
    # y down: below-right -> positive, above-right -> negative, literal atan
    assert projection_angle(np.array([[110, 110.]]), c)[0] == pytest.approx(math.pi / 4)
    assert projection_angle(np.array([[110, 90.]]), c)[0] == pytest.approx(-math.pi / 4)
    assert projection_angle(np.array([[90, 90.]]), c)[0] == pytest.approx(math.pi / 4)
    assert projection_angle(np.array([[90, 110.]]), c)[0] == pytest.approx(-math.pi / 4)
    assert projection_angle(np.array([[130, 110.]]), c)[0] == pytest.approx(math.atan(1 / 3))
    assert projection_angle(np.array([[100, 50.]]), c)[0] == pytest.approx(-math.pi / 2)
    assert projection_angle(np.array([[100, 150.]]), c)[0] == pytest.approx(math.pi / 2)
    # homogeneous: finite (any scale) and at infinity
    assert projection_angle(np.array([[-240, -190, -2.]]), c)[0] == pytest.approx(
        math.atan(-0.25))
    assert projection_angle(np.array([[2, 1, 0.]]), c)[0] == pytest.approx(math.atan(0.5))
    assert projection_angle(np.array([[0, -1, 0.]]), c)[0] == pytest.approx(math.pi / 2)
    # vectorised with broadcasting
    out = projection_angle(np.array([[110, 110.], [110, 90.]]), c)
    np.testing.assert_allclose(out, [math.pi / 4, -math.pi / 4])


def test_refine_segments_recovers_subpixel_edge():
    # a dark/bright edge along y = 100.3 + 0.2 (x - 50) (pixel-centre coordinates), each
    # pixel shaded by the signed distance of its centre to the line (1-pixel ramp)
    yy, xx = np.mgrid[0:300, 0:400].astype(float)
    sd = (yy - (100.3 + 0.2 * (xx - 50))) / math.hypot(1, 0.2)
    img = (60 + 140 * np.clip(0.5 + sd, 0, 1)).round().astype(np.uint8)
    # a detection off by 1.2 px and rotated by about 0.6 degrees
    x1, x2 = 60.0, 340.0
    seg = np.array([[x1, 100.3 + 0.2 * (x1 - 50) + 1.2, x2, 100.3 + 0.2 * (x2 - 50) - 0.6]])
    out = lines_mod.refine_segments(img, seg, LineConfig(), window=3)

    def dist(p):  # distance of points to the true edge line (pixel-centre coordinates)
        return np.abs(0.2 * (p[:, 0] - 50) + 100.3 - p[:, 1]) / math.hypot(1, 0.2)

    assert np.all(dist(out.reshape(-1, 2)) < 0.15)
    assert np.all(dist(seg.reshape(-1, 2)) > 0.3)
    # a refinement that would jump further than the window is rejected
    far = seg + np.array([0, 8.0, 0, 8.0])
    np.testing.assert_array_equal(lines_mod.refine_segments(img, far, LineConfig(), 2), far)


class _FakeFLD:
    """Stands in for cv2.ximgproc's Fast Line Detector: OpenCV 4.x (N, 1, 4) output."""

    def detect(self, img):
        return np.array([[[10, 10, 60, 10]], [[10, 10, 10, 50]]], np.float32)


def test_detector_fallback_and_clear_error(monkeypatch):
    monkeypatch.setattr(lines_mod, '_LOCAL', threading.local())
    monkeypatch.delattr(cv2, 'createLineSegmentDetector', raising=False)
    monkeypatch.delattr(cv2, 'ximgproc', raising=False)
    with pytest.raises(RuntimeError, match='no line segment detector'):
        detect_segments(_square_image())
    fake = type('ximgproc', (), {'createFastLineDetector': staticmethod(_FakeFLD)})
    monkeypatch.setattr(cv2, 'ximgproc', fake, raising=False)
    seg = detect_segments(np.zeros((64, 64), np.uint8), LineConfig(refine_segments=0))
    np.testing.assert_allclose(seg, [[10, 10, 60, 10], [10, 10, 10, 50]])
