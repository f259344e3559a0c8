"""The path appearance model (core.appearance) and the forest road seeded from geometry."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bendpath_ros.core.appearance import (
    AppearanceConfig,
    StaticRegion,
    excess_green,
    features,
    fit,
    geometric_seed,
)
from bendpath_ros.core.forest import ForestConfig, understand_forest
from bendpath_ros.core.fusion import fuse
from bendpath_ros.core.types import SceneUnderstanding

ROAD_BGR = (95, 120, 150)     # a brown dirt track
VERGE_BGR = (50, 140, 70)     # grass


def _two_colour(bgr_a, bgr_b, noise, seed=0, shape=(60, 80)):
    rng = np.random.default_rng(seed)
    h, w = shape
    img = np.empty((h, w, 3), np.float64)
    img[:, :w // 2] = bgr_a
    img[:, w // 2:] = bgr_b
    img += rng.normal(0.0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _halves(shape=(60, 80)):
    """Return the left half (the seed colour) and a seed box inside it."""
    left = np.zeros(shape, bool)
    left[:, :shape[1] // 2] = True
    seed = np.zeros(shape, bool)
    seed[20:40, 10:30] = True
    return left, seed


def test_separable_colours_accept_the_seed_colour_and_reject_the_other():
    img = _two_colour(ROAD_BGR, VERGE_BGR, noise=4.0)
    left, seed = _halves()
    feat = features(img)
    model = fit(feat, seed)
    ok = model.accepts(feat)
    assert ok[left].mean() > 0.95 and ok[~left].mean() < 0.05
    assert model.separation(model.distance(feat), ~left) > 0.95
    assert model.consistency > 0.9 and model.n_seed == 400


def test_overlapping_colours_are_not_separated_and_say_so():
    # two browns closer than their noise: the model takes most of both halves, and its
    # separation of the other half is low -- the caller's contrast cue, not a silent split
    img = _two_colour((95, 120, 150), (100, 120, 140), noise=12.0)
    left, seed = _halves()
    feat = features(img)
    model = fit(feat, seed)
    ok = model.accepts(feat)
    assert ok[left].mean() > 0.8 and ok[~left].mean() > 0.5
    assert model.separation(model.distance(feat), ~left) < 0.5


def test_single_colour_image_accepts_everything_and_separates_nothing():
    img = np.full((30, 40, 3), ROAD_BGR, np.uint8)
    seed = np.zeros((30, 40), bool)
    seed[10:20, 10:20] = True
    feat = features(img)
    model = fit(feat, seed)
    assert model.accepts(feat).all()
    assert model.separation(model.distance(feat), ~seed) == 0.0
    # no model without chromaticity, without colour channels, or from a tiny seed
    assert fit(features(np.full((30, 40, 3), 90, np.uint8)), seed) is None
    assert features(np.full((30, 40), 90, np.uint8)) is None
    tiny = np.zeros_like(seed)
    tiny[0, :3] = True
    assert fit(feat, tiny) is None


def test_geometric_seed_is_the_core_of_the_polygon_in_the_band_below_the_horizon():
    poly = np.array([[0.0, 100.0], [100.0, 100.0], [50.0, 20.0]])
    s = geometric_seed((100, 100), poly, 20.0, rows=(0.5, 0.75), core=0.5)
    ys, xs = np.nonzero(s)
    assert ys.min() >= 60 and ys.max() < 80
    assert abs(xs.mean() - 50) < 2 and xs.max() - xs.min() < 40
    hood = np.zeros((100, 100), bool)
    hood[70:] = True
    assert not (geometric_seed((100, 100), poly, 20.0, (0.5, 0.75), 0.5, hood) & hood).any()
    assert not geometric_seed((100, 100), np.zeros((0, 2)), 20.0).any()


def test_static_region_finds_a_hood_in_a_moving_stream_and_nothing_when_standing():
    rng = np.random.default_rng(1)
    det = StaticRegion()
    hood = np.full((30, 160, 3), ROAD_BGR, np.uint8)
    for _ in range(12):
        frame = rng.integers(0, 255, (120, 160, 3)).astype(np.uint8)
        frame[90:] = hood
        mask = det.update(frame)
    assert mask.shape == (120, 160)
    assert mask[95:].mean() > 0.9 and mask[:80].mean() < 0.05
    still = StaticRegion()
    frame = rng.integers(0, 255, (120, 160, 3)).astype(np.uint8)
    for _ in range(12):
        mask = still.update(frame)
    assert not mask.any()


# -- constructed scenes: a flat ground with a straight road, any camera height and roll ----

def render_road(height_m=1.5, roll_deg=0.0, pitch_deg=8.0, road_half_m=1.5, road=True,
                shape=(240, 320), focal=300.0, seed=0):
    """Render a camera over flat ground: a road (|X| < road_half_m) between grass verges.

    Returns ``(BGR image, true road mask)``.
    """
    rng = np.random.default_rng(seed)
    h, w = shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    x, y = (u - w / 2) / focal, (v - h / 2) / focal
    r, p = np.radians(roll_deg), np.radians(pitch_deg)
    # camera ray (x right, y down, z forward) rolled about z, pitched down about x
    xr = np.cos(r) * x - np.sin(r) * y
    yr = np.sin(r) * x + np.cos(r) * y
    yd = np.cos(p) * yr + np.sin(p) * 1.0
    zd = -np.sin(p) * yr + np.cos(p) * 1.0
    ground = yd > 1e-3
    t = np.where(ground, height_m / np.maximum(yd, 1e-3), 1e6)
    gx, gz = xr * t, zd * t
    is_road = ground & (np.abs(gx) < road_half_m) & (gz < 80.0) & road
    img = np.empty((h, w, 3), np.float64)
    img[:] = (60, 110, 60)                                   # dark tree line / canopy
    img[ground] = VERGE_BGR
    img[is_road] = ROAD_BGR
    # texture: brightness noise (grain, and blotches of shade under trees) that leaves
    # chromaticity alone
    blotches = cv2.resize(rng.normal(0.0, 0.25, (6, 8)), (w, h), interpolation=cv2.INTER_CUBIC)
    shade = 1.0 + rng.normal(0.0, 0.08, (h, w)) + blotches
    img = img * shade[..., None] + rng.normal(0.0, 3.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8), is_road


def _iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


@pytest.mark.parametrize('height_m', [0.5, 1.5, 4.0])
@pytest.mark.parametrize('roll_deg', [-8.0, 0.0, 8.0])
def test_a_road_between_verges_is_found_at_any_camera_height_and_roll(height_m, roll_deg):
    img, truth = render_road(height_m=height_m, roll_deg=roll_deg, road_half_m=0.4 * height_m
                             + 0.6)
    res = understand_forest(img)
    path = np.isin(res.mask, (1, 2))
    assert _iou(path, truth) > 0.8, (height_m, roll_deg, _iou(path, truth))
    assert not res.details['no_path'] and res.confidence > 0.3


def test_a_scene_without_a_road_gives_the_no_path_answer():
    img, truth = render_road(road=False)
    assert not truth.any()
    assert not understand_forest(img).details['no_path']      # off by default
    res = understand_forest(img, ForestConfig(no_path=True))
    assert res.details['no_path'] and res.confidence == 0.0
    assert not np.isin(res.mask, (1, 2)).any()
    fused = fuse(res, SceneUnderstanding('bending', res.image_shape,
                                         np.ones(res.image_shape, np.uint8), confidence=0.9))
    assert fused.details['no_path'] and not np.isin(fused.mask, (1, 2)).any()
    assert fused.confidence == 0.0
    # the road is green-free, its verges are green: the cue the decision rests on
    assert excess_green(np.array([[ROAD_BGR]], np.uint8))[0, 0] < 0.0


def test_a_static_hood_in_a_stream_is_not_taken_as_road():
    det = StaticRegion()
    hood_rows = slice(200, 240)
    for i in range(12):
        img, truth = render_road(seed=i, height_m=1.5 + 0.02 * i)
        img[hood_rows] = ROAD_BGR                          # a road-coloured bonnet
        static = det.update(img)
    assert static[hood_rows].mean() > 0.9 and static[:180].mean() < 0.05
    without = understand_forest(img)
    res = understand_forest(img, exclude=static)
    path = np.isin(res.mask, (1, 2))
    assert np.isin(without.mask[hood_rows], (1, 2)).mean() > 0.5   # it is road-coloured
    assert not path[hood_rows].any()
    assert _iou(path[:200], truth[:200]) > 0.8


def test_forest_config_rejects_an_unknown_seed_source():
    from bendpath_ros.core.forest.colour import ColourConfig
    with pytest.raises(ValueError, match='seed_source'):
        ColourConfig(seed_source='hood')
    assert ForestConfig().colour.seed_source == 'geometry'


def test_the_model_works_in_lab_too_for_the_other_colour_checks():
    img = _two_colour(ROAD_BGR, (70, 70, 70), noise=3.0)       # brown track, grey gravel
    left, seed = _halves()
    # Lab units are grey levels: the threshold and noise floor of that space (the path
    # outline's seed gate is 16)
    cfg = AppearanceConfig(threshold=16.0, min_sigma=2.0)
    feat = features(img, cfg, space='lab', lightness_weight=0.5)
    assert feat.chroma.shape == (60, 80, 3)
    model = fit(feat, seed, cfg)
    ok = model.accepts(feat)
    assert ok[left].mean() > 0.9 and ok[~left].mean() < 0.05
    with pytest.raises(ValueError):
        features(img, space='hsv')


def test_the_lab_gaussian_measures_distance_in_its_own_deviations():
    """Check the Gaussian's distance on samples of known spread.

    Deviation 6 per channel around a colour, noise floor 4 (grey levels squared): a pixel
    2 * sqrt(36 + 4) away along one channel is at squared distance 4.
    """
    from bendpath_ros.core.appearance import gaussian, mahalanobis_map
    rng = np.random.default_rng(0)
    mean = np.array([120.0, 130.0, 90.0])
    samples = (mean + rng.normal(0.0, 6.0, (20000, 3))).astype(np.float32)
    mu, inv, log_det = gaussian(samples, floor_var=4.0)
    assert np.allclose(mu, mean, atol=0.3)
    assert log_det == pytest.approx(3 * np.log(40.0), abs=0.1)
    step = 2.0 * np.sqrt(40.0)
    pixels = np.array([[mean, mean + [step, 0, 0], mean - [0, 0, step]]], np.float32)
    d2 = mahalanobis_map(pixels, mu, inv)
    assert d2.shape == (1, 3)
    assert d2[0, 0] == pytest.approx(0.0, abs=0.05)
    assert d2[0, 1] == pytest.approx(4.0, rel=0.05) and d2[0, 2] == pytest.approx(4.0, rel=0.05)
