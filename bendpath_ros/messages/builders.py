"""Message *content* for one frame's result, independent of any ROS message library.

:mod:`bendpath_ros.nodes.outputs` turns these plain values into rclpy messages; the
split keeps every decision about what goes into a message testable without ROS.

``bendpath/surfaces`` (visualization_msgs/MarkerArray)
------------------------------------------------------
Per frame, first one ``DELETEALL`` marker (so surfaces of the previous frame vanish in
RViz), then for surface ``i`` of ``SceneUnderstanding.surfaces`` (``id = i`` in every
namespace):

======================  ==================  ==============================================
ns                      type                content
======================  ==================  ==============================================
``surface_quads``       TRIANGLE_LIST       the 3D quad (Eq. 34-53) as two triangles,
                                            label colour, alpha 0.5
``surface_outlines``    LINE_STRIP          the same quad, closed outline
``surface_labels``      TEXT_VIEW_FACING    ``"<kind> G=+2.9deg c=0.80"`` at the centroid
                                            (``c`` the path surface's probability, ``n/a``
                                            for side and overhead surfaces)
``image_polygons``      LINE_STRIP          the image polygon, points ``(u, v, 0)`` in
                                            pixels (origin top-left, v down), alpha 0 so
                                            RViz does not draw pixels as metres
======================  ==================  ==============================================

3D markers are in the input image's ``frame_id``, read as a camera *optical* frame
(REP 103 suffix ``_optical``: x right, y down, z forward), which is the paper's camera
frame of the reconstruction.  Without intrinsics the reconstruction has no metric
scale: coordinates are in units of the depth parameter D (Eq. 33), shown by RViz as
metres.  Surfaces without a 3D quad get only the ``image_polygons`` marker.  Every
marker's ``text`` holds a machine-readable summary, ``"kind=bending label=2
slope_rad=0.0510 confidence=0.80 score=0.74 support=312.0"`` (``slope_rad=nan`` when the
surface has none; ``confidence`` the measured probability that a path surface lies on the
path, ``nan`` for side and overhead surfaces; ``score`` the method's own confidence), so
programs can read each surface's slope without parsing geometry.

``bendpath/slope`` (geometry_msgs/Vector3Stamped)
-------------------------------------------------
``vector.x`` = dominant sloping gradient G (rad, positive = uphill ahead; smoothed by the
session; NaN = no evidence), ``vector.y`` = its confidence (0..1), ``vector.z`` = this
frame's raw, unsmoothed G (rad, NaN = none).  A stamped standard type that carries the
value, its confidence and the image stamp; no custom message is needed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from bendpath_ros.core.mask_calibration import surface_probability
from bendpath_ros.core.types import Label, SceneUnderstanding, Surface

# visualization_msgs/Marker constants (values fixed by the message definition).
MARKER_LINE_STRIP = 4
MARKER_TEXT_VIEW_FACING = 9
MARKER_TRIANGLE_LIST = 11
ACTION_ADD = 0
ACTION_DELETEALL = 3

#: RGB colour (0..1) of each label, used by markers and the fallback overlay.
LABEL_COLORS: dict[int, tuple[float, float, float]] = {
    Label.UNCLASSIFIED: (0.5, 0.5, 0.5),
    Label.PATH_FLOOR: (0.1, 0.8, 0.1),
    Label.BENDING_SURFACE: (1.0, 0.85, 0.0),
    Label.LEFT_SIDE: (0.9, 0.1, 0.1),
    Label.RIGHT_SIDE: (0.1, 0.3, 1.0),
    Label.OVERHEAD: (0.7, 0.2, 0.9),
}


@dataclass(frozen=True)
class MarkerContent:
    """The fields of one visualization_msgs/Marker, ROS-free.

    ``points`` is an ``(N, 3)`` float array; ``color`` RGBA 0..1; ``scale`` the Marker
    scale (line width in ``x`` for LINE_STRIP, text height in ``z`` for text).
    """

    ns: str
    id: int
    type: int
    points: np.ndarray
    color: tuple[float, float, float, float]
    scale: tuple[float, float, float]
    text: str = ''
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    action: int = ACTION_ADD


def surface_summary(surface: Surface, method: str = 'auto') -> str:
    """Return the machine-readable text of a surface (see module docstring).

    ``confidence`` is the measured probability that a path surface lies on the path
    (:func:`~bendpath_ros.core.mask_calibration.surface_probability`; ``nan`` for the side
    and overhead surfaces, which have none), ``score`` the method's own confidence it is
    read from; ``method`` the pipeline method that found it (its maps).
    """
    slope = math.nan if surface.slope_rad is None else float(surface.slope_rad)
    return (f'kind={surface.kind} label={int(surface.label)} slope_rad={slope:.4f} '
            f'confidence={_probability(surface, method):.2f} '
            f'score={float(surface.confidence):.2f} '
            f'support={float(surface.support):.1f}')


def _probability(surface: Surface, method: str) -> float:
    return surface_probability(method, surface.kind, surface.confidence)


def _confidence_text(surface: Surface, method: str) -> str:
    p = _probability(surface, method)
    return f'c={p:.2f}' if math.isfinite(p) else 'c=n/a'


def _finite(points: np.ndarray | None, shape1: int) -> np.ndarray | None:
    if points is None:
        return None
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != shape1 or len(arr) < 2 or \
            not np.isfinite(arr).all():
        return None
    return arr


def surface_markers(scene: SceneUnderstanding, line_width: float = 0.02,
                    text_height: float = 0.08) -> list[MarkerContent]:
    """Return the markers of ``bendpath/surfaces`` for one frame, DELETEALL first.

    Parameters
    ----------
    scene : SceneUnderstanding
    line_width : float
        Outline width, units of D.
    text_height : float
        Label text height, units of D.
    """
    out = [MarkerContent('', 0, MARKER_LINE_STRIP, np.zeros((0, 3)), (0, 0, 0, 0),
                         (1.0, 1.0, 1.0), action=ACTION_DELETEALL)]
    for i, surface in enumerate(scene.surfaces):
        rgb = LABEL_COLORS.get(int(surface.label), LABEL_COLORS[Label.UNCLASSIFIED])
        summary = surface_summary(surface, scene.method)
        quad = _finite(surface.quad_3d, 3)
        if quad is not None and len(quad) >= 3:
            fan = np.array([[0, k, k + 1] for k in range(1, len(quad) - 1)]).reshape(-1)
            out.append(MarkerContent('surface_quads', i, MARKER_TRIANGLE_LIST, quad[fan],
                                     (*rgb, 0.5), (1.0, 1.0, 1.0), summary))
            out.append(MarkerContent('surface_outlines', i, MARKER_LINE_STRIP,
                                     np.vstack([quad, quad[:1]]), (*rgb, 1.0),
                                     (line_width, 0.0, 0.0), summary))
            slope = surface.slope_rad
            slope_txt = 'G=n/a' if slope is None or not math.isfinite(slope) else \
                f'G={math.degrees(slope):+.1f}deg'
            out.append(MarkerContent(
                'surface_labels', i, MARKER_TEXT_VIEW_FACING, np.zeros((0, 3)),
                (1.0, 1.0, 1.0, 1.0), (0.0, 0.0, text_height),
                f'{surface.kind} {slope_txt} {_confidence_text(surface, scene.method)}',
                tuple(float(v) for v in quad.mean(axis=0))))
        poly = _finite(surface.polygon, 2)
        if poly is not None:
            pts = np.zeros((len(poly) + 1, 3))
            pts[:-1, :2] = poly
            pts[-1, :2] = poly[0]
            out.append(MarkerContent('image_polygons', i, MARKER_LINE_STRIP, pts,
                                     (*rgb, 0.0), (1.0, 0.0, 0.0), summary))
    return out


def slope_vector(slope_rad: float | None, confidence: float,
                 raw_slope_rad: float | None) -> tuple[float, float, float]:
    """Return ``(x, y, z)`` of the ``bendpath/slope`` Vector3Stamped (module docstring)."""
    def num(v):
        return math.nan if v is None or not math.isfinite(float(v)) else float(v)
    conf = float(confidence) if confidence is not None and math.isfinite(confidence) else 0.0
    return num(slope_rad), min(max(conf, 0.0), 1.0), num(raw_slope_rad)


def label_overlay(image: np.ndarray, mask: np.ndarray, alpha: float = 0.45) -> np.ndarray:
    """Blend label colours over an image: the overlay when ``core.render`` is missing.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8 / uint16 array (grey or BGR)
    mask : (H, W) uint8 label ids
    alpha : float
        Weight of the label colour on labelled pixels (0 = image only).

    Returns
    -------
    (H, W, 3) uint8 BGR
    """
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    bgr = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image
    lut = np.zeros((256, 3), np.uint8)
    for label, rgb in LABEL_COLORS.items():
        lut[int(label)] = [int(255 * c) for c in rgb[::-1]]
    colours = lut[mask]
    blended = cv2.addWeighted(bgr, 1.0 - alpha, colours, alpha, 0.0)
    return np.where((mask > 0)[:, :, None], blended, bgr)
