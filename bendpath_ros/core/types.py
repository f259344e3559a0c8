"""Shared value types of the core: label ids, motions and the per-frame result.

Conventions used everywhere in the core (see also ``shared/notes/design.md``):

- Image coordinates: origin top-left, x right, y down, pixels.
- Segments: ``(N, 4)`` float64 arrays ``[x1, y1, x2, y2]`` (Eq. 1 of the bending paper).
- Lines and points: homogeneous ``(N, 3)`` float64 arrays; a point with ``w == 0`` is at
  infinity.  Intersection and incidence are cross products.
- Angles: radians.  Slopes: the sloping gradient G of Eq. 33, positive = uphill ahead.
- Every result is a frozen dataclass; arrays inside are not copied, so treat them as
  read-only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the slope decision is built on the stages that use these types
    from bendpath_ros.core.slope_cues.arbitrate import SlopeDecision


class Label(IntEnum):
    """Label ids of a segmentation mask (uint8), the contract of ``design.md``."""

    UNCLASSIFIED = 0
    PATH_FLOOR = 1
    BENDING_SURFACE = 2
    LEFT_SIDE = 3
    RIGHT_SIDE = 4
    OVERHEAD = 5


#: Label ids that count as path when scoring ("Path" = {1, 2}).
PATH_LABELS = (Label.PATH_FLOOR, Label.BENDING_SURFACE)
#: Label ids that count as side structure ("side" = {3, 4}).
SIDE_LABELS = (Label.LEFT_SIDE, Label.RIGHT_SIDE)

#: The motions of Table 3 of the bending paper.
MOTION_BRAKE = 'brake'
MOTION_ACCELERATE = 'accelerate'
MOTION_MAINTAIN = 'maintain'
MOTIONS = (MOTION_BRAKE, MOTION_ACCELERATE, MOTION_MAINTAIN)

#: Table 3's "G -> 0" as a number (rad): a sloping gradient within +-2.5 deg is horizontal
#: (maintain).  The paper gives no value.  2.5 deg lies between the grades a ground robot
#: treats as level (within 1.5 deg: the road and trail grades that need no speed change)
#: and as a slope (beyond 3 deg), far enough from level that a level path read with the
#: cues' typical magnitude error stays in the band (docs/slope.md; the values measured in
#: docs/experiments.md, "Table 3's dead band, session 12").
DEAD_BAND_RAD = math.radians(2.5)


@dataclass(frozen=True)
class VanishingPoints:
    """Layout vanishing points LVP = [MVP; VP2; VP3] (Eq. 2) and every other one found.

    Attributes
    ----------
    mvp, vp2, vp3 : (3,) float arrays
        Homogeneous image points, normalised so that ``x**2 + y**2 + w**2 == 1`` for
        points at infinity and ``w == 1`` for finite ones.  MVP is the one closest to the
        image centre, VP3 the vertical one.
    vps : (K, 3) float array
        Every vanishing point found, the three Manhattan ones first (K >= 3).
    segment_vp : (N,) int array
        For each input segment, the index into ``vps`` it converges to, or -1.
    confidence : float
        0..1; 0 means "not enough evidence" (the points are then a default guess:
        MVP at the image centre, VP3 vertical at infinity).
    focal_px : float or None
        Focal length estimated from Manhattan orthogonality, when it could be.
    """

    mvp: np.ndarray
    vp2: np.ndarray
    vp3: np.ndarray
    vps: np.ndarray
    segment_vp: np.ndarray
    confidence: float
    focal_px: float | None = None


@dataclass(frozen=True)
class Surface:
    """One surface of the scene: its image polygon, 3D quad and slope.

    Attributes
    ----------
    kind : str
        ``'floor'``, ``'bending'``, ``'left'``, ``'right'``, ``'overhead'`` or
        ``'road'`` (forest road surface).
    label : Label
        The mask label the surface is painted with.
    polygon : (P, 2) float array
        Image polygon, pixels.
    slope_rad : float or None
        Sloping gradient G of the surface (Eq. 33), radians, positive uphill; None when
        the surface has none (side walls, overhead) or it could not be estimated.
    quad_3d : (4, 3) float array or None
        3D reconstruction (Eq. 34-53), camera frame of the paper (x right, y down, z
        forward), in units of the depth parameter D.
    support : float
        Evidence behind the surface (e.g. summed supporting segment length, pixels).
    confidence : float
        0..1.
    """

    kind: str
    label: Label
    polygon: np.ndarray
    slope_rad: float | None = None
    quad_3d: np.ndarray | None = None
    support: float = 0.0
    confidence: float = 0.0


@dataclass(frozen=True)
class SceneUnderstanding:
    """Everything the pipeline knows about one frame.

    Attributes
    ----------
    method : str
        ``'bending'``, ``'forest'`` or ``'auto'`` (what produced the result).
    image_shape : tuple of int
        ``(height, width)`` of the input image; ``mask`` has this shape.
    mask : (H, W) uint8 array
        Label ids of :class:`Label`.
    surfaces : tuple of Surface
    slope_rad : float or None
        Dominant sloping gradient G of the frame (radians, positive uphill), None when
        there is not enough evidence.
    motion : str or None
        Table 3 motion for ``slope_rad`` (``brake`` / ``accelerate`` / ``maintain``).
    confidence : float
        0..1 confidence of the mask (the weight it gets in the ``auto`` fusion).
    segments : (N, 4) float array
        The line segments used (full-resolution image coordinates).
    vanishing : VanishingPoints or None
    timings_ms : mapping of str to float
        Per-stage wall time, milliseconds, in pipeline order.
    details : mapping
        Stage-specific extras (angle projections by cluster, evidence lines, ...).
    slope_confidence : float
        Calibrated probability that ``motion`` -- or, where the decision abstained, the
        motion of the verdict it rested on -- is right (``core.slope_cues``); 0 without
        any slope evidence.
    slope_decision : SlopeDecision or None
        Every slope cue's verdict and the arbitration's choice (``core.slope_cues``).
    """

    method: str
    image_shape: tuple[int, int]
    mask: np.ndarray
    surfaces: tuple[Surface, ...] = ()
    slope_rad: float | None = None
    motion: str | None = None
    confidence: float = 0.0
    segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    vanishing: VanishingPoints | None = None
    timings_ms: Mapping[str, float] = field(default_factory=dict)
    details: Mapping[str, object] = field(default_factory=dict)
    slope_confidence: float = 0.0
    slope_decision: SlopeDecision | None = None
