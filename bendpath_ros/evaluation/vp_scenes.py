"""Synthetic pinhole renderings of Manhattan scenes with known vanishing points.

Used by the geometry tests and by ``bendpath bench`` (generated images).  A scene is a set
of planar polygons whose edges follow the three world axes: a corridor (floor, ceiling,
two walls, a back wall, rectangles on them), boxes standing on a floor, or a single tiled
floor plane.  The camera is ``x_c = R (X - C)`` with the camera frame x right, y down,
z forward, intrinsics ``K = [[f, 0, cx], [0, f, cy], [0, 0, 1]]`` and the principal point
at the pixel centre ``((W - 1) / 2, (H - 1) / 2)``.  The ground-truth vanishing point of
world axis k is ``K R e_k`` (homogeneous, ``w == 0`` when the axis is parallel to the image
plane).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ['ManhattanScene', 'rotation', 'render_scene', 'ground_truth_vps']


@dataclass(frozen=True)
class ManhattanScene:
    """A rendered scene with its ground truth.

    ``image`` (H, W, 3) uint8 BGR; ``vps`` (3, 3) homogeneous pixel vanishing points of the
    world x (horizontal), y (vertical) and z (depth) axes; ``focal`` and ``rotation``
    (3, 3) of the camera.
    """

    image: np.ndarray
    vps: np.ndarray
    focal: float
    rotation: np.ndarray


def rotation(yaw_deg: float = 0.0, pitch_deg: float = 0.0, roll_deg: float = 0.0) -> np.ndarray:
    """Camera rotation ``R = Rz(roll) Rx(pitch) Ry(yaw)`` (camera from world), degrees."""
    y, p, r = np.radians([yaw_deg, pitch_deg, roll_deg])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return rz @ rx @ ry


def ground_truth_vps(rot: np.ndarray, focal: float, width: int, height: int) -> np.ndarray:
    """Return ``K R e_k`` for k = x, y, z as (3, 3) rows, finite ones scaled to ``w == 1``."""
    k = np.array([[focal, 0, (width - 1) / 2.0], [0, focal, (height - 1) / 2.0], [0, 0, 1]])
    v = (k @ rot).T.copy()
    for i in range(3):
        if abs(v[i, 2]) > 1e-9 * np.linalg.norm(v[i, :2]):
            v[i] /= v[i, 2]
        else:
            v[i, 2] = 0.0
            v[i, :2] /= np.linalg.norm(v[i, :2])
    return v


def _clip_near(poly: np.ndarray, near: float) -> np.ndarray:
    """Sutherland-Hodgman clip of a camera-frame polygon (P, 3) against ``z >= near``."""
    out = []
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        ina, inb = a[2] >= near, b[2] >= near
        if ina:
            out.append(a)
        if ina != inb:
            t = (near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out).reshape(-1, 3)


def _rect(axis: int, value: float, lo: tuple[float, float], hi: tuple[float, float]):
    """World rectangle on the plane ``X[axis] == value`` spanning lo..hi in the other axes."""
    others = [i for i in range(3) if i != axis]
    pts = []
    for u, v in ((lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])):
        p = np.zeros(3)
        p[axis] = value
        p[others[0]], p[others[1]] = u, v
        pts.append(p)
    return np.array(pts)


def _corridor(rng: np.random.Generator):
    polys = []
    depth = 30.0
    polys.append((_rect(1, 1.0, (-1.5, 0.0), (1.5, depth)), 90))    # floor (y down = +1)
    polys.append((_rect(1, -1.5, (-1.5, 0.0), (1.5, depth)), 200))  # ceiling
    polys.append((_rect(0, -1.5, (-1.5, 0.0), (1.0, depth)), 150))  # left wall
    polys.append((_rect(0, 1.5, (-1.5, 0.0), (1.0, depth)), 120))   # right wall
    polys.append((_rect(2, depth, (-1.5, -1.5), (1.5, 1.0)), 60))   # back wall
    for _ in range(40):
        wall = rng.integers(0, 3)
        z0 = rng.uniform(1.5, depth - 4)
        z1 = z0 + rng.uniform(0.5, 3.0)
        if wall < 2:
            y0 = rng.uniform(-1.3, 0.3)
            y1 = y0 + rng.uniform(0.2, 0.9)
            x = -1.5 + 1e-3 if wall == 0 else 1.5 - 1e-3
            polys.append((_rect(0, x, (y0, z0), (min(y1, 0.95), z1)), int(rng.integers(0, 256))))
        else:
            x0 = rng.uniform(-1.4, 0.8)
            polys.append((_rect(1, 1.0 - 1e-3, (x0, z0), (x0 + rng.uniform(0.2, 0.6), z1)),
                          int(rng.integers(0, 256))))
    return polys


def _boxes(rng: np.random.Generator, cam: np.ndarray):
    polys = [(_rect(1, 1.0, (-60.0, 0.5), (60.0, 80.0)), 110)]
    for i in range(-6, 6):
        for j in range(2, 10):
            if (i + j) % 2:
                polys.append((_rect(1, 1.0 - 1e-3, (i * 1.5, j * 1.5), (i * 1.5 + 1.5,
                                                                       j * 1.5 + 1.5)), 80))
    boxes = []
    for _ in range(10):
        cx, cz = rng.uniform(-4, 4), rng.uniform(4, 16)
        sx, sy, sz = rng.uniform(0.5, 2.0), rng.uniform(0.5, 2.5), rng.uniform(0.5, 2.0)
        boxes.append((cz, cx, sx, sy, sz))
    for cz, cx, sx, sy, sz in sorted(boxes, reverse=True):
        x0, x1, y0, y1, z0, z1 = cx - sx / 2, cx + sx / 2, 1.0 - sy, 1.0, cz - sz / 2, cz + sz / 2
        shade = int(rng.integers(40, 220))
        faces = [(_rect(0, x0, (y0, z0), (y1, z1)), (shade + 40) % 256, (-1, 0, 0)),
                 (_rect(0, x1, (y0, z0), (y1, z1)), (shade + 80) % 256, (1, 0, 0)),
                 (_rect(1, y0, (x0, z0), (x1, z1)), (shade + 120) % 256, (0, -1, 0)),
                 (_rect(2, z0, (x0, y0), (x1, y1)), shade, (0, 0, -1))]
        # back-face culling: only faces whose outward normal points to the camera
        faces = [(pts, sh) for pts, sh, nrm in faces
                 if np.dot(nrm, cam - pts.mean(axis=0)) > 0]
        polys.extend(faces)
    return polys


def _plane(rng: np.random.Generator):
    polys = []
    for i in range(-6, 6):
        for j in range(1, 30):
            polys.append((_rect(1, 1.0, (i * 0.8, j * 0.8), (i * 0.8 + 0.8, j * 0.8 + 0.8)),
                          60 + 120 * ((i + j) % 2) + int(rng.integers(0, 20))))
    return polys


def render_scene(kind: str = 'corridor', width: int = 640, height: int = 480,
                 focal: float = 600.0, rot: np.ndarray | None = None, seed: int = 0,
                 noise: float = 2.0) -> ManhattanScene:
    """Render a Manhattan scene with known vanishing points.

    Parameters
    ----------
    kind : {'corridor', 'boxes', 'plane'}
    width, height : int
    focal : float
        Focal length, pixels.
    rot : (3, 3) array, optional
        Camera rotation (camera from world); default a slight yaw and pitch.
    seed : int
        Seed of the scene layout and of the sensor noise.
    noise : float
        Standard deviation of additive Gaussian noise, grey levels.

    Returns
    -------
    ManhattanScene
    """
    rng = np.random.default_rng(seed)
    rot = rotation(8.0, -4.0, 2.0) if rot is None else np.asarray(rot, float)
    cam = np.array([0.0, 0.0, 0.0]) if kind != 'boxes' else np.array([0.0, -0.5, 0.0])
    if kind == 'boxes':
        polys = _boxes(rng, cam)
    elif kind in ('corridor', 'plane'):
        polys = _corridor(rng) if kind == 'corridor' else _plane(rng)
    else:
        raise ValueError(f'unknown scene kind {kind!r}')
    k = np.array([[focal, 0, (width - 1) / 2.0], [0, focal, (height - 1) / 2.0], [0, 0, 1]])
    img = np.full((height, width), 128, np.uint8)
    for pts, shade in polys:
        pc = (rot @ (pts - cam).T).T
        pc = _clip_near(pc, 0.05)
        if len(pc) < 3:
            continue
        uv = (k @ pc.T).T
        uv = uv[:, :2] / uv[:, 2:3]
        uv = np.clip(uv, -1e5, 1e5)
        cv2.fillPoly(img, [np.round(uv * 16).astype(np.int32)], int(shade), cv2.LINE_AA,
                     shift=4)
    if noise > 0:
        img = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
    bgr = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    return ManhattanScene(image=bgr, vps=ground_truth_vps(rot, focal, width, height),
                          focal=float(focal), rotation=rot)
