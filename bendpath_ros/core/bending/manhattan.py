"""Manhattan surfaces (floor, left, right, overhead) from Manhattan angle projections.

Sec. 3.1 and 3.5 of the bending-path paper: "a Manhattan rectangular surface can be
reshaped by the Manhattan angle projection and LVP", and the scene is understood as the
Manhattan planes plus the bending surfaces (Fig. 6).  The paper gives no formula for
the Manhattan part (it cites [8, 31]); this module implements the standard layout reading
of those references with the MVP as the apex:

- a Manhattan projection of an MVP line and a VP2 line is horizontal: below the horizon
  (the line through MVP and VP2) it is **floor**, above it **overhead**;
- one of an MVP line and a VP3 line is a vertical wall parallel to the path: **left**
  when its corner is left of the vertical vanishing line through MVP and VP3, else
  **right**.

Each surface is the wedge of rays from the MVP spanning its corners' directions (robust
quantiles :attr:`ManhattanConfig.quantile`), cut by the horizon: the floor wedge runs
from the horizon down to the image border, the overhead one up, a side wall's wedge lies
between the floor wedge and its outermost corner.  A surface needs at least
:attr:`ManhattanConfig.min_corners` corners.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from bendpath_ros.core.bending import _geom as g
from bendpath_ros.core.types import Label, Surface

KIND_LABEL = {'floor': Label.PATH_FLOOR, 'left': Label.LEFT_SIDE, 'right': Label.RIGHT_SIDE,
              'overhead': Label.OVERHEAD, 'bending': Label.BENDING_SURFACE}


@dataclass(frozen=True)
class ManhattanConfig:
    """Parameters of the Manhattan surfaces."""

    min_corners: int = field(default=3, metadata={
        'description': 'Manhattan corners a surface needs', 'range': (1, 1000)})
    quantile: float = field(default=0.05, metadata={
        'description': 'angular extent of a surface = [q, 1-q] quantiles of its corners '
                       'seen from the MVP',
        'range': (0.0, 0.5)})
    full_confidence_corners: int = field(default=12, metadata={
        'description': 'corners for confidence 1', 'range': (1, 10000)})


def ray_polygon(apex: np.ndarray, a0: float, a1: float, image_shape: tuple[int, int]
                 ) -> np.ndarray:
    """Polygon ``(P, 2)`` of the wedge of directions ``[a0, a1]`` (rad) from ``apex``.

    The wedge is closed far outside the image and clipped to it by the caller's
    rasterisation; directions are atan2 angles in image coordinates (y down).
    """
    h, w = image_shape
    far = 4.0 * (h + w)
    if a1 < a0:
        a1 += 2 * np.pi
    n = max(2, int(np.ceil((a1 - a0) / np.deg2rad(10.0))) + 1)
    t = np.linspace(a0, a1, n)
    arc = apex[None, :] + far * np.stack([np.cos(t), np.sin(t)], axis=1)
    return np.concatenate([apex[None, :], arc], axis=0)


def clip_polygon(poly: np.ndarray, image_shape: tuple[int, int]) -> np.ndarray:
    """Clip a convex polygon ``(P, 2)`` to the image rectangle (Sutherland-Hodgman)."""
    h, w = image_shape
    out = [tuple(p) for p in poly]
    for axis, bound, keep_less in ((0, -0.5, False), (0, w - 0.5, True), (1, -0.5, False),
                                   (1, h - 0.5, True)):
        src, out = out, []
        if not src:
            break
        for k in range(len(src)):
            p, q = np.array(src[k - 1]), np.array(src[k])
            pin = p[axis] <= bound if keep_less else p[axis] >= bound
            qin = q[axis] <= bound if keep_less else q[axis] >= bound
            if qin != pin:
                t = (bound - p[axis]) / (q[axis] - p[axis])
                out.append(tuple(p + t * (q - p)))
            if qin:
                out.append(tuple(q))
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def manhattan_surfaces(corner: np.ndarray, first_vp: np.ndarray, second_vp: np.ndarray,
                       manhattan: np.ndarray, mvp: np.ndarray, vp2: np.ndarray,
                       vp3: np.ndarray, image_shape: tuple[int, int],
                       support: np.ndarray | None = None,
                       config: ManhattanConfig | None = None,
                       floor_points: np.ndarray | None = None) -> list[Surface]:
    """Floor, left, right and overhead surfaces from the Manhattan angle projections.

    Parameters
    ----------
    corner : (M, 2) corners of the angle projections.
    first_vp, second_vp : (M,) LVP codes of their lines (0 MVP, 1 VP2, 2 VP3, -1).
    manhattan : (M,) bool.
    mvp, vp2, vp3 : (3,) homogeneous layout vanishing points.
    image_shape : (H, W)
    support : (M,) summed line length of each projection (pixels), optional.
    config : ManhattanConfig, optional
    floor_points : (K, 2) array, optional
        Extra floor evidence: end points of VP2 segments that cross the vertical
        vanishing line below the horizon (transverse boards spanning the path; their ends
        lie on its edges).  The plank ends meet the path edges in T-junctions, which are
        no angle projections, so without them a plank path often has too few floor
        corners.  They join the floor corners in the angular extent.

    Returns
    -------
    list of Surface
        Kinds ``'floor'``, ``'left'``, ``'right'``, ``'overhead'`` (those with enough
        corners), image polygons clipped to the image, no slope, no 3D quad yet.
    """
    cfg = config or ManhattanConfig()
    corner = np.asarray(corner, dtype=np.float64).reshape(-1, 2)
    man = np.asarray(manhattan, bool).reshape(-1)
    first_vp = np.asarray(first_vp).reshape(-1)
    second_vp = np.asarray(second_vp).reshape(-1)
    sup = np.ones(corner.shape[0]) if support is None else np.asarray(support, float)
    extra = np.zeros((0, 2)) if floor_points is None else \
        np.asarray(floor_points, dtype=np.float64).reshape(-1, 2)
    if extra.shape[0]:
        # Extra floor evidence enters as MVP-VP2 "corners" of unit support.
        corner = np.concatenate([corner, extra])
        man = np.concatenate([man, np.ones(extra.shape[0], bool)])
        first_vp = np.concatenate([first_vp, np.zeros(extra.shape[0], first_vp.dtype)])
        second_vp = np.concatenate([second_vp, np.ones(extra.shape[0], second_vp.dtype)])
        sup = np.concatenate([sup, np.ones(extra.shape[0])])
    if corner.shape[0] == 0 or not man.any():
        return []
    lo = np.minimum(first_vp, second_vp)
    hi = np.maximum(first_vp, second_vp)
    horiz = man & (lo == 0) & (hi == 1)
    wall = man & (lo == 0) & (hi == 2)
    apex = g.proxy_point(mvp, np.array([image_shape[1] / 2, image_shape[0] / 2]))
    # Horizon through MVP and VP2; "below" = the side of VP3 when VP3 is below, else +y.
    hline = np.cross(np.append(apex, 1.0), np.asarray(vp2, float))
    if np.linalg.norm(hline[:2]) < 1e-12:
        hline = np.array([0.0, 1.0, -apex[1]])
    hline = hline / np.linalg.norm(hline[:2])
    if hline[1] < 0:
        hline = -hline                       # positive side = image below the horizon
    below = corner @ hline[:2] + hline[2] > 0
    v3 = g.proxy_point(vp3, apex, orient=np.array([0.0, 1.0]))
    vline = np.cross(np.append(apex, 1.0), np.append(v3, 1.0))
    if np.linalg.norm(vline[:2]) < 1e-12:
        vline = np.array([1.0, 0.0, -apex[0]])
    vline = vline / np.linalg.norm(vline[:2])
    if vline[0] < 0:
        vline = -vline                       # positive side = right of the vertical line
    right = corner @ vline[:2] + vline[2] > 0
    ang = np.arctan2(corner[:, 1] - apex[1], corner[:, 0] - apex[0])
    h_dir = np.arctan2(-hline[0], hline[1])  # direction along the horizon, towards +x
    surfaces: list[Surface] = []

    def extent(sel):
        a = ang[sel]
        ref = np.arctan2(np.sin(a).mean(), np.cos(a).mean())
        rel = (a - ref + np.pi) % (2 * np.pi) - np.pi
        q0, q1 = np.quantile(rel, [cfg.quantile, 1 - cfg.quantile])
        return ref + q0, ref + q1

    def add(kind, sel, a0, a1):
        poly = clip_polygon(ray_polygon(apex, a0, a1, image_shape), image_shape)
        if poly.shape[0] < 3:
            return
        n = int(sel.sum())
        surfaces.append(Surface(kind=kind, label=KIND_LABEL[kind], polygon=poly,
                                support=float(sup[sel].sum()),
                                confidence=min(1.0, n / cfg.full_confidence_corners)))

    floor = horiz & below
    floor_ext = None
    if floor.sum() >= cfg.min_corners:
        a0, a1 = extent(floor)
        a0 = max(a0, h_dir)                  # never above the horizon
        a1 = min(a1, h_dir + np.pi)
        if a1 > a0:
            floor_ext = (a0, a1)
            add('floor', floor, a0, a1)
    over = horiz & ~below
    if over.sum() >= cfg.min_corners:
        a0, a1 = extent(over)
        add('overhead', over, max(a0, h_dir - np.pi), min(a1, h_dir))
    for kind, sel in (('left', wall & ~right), ('right', wall & right)):
        if sel.sum() < cfg.min_corners:
            continue
        a0, a1 = extent(sel)
        if floor_ext is not None:
            if kind == 'right':
                a1 = min(a1, floor_ext[0])
            else:
                a0 = max(a0, floor_ext[1])
        if a1 > a0:
            add(kind, sel, a0, a1)
    return surfaces


def paint(surfaces, image_shape: tuple[int, int]) -> np.ndarray:
    """Label mask ``(H, W)`` uint8 of surfaces, painted in order (later ones on top)."""
    mask = np.zeros(image_shape, dtype=np.uint8)
    for s in surfaces:
        poly = np.asarray(s.polygon, dtype=np.float64)
        if poly.shape[0] < 3 or not np.all(np.isfinite(poly)):
            continue
        pts = np.round(np.clip(poly, -4 * max(image_shape), 4 * max(image_shape)))
        cv2.fillPoly(mask, [pts.astype(np.int32)], int(s.label))
    return mask
