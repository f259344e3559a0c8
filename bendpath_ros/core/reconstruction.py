"""3D reconstruction of bending and Manhattan surfaces (Sec. 3.7, Eq. 34-53).

For the two angle projections ``A_1, A_2`` of a bending surface (its sub-cluster-pair):

1. ``zeta_s, zeta_n`` (Eq. 34-37): the end of ``line_s`` / ``line_n`` away from the corner.
   Eq. 34 as printed divides ``2 p_m + l (p_m - p_c)`` by ``2 |p_m - p_c|``, which is not
   a point; the geometric reading implemented is ``p_m + (l / 2) (p_m - p_c) / |p_m - p_c|``
   (the midpoint moved half a length away from the corner: the far end point).
2. ``zeta`` (Eq. 38-39): ``Gamma([zeta_n, VP2], [zeta_s, Psi])``, the fourth vertex.
3. ``[X, Y] = [p_c; zeta_s; zeta; zeta_n]`` (Eq. 40-41).
4. Depths (Eq. 42-45) from the vertical distance to the MVP, with ``y`` measured from the
   image centre (y down) so that ``|(y_M - y) / (y_M - H/2)|`` runs from 0 at the MVP to
   1 at the bottom border (``y_M + H/2`` likewise to the top border).  The printed
   ``k = 1, 2`` case ``D (1 + frac)`` makes the lowest (nearest) vertex the deepest; we
   use the ``k = 3, 4`` form ``D (1 - frac)`` for all clusters, so depth falls from ``D``
   at the horizon towards 0 at the border, above and below the MVP alike.
5. ``R_hat`` (Eq. 46-47): the rectangle ``[min X, max X] x {min Y} x [z_xi, z_eps]``.
6. Rotation (Eq. 48-53): ``rho = atan(x_M / D)`` about y, ``rho^{B_k} = G`` (Eq. 49)
   about x, applied about the quad's centre to row vectors, ``R* = (R - c) Lambda + c``.
   The paper's frame has y down, where the printed ``Rx(G)`` would lower the far edge of
   an up-slope; we apply ``Rx(-G)`` so that an up-slope's far edge rises (tested).

Units: X and Y are pixel offsets from the image centre divided by ``D`` and Z is
``z_hat / D``, i.e. everything in units of the maximum depth ``D`` (pixels), the frame of
:attr:`bendpath_ros.core.types.Surface.quad_3d` (x right, y down, z forward).

Manhattan surfaces get the same depth model: the floor and overhead a horizontal
rectangle, the side walls a vertical one at their outer x, all rotated by ``rho`` only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bendpath_ros.core.bending import _geom as g


@dataclass(frozen=True)
class ReconstructionInput:
    """The two angle projections of one bending surface, pixels.

    Attributes
    ----------
    corner : (2, 2) ``p_c`` of ``A_1`` and ``A_2``.
    seg_s, seg_n : (2, 4) ``line_s`` and ``line_n`` segments of ``A_1`` and ``A_2``.
    psi : (3,) homogeneous vanishing point of the surface (Eq. 32).
    cluster : int, ``k`` of ``B_k``.
    slope_rad : float, ``G`` (Eq. 33).
    """

    corner: np.ndarray
    seg_s: np.ndarray
    seg_n: np.ndarray
    psi: np.ndarray
    cluster: int
    slope_rad: float


def far_end(segments: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """Eq. 34-37 ``zeta``: end point ``(N, 2)`` of each segment away from its corner."""
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    corner = np.asarray(corner, dtype=np.float64).reshape(-1, 2)
    pm = g.seg_mid(segments)
    length = g.seg_len(segments)
    d = pm - corner
    n = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return pm + 0.5 * length[:, None] * d / n


def surface_vertices(inp: ReconstructionInput, vp2: np.ndarray) -> np.ndarray:
    """Eq. 34-41: image vertices ``(2, 4, 2)`` ``[p_c, zeta_s, zeta, zeta_n]`` of A_1, A_2."""
    zs = far_end(inp.seg_s, inp.corner)
    zn = far_end(inp.seg_n, inp.corner)
    l1 = np.cross(g.to_h(zn), np.broadcast_to(np.asarray(vp2, float), (2, 3)))
    l2 = np.cross(g.to_h(zs), np.broadcast_to(np.asarray(inp.psi, float), (2, 3)))
    z = g.dehom(g.meet(l1, l2), far=1e6)
    return np.stack([inp.corner, zs, z, zn], axis=1)


def depths(y_values: np.ndarray, y_m: float, image_h: int, depth_d: float
           ) -> tuple[float, float]:
    """Eq. 42-45 (reading in the module docstring): ``(z_eps, z_xi)`` of one vertex set.

    ``y_values``: image y of the vertices (pixels, top-left origin); ``y_m``: MVP y.
    ``z_eps`` belongs to the vertex farthest from the MVP (nearest the camera).
    """
    c = (image_h - 1) / 2.0
    ym = float(np.clip(y_m - c, -0.49 * image_h, 0.49 * image_h))
    y = np.asarray(y_values, dtype=np.float64) - c
    below = float(np.mean(y)) >= ym
    den = abs(ym - image_h / 2.0) if below else abs(ym + image_h / 2.0)
    far_y = np.max(y) if below else np.min(y)
    near_y = np.min(y) if below else np.max(y)
    frac_eps = min(abs(ym - far_y) / den, 1.0)
    frac_xi = min(abs(ym - near_y) / den, 1.0)
    return depth_d * (1.0 - frac_eps), depth_d * (1.0 - frac_xi)


def rotation(rho: float, rho_k: float) -> np.ndarray:
    """Eq. 50-51: ``Lambda = Rx(rho_k) Ry(rho)`` (3, 3), for row vectors."""
    cx, sx = np.cos(rho_k), np.sin(rho_k)
    cy, sy = np.cos(rho), np.sin(rho)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, -sy], [0, 1, 0], [sy, 0, cy]])
    return rx @ ry


def _rotate_about_centre(quad: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Eq. 52-53: ``(R - c) Lambda + c`` for a ``(4, 3)`` quad."""
    c = quad.mean(axis=0, keepdims=True)
    return (quad - c) @ lam + c


def bending_quads(inp: ReconstructionInput, vp2: np.ndarray, mvp: np.ndarray,
                  image_shape: tuple[int, int], depth_d: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 34-53 for one bending surface.

    Returns
    -------
    quads : (2, 4, 3) ``R*^{B_k,1}`` and ``R*^{B_k,2}`` in units of ``D``.
    image_vertices : (2, 4, 2) the vertices of Eq. 40-41.
    """
    h, w = image_shape
    verts = surface_vertices(inp, vp2)
    m = g.dehom(np.asarray(mvp, float).reshape(1, 3), far=1e6)[0]
    rho = float(np.arctan((m[0] - (w - 1) / 2.0) / depth_d))          # Eq. 48
    lam = rotation(rho, -float(inp.slope_rad))                          # Eq. 49-51
    quads = []
    for v in verts:
        z_eps, z_xi = depths(v[:, 1], m[1], h, depth_d)
        x0, x1 = (np.min(v[:, 0]) - (w - 1) / 2.0), (np.max(v[:, 0]) - (w - 1) / 2.0)
        y0 = np.min(v[:, 1]) - (h - 1) / 2.0
        r = np.array([[x0, y0, z_eps], [x0, y0, z_xi], [x1, y0, z_xi], [x1, y0, z_eps]])
        quads.append(_rotate_about_centre(r, lam) / depth_d)            # Eq. 46-47, 52-53
    return np.stack(quads), verts


def manhattan_quad(kind: str, polygon: np.ndarray, mvp: np.ndarray,
                   image_shape: tuple[int, int], depth_d: float) -> np.ndarray | None:
    """3D quad ``(4, 3)`` (units of ``D``) of a Manhattan surface's image polygon."""
    poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    if poly.shape[0] < 3:
        return None
    h, w = image_shape
    m = g.dehom(np.asarray(mvp, float).reshape(1, 3), far=1e6)[0]
    rho = float(np.arctan((m[0] - (w - 1) / 2.0) / depth_d))
    z_eps, z_xi = depths(poly[:, 1], m[1], h, depth_d)
    x = poly[:, 0] - (w - 1) / 2.0
    y = poly[:, 1] - (h - 1) / 2.0
    x0, x1, y0, y1 = x.min(), x.max(), y.min(), y.max()
    if kind in ('floor', 'bending', 'road'):
        r = np.array([[x0, y1, z_eps], [x0, y1, z_xi], [x1, y1, z_xi], [x1, y1, z_eps]])
    elif kind == 'overhead':
        r = np.array([[x0, y0, z_eps], [x0, y0, z_xi], [x1, y0, z_xi], [x1, y0, z_eps]])
    else:
        xs = x0 if kind == 'left' else x1
        r = np.array([[xs, y1, z_eps], [xs, y1, z_xi], [xs, y0, z_xi], [xs, y0, z_eps]])
    return _rotate_about_centre(r, rotation(rho, 0.0)) / depth_d


def tilt_quad(quad: np.ndarray, slope_rad: float) -> np.ndarray:
    """Rotate a horizontal ``(4, 3)`` quad about its centre by the slope (Eq. 49-53).

    Same convention as :func:`bending_quads`: ``Rx(-G)`` in the y-down frame, so that an
    up-slope's far edge rises.
    """
    return _rotate_about_centre(np.asarray(quad, dtype=np.float64), rotation(0.0, -slope_rad))
