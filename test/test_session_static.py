"""The static region of a stream (a vehicle hood) in :class:`PerceptionSession`.

Constructed scenes: generated drives (``core.synthetic``) with a road-coloured bonnet
painted over the bottom of every frame, the same drives without it, and a cut between
two cameras.  Known geometry in, known answer out.
"""

import cv2
import numpy as np
import pytest

from bendpath_ros.core.appearance import StaticConfig
from bendpath_ros.core.pipeline import understand
from bendpath_ros.core.session import PerceptionSession, SessionConfig
from bendpath_ros.core.synthetic import generate_sequence
from bendpath_ros.core.types import PATH_LABELS

N_FRAMES = 14


@pytest.fixture(scope='module')
def drive():
    """Return a generated drive: (images, true path masks)."""
    scenes = list(generate_sequence(N_FRAMES, seed=3))
    return [s.image for s in scenes], [np.isin(s.mask, PATH_LABELS) for s in scenes]


def _bonnet(shape):
    """Return a bonnet: an ellipse from the bottom up to 0.75 of the height, 1.2 W wide."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    return ((xx - w / 2) / (0.6 * w)) ** 2 + ((yy - 1.25 * h) / (0.5 * h)) ** 2 < 1


def _with_bonnet(images, truths):
    """Paint a bonnet of the near path's own colour (plus sensor noise) on every frame."""
    bonnet = _bonnet(images[0].shape[:2])
    colour = np.median(images[0][truths[0] & bonnet], axis=0)
    rng = np.random.default_rng(0)
    out = []
    for img in images:
        img = img.copy()
        img[bonnet] = np.clip(colour + rng.normal(0, 2, (int(bonnet.sum()), 3)), 0, 255)
        out.append(img)
    return out, bonnet


def _path(result):
    return np.isin(result.scene.mask, PATH_LABELS)


def test_a_road_coloured_bonnet_in_a_stream_is_not_taken_as_road(drive):
    images, truths = drive
    hooded, bonnet = _with_bonnet(images, truths)
    on = PerceptionSession(config=SessionConfig(method='forest'))
    off = PerceptionSession(config=SessionConfig(method='forest', static_region=False))
    taken_off, taken_on, iou_on = [], [], []
    for k, img in enumerate(hooded):
        r_on, r_off = on.process(img, 0.1 * k), off.process(img, 0.1 * k)
        if k >= 10:                       # min_frames moving frames seen
            assert on.static.mask[bonnet].mean() > 0.8
            assert not on.static.mask[:int(0.7 * img.shape[0])].any()   # the bonnet's rows only
            assert not (_path(r_on) & on.static.mask).any()
            taken_on.append(_path(r_on)[bonnet].mean())
            taken_off.append(_path(r_off)[bonnet].mean())
            road = truths[k] & ~bonnet
            iou_on.append((_path(r_on) & road).sum() / (_path(r_on) | road).sum())
    assert min(taken_off) > 0.5           # the bonnet has the road's colour
    assert max(taken_on) < 0.05           # ... and is kept out of the road (but its rim)
    assert min(iou_on) > 0.7              # the road above it is still found


def test_a_stream_without_a_static_part_runs_as_single_images(drive):
    images, _ = drive
    session = PerceptionSession(config=SessionConfig(method='forest'))
    for k, img in enumerate(images):
        res = session.process(img, 0.1 * k)
        assert not session.static.mask.any()
        np.testing.assert_array_equal(res.scene.mask, understand(img, 'forest').mask)


def test_a_cut_in_the_stream_resets_the_static_region(drive):
    images, truths = drive
    hooded, bonnet = _with_bonnet(images, truths)
    other = [s.image for s in generate_sequence(3, seed=6)]   # another camera, no bonnet
    grey = [cv2.resize(cv2.cvtColor(i, cv2.COLOR_BGR2GRAY), (64, 48),
                       interpolation=cv2.INTER_AREA).astype(float) for i in (hooded[0], other[0])]
    cells = cv2.resize(bonnet.astype(np.uint8), (64, 48), interpolation=cv2.INTER_NEAREST) > 0
    # its view where the bonnet was differs from the bonnet by more than a cut's change
    assert np.median(np.abs(grey[0] - grey[1])[cells]) > StaticConfig().cut_change

    def hooded_session():
        s = PerceptionSession(config=SessionConfig(method='forest'))
        for k, img in enumerate(hooded[:12]):
            s.process(img, 0.1 * k)
        assert s.static.mask[bonnet].mean() > 0.8
        return s

    s = hooded_session()                       # a cut in the images: the bonnet is gone
    res = s.process(other[0], 1.2)
    assert not s.static.mask.any()
    assert _path(res)[bonnet].any()            # the near path is road again
    s = hooded_session()                       # the stamps go backwards (a bag loops)
    s.process(hooded[12], 0.0)
    assert not s.static.mask.any()
    s = hooded_session()                       # a gap longer than static_max_gap
    s.process(hooded[12], 1.1 + SessionConfig().static_max_gap + 0.1)
    assert not s.static.mask.any()
    s = hooded_session()                       # the next frame of the same stream keeps it
    s.process(hooded[12], 1.2)
    assert s.static.mask[bonnet].mean() > 0.8


def test_understand_rejects_an_exclude_mask_of_another_shape(drive):
    images, _ = drive
    with pytest.raises(ValueError, match='exclude'):
        understand(images[0], 'forest', exclude=np.zeros((4, 4), bool))
