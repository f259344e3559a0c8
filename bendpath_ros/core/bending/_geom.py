"""Small homogeneous-geometry helpers shared by the bending stages (private).

Points and lines are homogeneous ``(..., 3)`` float arrays (see :mod:`bendpath_ros.core.types`).
These helpers are vectorised over any leading shape and never raise on degenerate input:
parallel lines give a point at infinity (``w == 0``), coincident ones a zero vector.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def to_h(points: np.ndarray) -> np.ndarray:
    """Lift ``(..., 2)`` pixel points to homogeneous ``(..., 3)`` points with ``w = 1``."""
    points = np.asarray(points, dtype=np.float64)
    return np.concatenate([points, np.ones(points.shape[:-1] + (1,))], axis=-1)


def seg_lines(segments: np.ndarray) -> np.ndarray:
    """Homogeneous lines ``(N, 3)`` through the end points of ``(N, 4)`` segments."""
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    return np.cross(to_h(segments[:, 0:2]), to_h(segments[:, 2:4]))


def seg_mid(segments: np.ndarray) -> np.ndarray:
    """Midpoints ``(N, 2)`` of ``(N, 4)`` segments."""
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    return 0.5 * (segments[:, 0:2] + segments[:, 2:4])


def seg_len(segments: np.ndarray) -> np.ndarray:
    """Lengths ``(N,)`` of ``(N, 4)`` segments."""
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    return np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])


def meet(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection (the paper's Gamma) of homogeneous lines ``a`` and ``b``, ``(..., 3)``."""
    return np.cross(a, b)


def dehom(points: np.ndarray, far: float = 1e9) -> np.ndarray:
    """Pixel coordinates ``(..., 2)`` of homogeneous points.

    Points at (or numerically near) infinity are placed ``far`` pixels out along their
    direction, so that distances and angles computed from them stay finite.
    """
    points = np.asarray(points, dtype=np.float64)
    w = points[..., 2:3]
    xy = points[..., 0:2]
    norm = np.maximum(np.linalg.norm(xy, axis=-1, keepdims=True), _EPS)
    finite = np.abs(w) * far > norm
    safe_w = np.where(finite, w, 1.0)
    return np.where(finite, xy / safe_w, xy / norm * far)


def proxy_point(vp: np.ndarray, origin: np.ndarray, far: float = 1e7,
                orient: np.ndarray | None = None) -> np.ndarray:
    """Return a finite stand-in ``(2,)`` for a vanishing point that may lie at infinity.

    A finite ``vp`` is returned as it is.  A point at infinity with direction ``d`` becomes
    ``origin + far * d``, with ``d`` flipped to have a non-negative dot product with
    ``orient`` when given (e.g. VP3 "below", VP2 "to the right").  Angles measured from
    any image point to the proxy are then the limits of those to a finite point far out
    along ``d`` from ``origin``.
    """
    vp = np.asarray(vp, dtype=np.float64).reshape(3)
    origin = np.asarray(origin, dtype=np.float64).reshape(2)
    d = vp[:2]
    n = float(np.linalg.norm(d))
    if n < _EPS:
        return origin.copy()
    if abs(vp[2]) * far > n:
        return d / vp[2]
    d = d / n
    if orient is not None and float(np.dot(d, orient)) < 0:
        d = -d
    return origin + far * d


def wrap_pi(angle: np.ndarray) -> np.ndarray:
    """Wrap undirected angle differences into ``[-pi/2, pi/2)``."""
    return (np.asarray(angle) + np.pi / 2) % np.pi - np.pi / 2


def dir_to_h(points: np.ndarray, vp: np.ndarray) -> np.ndarray:
    """Return unit directions ``(N, 2)`` from pixel ``points`` towards homogeneous ``vp``.

    For a finite ``vp`` this is ``vp - p``; for a point at infinity the direction of the
    point itself (sign as stored).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    vp = np.asarray(vp, dtype=np.float64).reshape(3)
    d = vp[None, :2] - vp[2] * points
    if vp[2] < 0:
        d = -d
    n = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), _EPS)
    return d / n


def line_point_angle(lines: np.ndarray, through: np.ndarray, vp: np.ndarray) -> np.ndarray:
    """Angle ``(N,)`` between each line and the line joining ``through`` to ``vp``.

    ``lines`` ``(N, 3)``, ``through`` ``(N, 2)`` points on them, ``vp`` homogeneous ``(3,)``.
    Undirected, in ``[0, pi/2]``; 0 means the line passes through ``vp``.
    """
    lines = np.asarray(lines, dtype=np.float64).reshape(-1, 3)
    ldir = np.stack([lines[:, 1], -lines[:, 0]], axis=1)
    ldir /= np.maximum(np.linalg.norm(ldir, axis=1, keepdims=True), _EPS)
    vdir = dir_to_h(through, vp)
    c = np.abs(np.sum(ldir * vdir, axis=1))
    return np.arccos(np.clip(c, 0.0, 1.0))
