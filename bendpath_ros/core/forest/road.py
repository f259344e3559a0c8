"""Road surface polygons S^j and the label mask (forest-road paper, Eq. 16).

For an evidence line j with end points p_1^j, p_2^j, the surface

    S^j = [Gamma([p_m^eta, P1], [p_1^j, P2]); Gamma([p_2^j, P2], [p_m^eta, P1]);
           p_2^j; p_1^j]                                                      (Eq. 16)

is the quadrilateral swept from the evidence line towards the road's centre line
[p_m^eta, P1] along lines through the second vanishing point P2.  The union of all S^j is
the road (label 1).

Readings chosen here
--------------------
- P2 is a homogeneous point; off-road scenes rarely have a meaningful second Manhattan
  vanishing point, so the default is P2 = the horizontal point at infinity ``(1, 0, 0)``:
  each S^j is then bounded by the image rows through the evidence line's end points.
- The contour wedge (the triangle eta^{*1}, eta^{*2}, P1) is *not* part of the paper's
  road; :attr:`RoadConfig.fill_wedge` adds it (measured in the ablation).
- Labels beyond the road: rows above the horizon (the y of P1) are overhead (5); the other
  pixels left of the centre line are left side (3), right of it right side (4).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from bendpath_ros.core.forest.contour import ContourLines
from bendpath_ros.core.forest.evidence import EvidenceLines
from bendpath_ros.core.types import Label

#: The horizontal point at infinity, the default P2.
HORIZONTAL_P2 = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True)
class RoadConfig:
    """Options of the road surface construction (Eq. 16)."""

    fill_wedge: bool = field(default=True, metadata={
        'description': 'also fill the contour wedge eta1-eta2-P1 (beyond the paper)'})
    max_polygons: int = field(default=300, metadata={
        'description': 'cap on surfaces S^j (lowest delta first)', 'range': (1, 5000)})


def _h(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, float)
    return np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)


def _dehomog(p: np.ndarray) -> np.ndarray:
    w = p[..., 2:3]
    w = np.where(np.abs(w) < 1e-12, 1e-12, w)
    return p[..., :2] / w


def surface_polygons(segments: np.ndarray, evidence: EvidenceLines, contour: ContourLines,
                     p2: np.ndarray = HORIZONTAL_P2,
                     config: RoadConfig | None = None) -> np.ndarray:
    """Build the surfaces S^j of Eq. 16 for every evidence line, (E, 4, 2) float pixels.

    Parameters
    ----------
    segments : (N, 4) float array
    evidence : EvidenceLines
    contour : ContourLines
    p2 : (3,) float array
        Homogeneous second vanishing point (default: horizontal, at infinity).
    config : RoadConfig, optional

    Examples
    --------
    Centre line x = 50 (P1 = (50, 0), p_m^eta = (50, 100)), horizontal P2: the surface of
    the segment (10, 90)-(20, 60) is bounded by the rows y = 90 and y = 60.

    >>> from bendpath_ros.core.forest.contour import ContourLines, line_through
    >>> from bendpath_ros.core.forest.evidence import EvidenceLines
    >>> eta = np.array([[0., 100.], [100., 100.]]); p1 = np.array([50., 0.])
    >>> c = ContourLines(p1, eta, line_through(eta, np.stack([p1, p1])),
    ...                  np.ones(2, bool), (np.zeros((0, 2)), np.zeros((0, 2))))
    >>> e = EvidenceLines(np.array([0]), np.array([1]), np.array([0.1]))
    >>> surface_polygons(np.array([[10., 90., 20., 60.]]), e, c).round(6).tolist()
    [[[50.0, 90.0], [50.0, 60.0], [20.0, 60.0], [10.0, 90.0]]]
    """
    cfg = config or RoadConfig()
    order = np.argsort(evidence.delta, kind='stable')[:cfg.max_polygons]
    s = np.asarray(segments, float)[evidence.index[order]]
    if len(s) == 0:
        return np.zeros((0, 4, 2))
    centre = np.cross(_h(contour.midpoint), _h(contour.p1))
    p2 = np.asarray(p2, float)
    q1, q2 = _h(s[:, 0:2]), _h(s[:, 2:4])
    a = np.cross(centre[None], np.cross(q1, p2[None]))
    b = np.cross(np.cross(q2, p2[None]), centre[None])
    return np.stack([_dehomog(a), _dehomog(b), s[:, 2:4], s[:, 0:2]], axis=1)


def rasterise(polygons: np.ndarray, image_shape: tuple[int, int]) -> np.ndarray:
    """Union of (E, P, 2) polygons as an (H, W) bool mask (P1 far away is clipped)."""
    h, w = image_shape
    mask = np.zeros((h, w), np.uint8)
    if len(polygons):
        lim = 4.0 * max(h, w)
        pts = np.clip(np.nan_to_num(polygons, nan=0.0), -lim, lim)
        cv2.fillPoly(mask, list(np.round(pts).astype(np.int32)), 1)
    return mask.astype(bool)


def wedge_polygon(contour: ContourLines) -> np.ndarray:
    """Return the contour wedge [eta^{*1}, eta^{*2}, P1], (3, 2) pixels."""
    return np.stack([contour.eta[0], contour.eta[1], contour.p1])


def label_mask(road: np.ndarray, contour: ContourLines) -> np.ndarray:
    """Label image from an (H, W) bool road mask: 1 road, 3 / 4 sides, 5 overhead.

    The sides are split by the centre line [p_m^eta, P1]; rows above the horizon
    ``y < y_P1`` are overhead.
    """
    h, w = road.shape
    ys, xs = np.mgrid[0:h, 0:w]
    centre = np.cross(_h(contour.midpoint), _h(contour.p1))
    # Sign of the centre line at a point far to the left (x = -inf side).
    left_sign = np.sign(centre[0] * -1e6 + centre[1] * contour.p1[1] + centre[2]) or 1.0
    side = (centre[0] * xs + centre[1] * ys + centre[2]) * left_sign > 0
    mask = np.where(side, np.uint8(Label.LEFT_SIDE), np.uint8(Label.RIGHT_SIDE))
    horizon = int(np.clip(np.floor(contour.p1[1]), 0, h))
    mask[:horizon] = Label.OVERHEAD
    mask[road] = Label.PATH_FLOOR
    return mask
