"""The colour road that spills over the ground beside the path (issue 19): drawn scenes.

A path seen from a camera on it narrows towards its vanishing point, so just below the
horizon it covers a small share of the frame's width; a colour road that covers most of
those rows has taken in a meadow of nearly the path's colour, and is grown again at a
tighter threshold of the same model (``ColourConfig.spill_*``).
"""

import dataclasses

import cv2
import numpy as np

from bendpath_ros.core.forest.colour import ColourConfig, colour_road

W, H = 256, 160
HORIZON = 48                       # first ground row
ROAD_BGR = (90, 110, 130)          # a brown-grey track
#: A meadow whose log-chromaticity is about 1.7 noise-floor sigmas (min_sigma) from the
#: track's: inside the default squared threshold 4, outside 2.
MEADOW_BGR = (80, 110, 140)
OTHER_BGR = (60, 150, 70)          # a green verge, far from the track in colour
OFF = ColourConfig(spill_width=1.0)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def scene(ground_bgr, bottom_width: float, seed_rng: int = 0):
    """Draw a straight road from the vanishing point (W/2, HORIZON) to the bottom row.

    ``bottom_width`` is the road's width on the bottom row as a share of W (above 1 the
    road's edges leave the frame at its sides).  Returns the image, the road mask, the
    allowed region (rows from the horizon down) and a seed box on the near road.
    """
    rng = np.random.default_rng(seed_rng)
    img = np.empty((H, W, 3), np.uint8)
    img[:HORIZON] = (230, 200, 180)                                   # sky
    img[HORIZON:] = ground_bgr
    half = bottom_width * W / 2
    road = np.zeros((H, W), np.uint8)
    cv2.fillPoly(road, [np.round(np.array([[W / 2, HORIZON], [W / 2 + half, H - 1],
                                           [W / 2 - half, H - 1]])).astype(np.int32)], 1)
    road = road.astype(bool)
    road[:HORIZON] = False
    img[road] = ROAD_BGR
    img = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
    allowed = np.zeros((H, W), bool)
    allowed[HORIZON:] = True
    seed = np.zeros((H, W), bool)
    seed[H - 40:H - 10, W // 2 - 15:W // 2 + 15] = True
    return img, road, allowed, seed


def test_a_road_spilled_over_a_meadow_of_nearly_its_colour_is_grown_again_tighter():
    img, road, allowed, seed = scene(MEADOW_BGR, 0.5)
    spilled = colour_road(img, seed, allowed, OFF).mask
    assert spilled[allowed].mean() > 0.9          # the default threshold takes the meadow
    found = colour_road(img, seed, allowed, ColourConfig()).mask
    assert iou(found, road) > 0.85


def test_a_path_that_fills_the_view_is_kept_whole():
    """Every ground pixel has the path's colour: no tighter threshold narrows it."""
    img, _, allowed, seed = scene(ROAD_BGR, 0.5)
    whole = colour_road(img, seed, allowed, ColourConfig()).mask
    assert whole[allowed].mean() > 0.95
    assert np.array_equal(whole, colour_road(img, seed, allowed, OFF).mask)


def test_a_path_up_to_twice_the_frames_width_at_the_bottom_is_no_spill():
    """Check the test's bound on a wide straight path.

    1.8 frame widths wide at the bottom row, it covers about 0.22 * 1.8 = 0.4 of the width
    over the test's rows (0.1-0.35 of the ground), below spill_width 0.5, so a road that
    stands out from its verges is left as it is.
    """
    img, road, allowed, seed = scene(OTHER_BGR, 1.8)
    cfg = ColourConfig()
    on, off = colour_road(img, seed, allowed, cfg).mask, colour_road(img, seed, allowed, OFF).mask
    assert iou(off, road) > 0.9
    assert np.array_equal(on, off)
    # the same road with the bound lowered below its width is grown again (and, its
    # verges being far from it in colour, found the same)
    low = dataclasses.replace(cfg, spill_width=0.3)
    assert iou(colour_road(img, seed, allowed, low).mask, road) > 0.9


def test_the_spill_rows_are_measured_on_the_ground_above_a_hood():
    """Tell the meadow from the track with a static region over the bottom quarter.

    The region (a hood, left out of ``allowed``) moves the bottom of the visible ground up.
    """
    img, road, allowed, seed = scene(MEADOW_BGR, 0.5)
    hood = np.zeros_like(allowed)
    hood[int(0.75 * H):] = True
    seen = allowed & ~hood
    seed = np.zeros_like(seed)
    seed[int(0.75 * H) - 25:int(0.75 * H) - 5, W // 2 - 10:W // 2 + 10] = True
    assert colour_road(img, seed, seen, OFF).mask[seen].mean() > 0.9
    found = colour_road(img, seed, seen, ColourConfig()).mask
    assert iou(found, road & seen) > 0.85
    assert not (found & hood).any()
