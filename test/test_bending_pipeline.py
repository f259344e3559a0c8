"""The bending pipeline end to end: generated scenes, hostile inputs, the segment CLI."""

import json
from dataclasses import replace

import cv2
import numpy as np
import pytest

from bendpath_ros.cli.main import main as cli_main
from bendpath_ros.core.pipeline import METHODS, PipelineConfig, understand
from bendpath_ros.core.render import overlay, reconstruction_view
from bendpath_ros.core.synthetic import SceneSpec, render_scene
from bendpath_ros.core.types import Label

SEEDS = (0, 1, 2, 3)
SLOPES_DEG = (-10.0, 0.0, 10.0)


@pytest.fixture(scope='module')
def scenes():
    return {(seed, sd): render_scene(SceneSpec(slope_rad=float(np.deg2rad(sd)), seed=seed,
                                               slope_start_m=6.0))
            for seed in SEEDS for sd in SLOPES_DEG}


@pytest.fixture(scope='module')
def results(scenes):
    return {k: understand(sc.image, 'bending') for k, sc in scenes.items()}


def test_slope_sign_and_motion_on_up_down_flat_scenes(scenes, results):
    # Stated bound: no seed of any class (up / flat / down) gets a wrong Table 3 motion
    # (an abstention, "no slope" with a low confidence, is allowed), at most one per class
    # abstains, the outline's profile (core.path_outline) decides, and the magnitude is
    # within 4 deg (median within 1.5 deg).
    expected = {-10.0: 'brake', 0.0: 'maintain', 10.0: 'accelerate'}
    for sd in SLOPES_DEG:
        got = [results[(seed, sd)].motion for seed in SEEDS]
        assert set(got) <= {expected[sd], None} and got.count(None) <= 1, (sd, got)
    kinds = {r.details['outline_slope'].kind for r in results.values()}
    assert kinds <= {'profile', 'crest'}, kinds
    err = [abs(np.rad2deg(r.slope_rad) - sd) for (_, sd), r in results.items()
           if r.slope_rad is not None]
    assert np.median(err) < 1.5 and max(err) < 4.0, err


def test_path_iou_on_generated_scenes_above_bound(scenes, results):
    ious = []
    for k, sc in scenes.items():
        pred = np.isin(results[k].mask, (Label.PATH_FLOOR, Label.BENDING_SURFACE))
        true = np.isin(sc.mask, (Label.PATH_FLOOR, Label.BENDING_SURFACE))
        ious.append((pred & true).sum() / max((pred | true).sum(), 1))
    # Stated bound: mean path IoU above 0.4 on these 12 frames (measured ~0.55).
    assert np.mean(ious) > 0.4


def test_result_contents(scenes, results):
    sc, r = scenes[(1, 10.0)], results[(1, 10.0)]
    assert r.method == 'bending'
    assert r.mask.shape == sc.mask.shape and r.mask.dtype == np.uint8
    assert set(np.unique(r.mask)) <= {int(v) for v in Label}
    assert 0.0 <= r.confidence <= 1.0
    for stage in ('lines', 'vanishing', 'angle_projections', 'clusters', 'subclusters',
                  'pairs', 'combinations', 'slope', 'mask'):
        assert stage in r.timings_ms
    assert set(r.details['angle_projections_by_cluster']) == {1, 2, 3, 4}
    kinds = {s.kind for s in r.surfaces}
    assert {'floor', 'left', 'right'} <= kinds
    cx = {s.kind: float(np.mean(s.polygon[:, 0])) for s in r.surfaces
          if s.kind in ('floor', 'left', 'right')}
    assert cx['left'] < cx['floor'] < cx['right']
    for s in r.surfaces:
        assert s.quad_3d is None or (s.quad_3d.shape == (4, 3)
                                     and np.all(np.isfinite(s.quad_3d)))
    ov = overlay(sc.image, r)
    assert ov.shape == sc.image.shape and ov.dtype == np.uint8
    # a segment far outside the image is drawn clipped, a non-finite one is left out
    extra = np.array([[0.0, 0.0, 1e9, 1e9], [np.nan, 0.0, 5.0, 5.0]])
    odd = replace(r, segments=np.vstack([r.segments, extra]), vanishing=None)
    assert overlay(sc.image, odd).shape == sc.image.shape
    view = reconstruction_view(r, size=(240, 320))
    assert view.shape == (240, 320, 3)
    assert len(np.unique(view.reshape(-1, 3), axis=0)) > 3      # something was drawn


HOSTILE = {
    'empty': np.zeros((0, 0), np.uint8),
    'empty_rows': np.zeros((0, 7, 3), np.uint8),
    'one_pixel': np.full((1, 1), 9, np.uint8),
    'thin': np.full((3, 500), 200, np.uint8),
    'constant': np.full((120, 160, 3), 77, np.uint8),
    'noise': np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8),
    'uint16': np.random.default_rng(1).integers(0, 65535, (120, 160), dtype=np.uint16),
    'float_nan': np.full((64, 64), np.nan, np.float32),
    'bool': np.eye(64, dtype=bool),
    'bgra': np.zeros((50, 60, 4), np.uint8),
    'huge': np.tile(np.random.default_rng(2).integers(0, 256, (1, 4000), dtype=np.uint8),
                    (3000, 1)),
    'checker': np.kron((np.indices((24, 32)).sum(0) % 2 * 255).astype(np.uint8),
                       np.ones((20, 20), np.uint8)),
}


@pytest.mark.parametrize('name', sorted(HOSTILE))
def test_no_input_image_raises(name):
    img = HOSTILE[name]
    r = understand(img, 'bending')
    assert r.mask.shape == img.shape[:2]
    assert 0.0 <= r.confidence <= 1.0
    assert r.motion in (None, 'brake', 'accelerate', 'maintain')
    if name in ('empty', 'empty_rows', 'one_pixel', 'thin', 'constant', 'float_nan', 'bgra'):
        assert r.confidence == 0.0 or r.slope_rad in (None, 0.0)


def test_bad_arguments_are_value_errors():
    with pytest.raises(ValueError):
        understand(np.zeros((4, 4, 4, 4)), 'bending')
    with pytest.raises(ValueError):
        understand(np.zeros((10, 10, 2)), 'bending')
    with pytest.raises(ValueError):
        understand(np.zeros((10, 10)), 'no-such-method')
    with pytest.raises(ValueError):
        understand(None, 'bending')


def test_method_registry_and_auto():
    assert 'bending' in METHODS
    r = understand(np.full((40, 40), 10, np.uint8), 'auto', PipelineConfig())
    assert r.mask.shape == (40, 40)


def test_segment_cli_masks_overlay_json_and_bad_file(tmp_path, scenes, capsys):
    good = tmp_path / 'up.png'
    cv2.imwrite(str(good), scenes[(1, 10.0)].image)
    bad = tmp_path / 'broken.png'
    bad.write_bytes(b'not a png')
    out = tmp_path / 'out'
    js = tmp_path / 'r.json'
    status = cli_main(['segment', str(good), str(bad), '--out', str(out), '--method',
                       'bending', '--overlay', '--json', str(js)])
    assert status != 0
    assert 'broken.png' in capsys.readouterr().err
    mask = cv2.imread(str(out / 'up.png'), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (480, 640) and mask.dtype == np.uint8
    assert (out / 'up_overlay.png').is_file() and (out / 'up_3d.png').is_file()
    data = json.loads(js.read_text())
    assert set(data) == {'up'}
    entry = data['up']
    assert entry['motion'] == 'accelerate' and entry['slope'] > 0
    assert entry['slope_source'] == 'outline profile'
    assert 0.0 <= entry['confidence'] <= 1.0
    assert all({'kind', 'polygon', 'slope', 'quad_3d'} <= set(s) for s in entry['surfaces'])
    # All inputs good -> status 0.
    assert cli_main(['segment', str(good), '--out', str(out), '--method', 'bending']) == 0


def test_the_outline_far_plane_is_a_bending_surface_with_the_frame_slope(scenes, results):
    # Where a width profile decides (the up-slopes here), its far plane is the last surface:
    # kind 'bending', the frame's G, on the true path, its 3D far edge raised (Eq. 49-53).
    for seed in SEEDS:
        sc, r = scenes[(seed, 10.0)], results[(seed, 10.0)]
        assert r.details['outline_slope'].kind == 'profile'
        far = r.surfaces[-1]
        assert far.kind == 'bending' and far.label == Label.BENDING_SURFACE
        assert far.slope_rad == pytest.approx(r.slope_rad)
        fill = np.zeros(sc.mask.shape, np.uint8)
        cv2.fillPoly(fill, [np.round(far.polygon).astype(np.int32)], 1)
        on_path = np.isin(sc.mask[fill > 0], (Label.PATH_FLOOR, Label.BENDING_SURFACE))
        assert on_path.mean() > 0.85, (seed, on_path.mean())
        near_y, far_y = far.quad_3d[0, 1], far.quad_3d[1, 1]     # y down: far edge higher
        assert far_y < near_y
    for seed in SEEDS:       # flat frames: no sloped far plane is reported
        r = results[(seed, 0.0)]
        assert all(s.slope_rad is None or abs(s.slope_rad) <= np.deg2rad(2.0)
                   for s in r.surfaces if s.kind == 'bending'
                   and s.support == r.details['outline_slope'].support)
