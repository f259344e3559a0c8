"""The colour road's second seed nearer the camera (issue 19, hood cut): drawn scenes."""

import dataclasses

import cv2
import numpy as np

from bendpath_ros.core.forest import ForestConfig, understand_forest
from bendpath_ros.core.forest.colour import widest_row
from bendpath_ros.core.types import Label

W, H = 320, 240
HORIZON = 0.3                     # the horizon the scene forces (a band of one row)
FAR_BOTTOM = 0.87                 # the far region reaches down to here (fraction of H)
NO_SEGMENTS = np.zeros((0, 4))    # P1 is then the image centre, clamped to the band


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def _noisy(rng, colour, shape) -> np.ndarray:
    return np.clip(rng.normal(0, 6, shape + (3,)) + colour, 0, 255).astype(np.uint8)


def far_region_scene(seed: int = 0, far_bottom: float = FAR_BOTTOM
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Green ground; a blue-grey far region widest at the horizon; a brown near path.

    The far region (a sky gap between trunks, a far field) is an inverted trapezoid from
    the horizon row down to ``far_bottom``; the near path a trapezoid from there to the
    bottom row, widening downwards.  Returns the BGR image and the two regions' masks.
    """
    rng = np.random.default_rng(seed)
    img = _noisy(rng, (40, 140, 60), (H, W))                  # green ground
    y0, y1 = int(HORIZON * H), int(far_bottom * H)
    far = np.zeros((H, W), np.uint8)
    cv2.fillPoly(far, [np.array([[0, y0], [W - 1, y0], [W // 2 + 40, y1],
                                 [W // 2 - 40, y1]], np.int32)], 1)
    near = np.zeros((H, W), np.uint8)
    cv2.fillPoly(near, [np.array([[W // 2 - 40, y1], [W // 2 + 40, y1], [W - 40, H - 1],
                                  [40, H - 1]], np.int32)], 1)
    near[far > 0] = 0
    img[far > 0] = _noisy(rng, (200, 150, 120), (H, W))[far > 0]
    img[near > 0] = _noisy(rng, (60, 100, 150), (H, W))[near > 0]
    return img, far > 0, near > 0


def forced_horizon(config: ForestConfig | None = None) -> ForestConfig:
    cfg = config or ForestConfig()
    return dataclasses.replace(cfg, horizon_band=(HORIZON, HORIZON))


def test_widest_row_of_a_road_widening_towards_the_camera_is_near_the_bottom():
    m = np.zeros((100, 100), bool)
    cv2.fillPoly(m.view(np.uint8), [np.array([[50, 20], [99, 99], [0, 99]], np.int32)], 1)
    assert widest_row(m, 20.0) > 0.9
    # the same region upside down (widest at the horizon): near 0
    assert widest_row(m[::-1], 0.0) < 0.3
    # a band filling the frame's width is widest at its lowest full row
    band = np.zeros((100, 100), bool)
    band[20:60] = True
    assert abs(widest_row(band, 20.0, smooth=1) - (39.5 / 80)) < 1e-9
    assert widest_row(np.zeros((10, 10), bool), 0.0) == 0.0
    # a bottom bound (the top of a hood) ends the visible ground
    assert widest_row(m, 20.0, bottom=60) > 0.9


def test_a_seed_on_the_far_region_is_followed_by_a_seed_on_the_near_path():
    """The first seed band (rows 0.5-1 below the horizon) lies mostly on the far region."""
    img, far, near = far_region_scene()
    off = forced_horizon(ForestConfig(colour=dataclasses.replace(
        ForestConfig().colour, reseed_widest=0.0)))
    first = understand_forest(img, off, segments=NO_SEGMENTS)
    road0 = first.mask == Label.PATH_FLOOR
    # the model of a seed mostly on the far region: the far region (and some of the path)
    assert iou(road0, far) > 0.7 and (road0 & far).sum() > 4 * (road0 & near).sum()
    assert not first.details['reseeded']

    r = understand_forest(img, forced_horizon(), segments=NO_SEGMENTS)
    road = r.mask == Label.PATH_FLOOR
    assert r.details['reseeded']
    assert iou(road, near) > 0.8 and iou(road, far) < 0.05
    assert r.details['widest_row'] > ForestConfig().colour.reseed_widest


def test_a_road_widest_near_the_camera_is_kept_without_a_second_seed():
    rng = np.random.default_rng(1)
    img = _noisy(rng, (40, 140, 60), (H, W))
    road = np.zeros((H, W), np.uint8)
    y0 = int(HORIZON * H)
    cv2.fillPoly(road, [np.array([[W // 2, y0], [W - 20, H - 1], [20, H - 1]], np.int32)], 1)
    img[road > 0] = _noisy(rng, (60, 100, 150), (H, W))[road > 0]
    r = understand_forest(img, forced_horizon(), segments=NO_SEGMENTS)
    assert not r.details['reseeded']
    assert r.details['widest_row'] >= ForestConfig().colour.reseed_widest
    assert iou(r.mask == Label.PATH_FLOOR, road > 0) > 0.8


def test_the_second_seed_keeps_out_of_an_excluded_region():
    """With a static region (a hood) over the bottom rows, neither seed reaches into it."""
    img, far, near = far_region_scene(seed=2, far_bottom=0.82)
    hood = np.zeros((H, W), bool)
    hood[int(0.95 * H):] = True
    img[hood] = (235, 235, 235)
    r = understand_forest(img, forced_horizon(), segments=NO_SEGMENTS, exclude=hood)
    road = r.mask == Label.PATH_FLOOR
    assert not (road & hood).any()
    assert r.details['reseeded'] and iou(road, near & ~hood) > 0.7
