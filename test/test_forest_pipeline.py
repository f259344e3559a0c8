"""Forest pipeline, auto fusion and temporal smoothing on drawn scenes (no data files)."""

import dataclasses

import cv2
import numpy as np
import pytest

from bendpath_ros.core.forest import ForestConfig, understand_forest
from bendpath_ros.core.forest.temporal import RoadSmoother, TemporalConfig
from bendpath_ros.core.fusion import FusionConfig, fuse, surface_agreement
from bendpath_ros.core.pipeline import understand
from bendpath_ros.core.types import Label, SceneUnderstanding, Surface, VanishingPoints

W, H = 640, 480
VP = (330, 190)
FEET = ((90, H), (590, H))


def forest_scene(seed: int = 0, road: bool = True, trunks: bool = True) -> np.ndarray:
    """Green, textured vegetation; a brown-grey road to VP; dark trunks on both sides."""
    rng = np.random.default_rng(seed)
    img = np.empty((H, W, 3), np.uint8)
    img[:] = (230, 215, 200)                                   # bright sky
    veg = np.clip(rng.normal(0, 18, (H - 150, W, 3)) + (40, 120, 50), 0, 255)
    img[150:] = veg.astype(np.uint8)
    if road:
        poly = np.array([FEET[0], VP, FEET[1]], np.int32)
        m = np.zeros((H, W), np.uint8)
        cv2.fillPoly(m, [poly], 1)
        dirt = np.clip(rng.normal(0, 10, (H, W, 3)) + (105, 130, 150), 0, 255)
        img[m > 0] = dirt.astype(np.uint8)[m > 0]
        for k in (-3, -2, 2, 3):                  # ruts converging on VP, none near-vertical
            cv2.line(img, (W // 2 + 40 * k, H), VP, (80, 100, 120), 2)
    if trunks:
        for x, y, h in ((40, 330, 200), (150, 260, 120), (470, 250, 110), (600, 320, 190)):
            cv2.rectangle(img, (x, y - h), (x + 12, y), (30, 40, 50), -1)
    return img


def road_truth() -> np.ndarray:
    m = np.zeros((H, W), np.uint8)
    cv2.fillPoly(m, [np.array([FEET[0], VP, FEET[1]], np.int32)], 1)
    return m.astype(bool)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def test_forest_finds_the_drawn_road_with_sides_and_confidence():
    img = forest_scene()
    r = understand_forest(img)
    assert r.method == 'forest' and r.mask.shape == (H, W)
    road = r.mask == Label.PATH_FLOOR
    assert iou(road, road_truth()) > 0.8
    assert r.confidence > 0.5
    # The vanishing point of the road is found from the ruts and road edges.
    p1 = np.asarray(r.details['p1']) * np.asarray(r.details['scale'])
    assert np.hypot(p1[0] - VP[0], p1[1] - VP[1]) < 40
    # Trunks were paired on both sides of P1.
    clusters = set(r.details['trunk_pairs'].cluster.tolist())
    assert {1, 2} <= clusters
    # Sides left and right of the road, overhead above the horizon.
    assert r.mask[400, 10] == Label.LEFT_SIDE
    assert r.mask[400, W - 10] == Label.RIGHT_SIDE
    assert r.mask[20, W // 2] == Label.OVERHEAD
    assert r.surfaces and r.surfaces[0].kind == 'road'
    poly = r.surfaces[0].polygon
    assert poly[:, 0].min() >= 0 and poly[:, 0].max() <= W and poly[:, 1].max() <= H


def test_paper_only_geometry_finds_a_road_between_the_trunks():
    cfg = ForestConfig(use_colour=False)
    r = understand_forest(forest_scene(), cfg)
    road = r.mask == Label.PATH_FLOOR
    truth = road_truth()
    assert road[truth].mean() > 0.6                # most of the road is covered
    assert not road[:150].any()                     # nothing above the horizon


def test_road_follows_a_shifted_scene():
    # The same scene shifted right by 60 px: the road mask moves with it.
    img = forest_scene()
    shifted = np.roll(img, 60, axis=1)
    a = understand_forest(img).mask == Label.PATH_FLOOR
    b = understand_forest(shifted).mask == Label.PATH_FLOOR
    cx = lambda m: np.nonzero(m[300:450])[1].mean()  # noqa: E731
    assert 40 < cx(b) - cx(a) < 80


@pytest.mark.parametrize('name,image', [
    ('constant', np.full((H, W, 3), 128, np.uint8)),
    ('black', np.zeros((H, W, 3), np.uint8)),
    ('noise', np.random.default_rng(1).integers(0, 256, (H, W, 3)).astype(np.uint8)),
    ('grey constant', np.full((H, W), 90, np.uint8)),
    ('tiny', np.zeros((3, 2, 3), np.uint8)),
    ('uint16 noise', np.random.default_rng(2).integers(0, 65535, (120, 160)).astype(np.uint16)),
    ('only vegetation', forest_scene(road=False, trunks=False)),
])
def test_no_road_gives_low_confidence_and_no_exception(name, image):
    for method in ('forest', 'auto'):
        r = understand(image, method)
        assert r.mask.shape == image.shape[:2]
        assert r.confidence < 0.3, (name, method, r.confidence)
        assert set(np.unique(r.mask)) <= {0, 1, 2, 3, 4, 5}


def test_road_without_trunks_still_found_but_geometry_reports_no_trunks():
    r = understand_forest(forest_scene(trunks=False))
    assert not r.details['contour'].from_trunks.all()
    assert iou(r.mask == Label.PATH_FLOOR, road_truth()) > 0.7


def test_bad_input_is_a_value_error():
    with pytest.raises(ValueError):
        understand_forest(np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(ValueError):
        understand_forest(np.zeros((0, 5, 3), np.uint8))
    with pytest.raises(ValueError):
        ForestConfig(vp_source='sky')


def _result(method, mask, conf, boards=True):
    # a bending result 'with boards' traced a board plane (what its mask rests on)
    details = {'board_planes': ['plane']} if method == 'bending' and boards else {}
    return SceneUnderstanding(method, mask.shape, mask, confidence=conf, details=details)


def _two_masks():
    """Return a forest road on columns 0-2 (sides beyond) and a bending path on 2-4."""
    a = np.zeros((4, 6), np.uint8)
    a[:, 0:3] = Label.PATH_FLOOR
    a[:, 3:] = Label.RIGHT_SIDE
    b = np.zeros((4, 6), np.uint8)
    b[:, 2:5] = Label.BENDING_SURFACE
    return a, b


def test_fusion_rule_confident_method_wins_agreement_is_kept():
    a, b = _two_masks()
    # the uncalibrated rule: c_forest against bending_weight * max(c_bending, c_vp)
    one = FusionConfig(bending_weight=1.0, calibrated=False, boardless_vs_weak_forest=False)
    strong_f = fuse(_result('forest', a, 0.9), _result('bending', b, 0.3), one)
    assert strong_f.method == 'auto'
    assert strong_f.mask[0].tolist() == [1, 1, 1, 4, 4, 4]
    strong_b = fuse(_result('forest', a, 0.3), _result('bending', b, 0.9), one)
    assert strong_b.mask[0].tolist() == [0, 0, 1, 2, 2, 4]
    equal = fuse(_result('forest', a, 0.5), _result('bending', b, 0.5), one)
    assert equal.mask[0].tolist() == [1, 1, 1, 2, 2, 4]        # union
    # A method below min_confidence does not vote.
    weak_b = fuse(_result('forest', a, 0.5), _result('bending', b, 0.05), one)
    assert weak_b.mask[0].tolist() == [1, 1, 1, 4, 4, 4]
    assert weak_b.details['weights'] == (0.5, 0.0)
    # A method that found no path does not veto the other one's road.
    empty = fuse(_result('forest', a, 0.2), _result('bending', np.zeros_like(b), 0.9), one)
    assert empty.mask[0].tolist() == [1, 1, 1, 4, 4, 4]
    assert empty.details['weights'] == (0.2, 0.0)
    # The bending mask is weighted by its vanishing-point confidence when that is higher
    # than its (slope) confidence.
    vps = VanishingPoints(mvp=np.array([3.0, 0.0, 1.0]), vp2=np.array([1.0, 0.0, 0.0]),
                          vp3=np.array([0.0, 1.0, 0.0]), vps=np.eye(3),
                          segment_vp=np.zeros(0, int), confidence=0.9)
    manhattan = dataclasses.replace(_result('bending', b, 0.05), vanishing=vps)
    by_vp = fuse(_result('forest', a, 0.5), manhattan, one)
    assert by_vp.details['weights'] == (0.5, 0.9)
    assert by_vp.mask[0].tolist() == [0, 0, 1, 2, 2, 4]
    # bending_weight scales the bending vote.
    heavy = fuse(_result('forest', a, 0.5), _result('bending', b, 0.3),
                 dataclasses.replace(one, bending_weight=3.0))
    assert heavy.mask[0].tolist() == [0, 0, 1, 2, 2, 4]
    with pytest.raises(ValueError):
        fuse(None, None)
    # Without a board plane the bending mask does not vote against a voting forest result
    # (boardless_weight 0), at a weight of 1 it votes as before, and where the forest
    # does not vote it decides alone.
    boardless = dataclasses.replace(_result('bending', b, 0.9, boards=False), vanishing=vps)
    assert fuse(_result('forest', a, 0.3), boardless, one).mask[0].tolist() == [1, 1, 1, 4, 4, 4]
    assert fuse(_result('forest', a, 0.3), boardless,
                dataclasses.replace(one, boardless_weight=1.0)).mask[0].tolist() == [
        0, 0, 1, 2, 2, 4]
    alone = fuse(_result('forest', a, 0.05), boardless, one)
    assert alone.details['weights'] == (0.0, 0.9)
    assert alone.mask[0].tolist() == [0, 0, 1, 2, 2, 4]
    with pytest.raises(ValueError):
        fuse(_result('forest', a, 0.5), _result('bending', b[:2], 0.5))


def test_calibrated_fusion_weights_are_the_measured_ious_of_each_method():
    a, b = _two_masks()
    cfg = FusionConfig()
    # a voting forest road outweighs even a confident board-plane bending mask
    # (board_iou below the forest's calibrated IoU at min_confidence)
    f = fuse(_result('forest', a, 0.3), _result('bending', b, 0.95), cfg)
    wf, wb = f.details['weights']
    assert wf == pytest.approx(np.interp(0.3, cfg.forest_iou_at, cfg.forest_iou))
    assert wb == cfg.board_iou and wf > wb
    assert f.mask[0].tolist() == [1, 1, 1, 4, 4, 4]
    # below min_confidence the forest does not vote: the board-plane mask decides ...
    weak = fuse(_result('forest', a, 0.05), _result('bending', b, 0.95), cfg)
    assert weak.mask[0].tolist() == [0, 0, 1, 2, 2, 4]
    # ... but a boardless bending mask does not replace the forest's weak road
    kept = fuse(_result('forest', a, 0.05), _result('bending', b, 0.95, boards=False), cfg)
    assert kept.mask[0].tolist() == [1, 1, 1, 4, 4, 4] and kept.confidence == 0.0
    # where the forest found no road a boardless bending mask decides alone when the
    # Manhattan structure it rests on is supported (vanishing points at least
    # boardless_min_vp) ...
    def with_vps(result, confidence):
        return dataclasses.replace(result, vanishing=VanishingPoints(
            mvp=np.array([3.0, 0.0, 1.0]), vp2=np.array([1.0, 0.0, 0.0]),
            vp3=np.array([0.0, 1.0, 0.0]), vps=np.eye(3), segment_vp=np.zeros(0, int),
            confidence=confidence))
    no_road = _result('forest', np.zeros_like(a), 0.0)
    boardless = _result('bending', b, 0.9, boards=False)
    alone = fuse(no_road, with_vps(boardless, 0.9), cfg)
    assert alone.mask[0].tolist() == [0, 0, 2, 2, 2, 0] and alone.confidence > 0.0
    # ... and not on weak vanishing points, or none: nothing votes, the forest's best
    # guess stays, with confidence 0
    for weak_structure in (with_vps(boardless, 0.3), boardless):
        out = fuse(no_road, weak_structure, cfg)
        assert out.mask[0].tolist() == [0, 0, 0, 0, 0, 0] and out.confidence == 0.0
    # a bending mask on board planes needs no vanishing points
    assert fuse(no_road, _result('bending', b, 0.9), cfg).mask[0].tolist() == [0, 0, 2, 2, 2, 0]


def _quad(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def test_auto_keeps_only_the_surfaces_that_agree_with_the_fused_mask():
    # Forest road on the left half (it wins the vote), bending's path on the right half.
    a = np.zeros((40, 60), np.uint8)
    a[:, :30] = Label.PATH_FLOOR
    a[:, 30:] = Label.RIGHT_SIDE
    b = np.zeros((40, 60), np.uint8)
    b[:, 30:] = Label.BENDING_SURFACE
    road = Surface('road', Label.PATH_FLOOR, _quad(0, 0, 29, 39))
    floor_on_road = Surface('floor', Label.PATH_FLOOR, _quad(2, 20, 26, 39), slope_rad=0.0)
    quad_off_road = Surface('bending', Label.BENDING_SURFACE, _quad(34, 5, 58, 30), 0.1)
    straddling = Surface('bending', Label.BENDING_SURFACE, _quad(20, 0, 49, 39), 0.1)
    wall_beside = Surface('right', Label.RIGHT_SIDE, _quad(40, 0, 59, 39))
    wall_on_road = Surface('left', Label.LEFT_SIDE, _quad(0, 0, 20, 39))
    degenerate = Surface('floor', Label.PATH_FLOOR, np.array([[5.0, 5.0], [5.0, 5.0],
                                                             [5.0, 5.0]]))
    forest = dataclasses.replace(_result('forest', a, 0.9), surfaces=(road,))
    bending = dataclasses.replace(
        _result('bending', b, 0.3),
        surfaces=(floor_on_road, quad_off_road, straddling, wall_beside, wall_on_road,
                  degenerate))
    out = fuse(forest, bending, FusionConfig(bending_weight=1.0))
    assert (out.mask[:, :30] == Label.PATH_FLOOR).all()
    assert (out.mask[:, 30:] == Label.RIGHT_SIDE).all()
    # kept: the road and the floor on it (path under path surfaces), the wall beside it;
    # dropped: the quad where bending lost the vote, the one only a third on the road, the
    # wall drawn over the road, the degenerate polygon
    assert out.surfaces == (road, floor_on_road, wall_beside)
    assert surface_agreement(straddling, out.mask == 1) == pytest.approx(1 / 3, abs=0.03)
    keep_all = fuse(forest, bending, FusionConfig(bending_weight=1.0, surface_min_agreement=0.0))
    assert len(keep_all.surfaces) == 7
    # where the bending result wins the vote its quad is kept and the forest road dropped
    won = fuse(dataclasses.replace(forest, confidence=0.2), bending,
               FusionConfig(bending_weight=1.0, calibrated=False))
    assert quad_off_road in won.surfaces and road not in won.surfaces


def test_auto_mask_takes_the_outline_far_plane_from_the_bending_result():
    # The forest road stops at row 20; the bending path and its outline's far plane go on.
    a = np.zeros((40, 60), np.uint8)
    a[20:, 20:40] = Label.PATH_FLOOR
    b = np.zeros((40, 60), np.uint8)
    b[20:, 20:40] = Label.PATH_FLOOR
    b[5:20, 25:35] = Label.BENDING_SURFACE
    far = Surface('bending', Label.BENDING_SURFACE, _quad(25, 5, 34, 19), slope_rad=0.1)
    forest = _result('forest', a, 0.9)
    bending = dataclasses.replace(_result('bending', b, 0.3), surfaces=(far,),
                                  details={'board_planes': ['plane'], 'outline_surface': far})
    out = fuse(forest, bending, FusionConfig(bending_weight=1.0))
    assert (out.mask[5:20, 25:35] == Label.BENDING_SURFACE).all()     # far plane is path
    assert (out.mask[20:, 20:40] == Label.PATH_FLOOR).all()
    assert (out.mask[:20, :25] == 0).all() and (out.mask[:5] == 0).all()
    assert out.surfaces == (far,)                     # and so its surface is published
    off = fuse(forest, bending, FusionConfig(bending_weight=1.0, outline_far_plane=False))
    assert (off.mask[5:20, 25:35] == 0).all() and off.surfaces == ()
    # a bending result that does not vote (no board plane, forest voting) adds nothing
    boardless = dataclasses.replace(bending, details={'outline_surface': far})
    assert (fuse(forest, boardless, FusionConfig(bending_weight=1.0)).mask[:20] == 0).all()


def test_auto_on_the_forest_scene_uses_the_forest_road():
    r = understand(forest_scene(), 'auto')
    assert r.method == 'auto'
    assert iou(np.isin(r.mask, (1, 2)), road_truth()) > 0.8
    assert r.details['weights'][0] > 0


def test_auto_runs_bending_for_the_slope_unless_gated(monkeypatch):
    """Default gate 1: bending (the only slope source) runs even on a confident forest frame.

    With the mask-only gate of 0.3 it is skipped on that frame, so the result has no slope.
    """
    from bendpath_ros.core import pipeline

    calls = []
    bending = pipeline.METHODS['bending']
    monkeypatch.setitem(pipeline.METHODS, 'bending',
                        lambda image, config: calls.append(1) or bending(image, config))
    image = forest_scene()
    assert understand_forest(image).confidence > 0.5
    understand(image, 'auto')
    assert calls == [1]
    gated = dataclasses.replace(pipeline.PipelineConfig(),
                                fusion=FusionConfig(bending_gate=0.3))
    r = understand(image, 'auto', gated)
    assert calls == [1] and r.slope_rad is None and r.motion is None


def test_temporal_smoother_bridges_a_missing_frame_and_resets_on_size_change():
    s = RoadSmoother(TemporalConfig(alpha=0.5, threshold=0.5))
    road = np.zeros((10, 10), bool)
    road[5:] = True
    s.update(road, 1.0)
    s.update(road, 1.0)
    # A frame that lost the road with low confidence barely moves the state.
    assert s.update(np.zeros_like(road), 0.3)[5:].all()
    # A confident contrary frame wins after a few updates.
    other = ~road
    out = None
    for _ in range(4):
        out = s.update(other, 1.0)
    assert out[:5].all() and not out[5:].any()
    assert s.update(np.ones((4, 4), bool), 1.0).shape == (4, 4)


def test_config_fields_have_descriptions():
    for cfg in (ForestConfig(), FusionConfig(), TemporalConfig()):
        for f in dataclasses.fields(cfg):
            assert f.metadata.get('description'), (type(cfg).__name__, f.name)
