"""Camera roll: read it from the Manhattan vanishing points, level the frame, map back.

The slope stages that measure the path itself (its width per image row, the rows of its
transverse boards, the crest tests) read an image row as the ground's cross direction.
A rolled camera -- a robot on uneven ground -- breaks that: the path's cross direction is
tilted by the roll and its width per row is a slanted cut.  The Manhattan vanishing
points (:mod:`bendpath_ros.core.vanishing`, orthogonal by construction) give the roll:
the vertical vanishing point VP3 lies straight below (or above) the principal point of an
upright camera, and the horizon through the MVP and VP2 is level; a roll ``r`` turns both
by ``r``.  Where that roll is clearly beyond what a level mount gives
(:attr:`RollConfig.min_deg`) and the near-vertical segments lean by the same angle (a
second reading, outside the vanishing-point fit: :func:`roll_to_correct`),
:func:`bendpath_ros.core.pipeline.understand_bending` runs
the bending method on the frame rotated back by ``r`` about the image centre (the
principal point the pipeline assumes; the rolled frame's own pass stops after its
vanishing points, all the roll needs) and maps its result back to the camera's frame
(:func:`map_back`): the mask, the segments, the vanishing points and the surface polygons
by the inverse rotation, the 3D quads by the same rotation about the optical axis.  The
slope, its motion and its confidence are quantities of the ground and the camera's
pitch, not of the roll, and stay as the levelled frame gives them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from bendpath_ros.core._config import param
from bendpath_ros.core.lines import affine_homogeneous, affine_points, affine_segments
from bendpath_ros.core.types import SceneUnderstanding, Surface, VanishingPoints

__all__ = ['RollConfig', 'camera_roll_deg', 'vertical_lean_deg', 'roll_to_correct',
           'level_rotation', 'rotate_image', 'rotate_segments', 'map_back']


@dataclass(frozen=True)
class RollConfig:
    """When the bending method levels a rolled frame."""

    enabled: bool = param(True, 'level a frame whose Manhattan vanishing points show the '
                          'camera rolled by more than min_deg and run the bending method on '
                          'it again')
    min_deg: float = param(3.0, 'smallest roll that is corrected, deg (a level mount and the '
                           "vanishing points' own error stay below it)", 0.0, 45.0)
    max_deg: float = param(20.0, 'a larger roll is taken as a wrong vertical vanishing point '
                           'and left alone, deg', 0.0, 90.0)
    min_vp_confidence: float = param(0.5, 'the vanishing points must have at least this '
                                     'confidence (half of their full support)', 0.0, 1.0)
    max_disagreement_deg: float = param(2.0, "VP3's roll and the lean of the near-vertical "
                                        'segments must agree within this, deg (a vertical '
                                        'vanishing point fitted to the wrong segments leans '
                                        'alone)', 0.0, 45.0)


def camera_roll_deg(vanishing: VanishingPoints | None, shape: tuple[int, int]) -> float | None:
    """Return the roll (deg, counter-clockwise in the image as shown) of VP3's direction.

    The direction from the image centre to the vertical vanishing point VP3 (or VP3's own
    direction when it is at infinity) leans by the roll from the image's vertical; the
    sign is that of ``cv2.getRotationMatrix2D`` (positive = counter-clockwise).  None
    without vanishing points.
    """
    if vanishing is None:
        return None
    h, w = shape
    v = np.asarray(vanishing.vp3, dtype=np.float64)
    centre = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    d = v[:2] if abs(v[2]) < 1e-12 else v[:2] / v[2] - centre
    if not np.all(np.isfinite(d)) or np.hypot(*d) < 1e-9:
        return None
    lean = math.degrees(math.atan2(d[0], d[1]))      # 0 when VP3 lies straight below
    return (lean + 90.0) % 180.0 - 90.0               # up or down: the same roll


def vertical_lean_deg(segments: np.ndarray, shape: tuple[int, int],
                      max_lean_deg: float = 20.0, min_segments: int = 4,
                      min_length_frac: float = 0.5) -> float | None:
    """Return the length-weighted median lean (deg) of the near-vertical segments, or None.

    The sign is that of :func:`camera_roll_deg`.  A second reading of the roll that does
    not go through the vanishing-point fit: posts, trunks and poles stand vertical, so
    their segments lean by the roll (plus the perspective of a pitched camera, which
    cancels between the two sides of the image).
    At least ``min_segments`` segments within ``max_lean_deg`` of the vertical and
    ``min_length_frac`` of the image height in total length are needed.
    """
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    dx, dy = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
    length = np.hypot(dx, dy)
    lean = (np.degrees(np.arctan2(dx, dy)) + 90.0) % 180.0 - 90.0
    keep = np.abs(lean) < max_lean_deg
    if keep.sum() < min_segments or length[keep].sum() < min_length_frac * shape[0]:
        return None
    order = np.argsort(lean[keep])
    cum = np.cumsum(length[keep][order])
    return float(lean[keep][order][np.searchsorted(cum, 0.5 * cum[-1])])


def roll_to_correct(vanishing: VanishingPoints | None, segments: np.ndarray,
                    shape: tuple[int, int], config: RollConfig | None = None) -> float | None:
    """Return the roll (deg) to level the frame by, or None to leave it as it is.

    VP3's roll (:func:`camera_roll_deg`) from vanishing points of at least
    :attr:`RollConfig.min_vp_confidence`, between :attr:`RollConfig.min_deg` and
    :attr:`RollConfig.max_deg`, confirmed by the lean of the near-vertical segments
    (:func:`vertical_lean_deg`) within :attr:`RollConfig.max_disagreement_deg`: on wide,
    low frames with few verticals VP3 can lean although the camera does not
    (docs/experiments.md, "Camera roll").
    """
    cfg = config or RollConfig()
    if not cfg.enabled or vanishing is None or vanishing.confidence < cfg.min_vp_confidence:
        return None
    roll = camera_roll_deg(vanishing, shape)
    if roll is None or not cfg.min_deg <= abs(roll) <= cfg.max_deg:
        return None
    lean = vertical_lean_deg(segments, shape)
    if lean is None or abs(lean - roll) > cfg.max_disagreement_deg:
        return None
    return roll


def level_rotation(shape: tuple[int, int], roll_deg: float) -> np.ndarray:
    """Return the 2x3 affine that turns the frame by ``-roll_deg`` about its centre."""
    h, w = shape
    return cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), -float(roll_deg), 1.0)


def rotate_image(image: np.ndarray, affine: np.ndarray, nearest: bool = False) -> np.ndarray:
    """Apply ``affine`` to an image (edge pixels repeated) or a label mask (``nearest``, 0)."""
    h, w = image.shape[:2]
    if nearest:
        return cv2.warpAffine(np.ascontiguousarray(image), affine, (w, h),
                              flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                              borderValue=0)
    return cv2.warpAffine(np.ascontiguousarray(image), affine, (w, h), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)


def rotate_segments(segments: np.ndarray, affine: np.ndarray, shape: tuple[int, int],
                    min_length: float = 0.0) -> np.ndarray:
    """Map segments by ``affine`` and clip them to the frame ``shape`` (H, W).

    The levelled frame's segments are the rolled frame's segments turned with it: a
    straight edge stays straight and keeps its sub-pixel position under a rotation, so
    they need no second detection on the resampled image (which would also find the
    streaks that the repeated border draws into the corners the rotation uncovers).
    Each segment is cut to the pixel rectangle ``[0, W-1] x [0, H-1]`` (Liang-Barsky,
    vectorised); what is left shorter than ``min_length`` (or nothing) is dropped.
    Returns ``(M, 4)`` float64, longest first (the order :func:`detect_segments` gives).
    """
    moved = affine_segments(affine, segments)
    p1, p2 = moved[:, :2], moved[:, 2:]
    d = p2 - p1
    h, w = shape
    # p * t <= q for each of the four sides: -x <= 0, x <= W-1, -y <= 0, y <= H-1
    p = np.stack([-d[:, 0], d[:, 0], -d[:, 1], d[:, 1]], axis=1)
    q = np.stack([p1[:, 0], (w - 1) - p1[:, 0], p1[:, 1], (h - 1) - p1[:, 1]], axis=1)
    with np.errstate(divide='ignore', invalid='ignore'):
        ratio = q / p
    t0 = np.max(np.where(p < 0, ratio, 0.0), axis=1)
    t1 = np.min(np.where(p > 0, ratio, 1.0), axis=1)
    outside = np.any((p == 0) & (q < 0), axis=1) | (t0 >= t1)
    out = np.hstack([p1 + t0[:, None] * d, p1 + t1[:, None] * d])[~outside]
    length = np.hypot(out[:, 2] - out[:, 0], out[:, 3] - out[:, 1])
    keep = length >= max(float(min_length), 1e-9)
    order = np.argsort(-length[keep], kind='stable')
    return np.ascontiguousarray(out[keep][order])


def map_vanishing(affine: np.ndarray, van: VanishingPoints | None) -> VanishingPoints | None:
    """Map the vanishing points (MVP, VP2, VP3 and every other one) by a 2x3 affine."""
    if van is None:
        return None
    return replace(van, mvp=affine_homogeneous(affine, van.mvp),
                   vp2=affine_homogeneous(affine, van.vp2),
                   vp3=affine_homogeneous(affine, van.vp3),
                   vps=affine_homogeneous(affine, van.vps).reshape(-1, 3))


def _surface(affine: np.ndarray, s: Surface) -> Surface:
    quad = None
    if s.quad_3d is not None:
        quad = np.array(s.quad_3d, dtype=np.float64)
        quad[:, :2] = quad[:, :2] @ affine[:, :2].T    # the rotation about the optical axis
    return replace(s, polygon=affine_points(affine, s.polygon), quad_3d=quad)


def map_back(result: SceneUnderstanding, affine: np.ndarray, roll_deg: float
             ) -> SceneUnderstanding:
    """Map a result of the levelled frame back to the camera's frame.

    ``affine`` maps levelled pixels to camera pixels.  The mask, segments, vanishing
    points and surfaces (and the outline's far plane, which the ``auto`` fusion paints)
    are transformed; the stage drawings of ``details`` that only the overlay reads
    (outline track, posts, skyline) are dropped rather than drawn rolled;
    ``details['roll_deg']`` records the roll.
    """
    seg = affine_segments(affine, result.segments)
    van = map_vanishing(affine, result.vanishing)
    details = dict(result.details)
    if details.get('outline_surface') is not None:
        details['outline_surface'] = _surface(affine, details['outline_surface'])
    for key in ('outline_slope', 'post_slope', 'skyline_slope', 'slope_candidates'):
        if key in details:
            details[key] = None
    details['roll_deg'] = float(roll_deg)
    return replace(result, mask=rotate_image(result.mask, affine, nearest=True),
                   segments=seg, vanishing=van,
                   surfaces=tuple(_surface(affine, s) for s in result.surfaces),
                   details=details)
