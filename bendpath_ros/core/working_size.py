"""Working size: a soft frame processed at the resolution its detail actually has.

Beyond both papers.  Several stages measure in pixels of the frame they are given: the
path outline's edge trackers and width profile, the refit of the segments to the edges,
the posts and the skyline.  A camera whose pixels outnumber its detail -- a sensor read out
at twice the resolution its optics or its compression resolve, a driver that upscales, a
digital zoom -- gives edges spread over twice the pixels, and those stages lose them: the
slope set's frames and our generator's, upsampled by 2, had the slope advice right on
markedly fewer frames than the same frames at their own size, with dangerous errors among
them (docs/experiments.md, session 22, "Working size").  A sharp frame of the same size
does as well as or better than at half its size, so only soft ones are reduced.

:func:`softness_ratio` compares the frame's finest octave of detail with the next one:
the mean squared difference between the frame and its halved-then-restored copy, over the
same measure of the halved frame.  Natural images have about as much detail per octave
(the real sets' frames 0.31-1.28, the generator's at 640x480 to 1920x1080 0.64-1.78); a
frame upsampled by 2 has almost none in its finest octave (0.09-0.23).  Rendered frames
can be soft at their own size too (the independent renderer's 640x480 frames go down to
0.19), which is why a frame is only halved where the half keeps the size the stages are
scaled for: :func:`working_scale` halves a frame whose ratio is below ``soft_ratio`` as
long as its longer side stays at least ``min_side``, so frames below 1280 px are never
reduced and pay nothing.

:func:`to_working` resizes the frame (area interpolation), the static-region mask and a
known focal length; :func:`to_camera` maps the result back to the camera's pixels.  The
principal point stays the image centre in both frames (the pipeline assumes it there);
points map by the pixel-centre convention ``x = (x' + 0.5) / s - 0.5``.  The 3D quads are
in units of the depth parameter D and the slopes are angles: neither changes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from bendpath_ros.core._config import param
from bendpath_ros.core.lines import affine_points, affine_segments, prepare_grey
from bendpath_ros.core.roll import map_vanishing
from bendpath_ros.core.types import SceneUnderstanding, Surface

__all__ = ['WorkingSizeConfig', 'softness_ratio', 'working_scale', 'to_working', 'to_camera']

#: dtypes ``cv2.resize`` takes as they are; any other numeric image is resized as float32.
_RESIZABLE = (np.uint8, np.uint16, np.int16, np.float32, np.float64)


@dataclass(frozen=True)
class WorkingSizeConfig:
    """Parameters of :func:`working_scale`."""

    enabled: bool = param(True, 'process a soft frame (one with little detail in its finest '
                                'octave) at half its size')
    soft_ratio: float = param(0.25, "a frame is soft when its finest octave's detail is below "
                                   "this fraction of the next octave's", 0.0, 1.0)
    min_side: int = param(640, 'a frame is only halved while its longer side stays at least '
                               'this (px)', 32, 100_000)


def _octave_energy(grey: np.ndarray) -> tuple[float, np.ndarray]:
    """Mean squared detail lost by halving ``grey`` (float32) and restoring it; the half."""
    h, w = grey.shape
    half = cv2.resize(grey, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    back = cv2.resize(half, (w, h), interpolation=cv2.INTER_LINEAR)
    return float(cv2.norm(grey, back, cv2.NORM_L2SQR)) / float(h * w), half


def softness_ratio(image: np.ndarray) -> float:
    """Return the finest octave's detail over the next octave's (about 1 sharp, << 1 soft).

    ``image`` any image :func:`~bendpath_ros.core.lines.prepare_grey` takes, at least 8x8
    pixels (smaller, or a frame without any detail: 1.0).
    """
    grey = np.asarray(image)
    grey = grey if grey.dtype == np.float32 and grey.ndim == 2 else prepare_grey(
        grey).astype(np.float32)
    if min(grey.shape) < 8:
        return 1.0
    fine, half = _octave_energy(grey)
    coarse, _ = _octave_energy(half)
    return fine / coarse if coarse > 1e-6 else 1.0


def working_scale(image: np.ndarray, config: WorkingSizeConfig | None = None
                  ) -> tuple[float, float]:
    """Return ``(sx, sy)``, working pixels per camera pixel along x and y (1, 1: unscaled).

    Halved (at most twice) while the frame is soft (:func:`softness_ratio` below
    ``soft_ratio``) and its longer side stays at least ``min_side``.  The ratio is
    measured on the middle half of the rows and columns (a quarter of the pixels: about
    2 ms at 1920x1080): softness is the camera's, the same over the frame.
    """
    cfg = config or WorkingSizeConfig()
    img = np.asarray(image)
    h, w = int(img.shape[0]), int(img.shape[1])
    if not cfg.enabled or max(h, w) < 2 * cfg.min_side:
        return 1.0, 1.0
    grey = prepare_grey(img[h // 4:h - h // 4, w // 4:w - w // 4]).astype(np.float32)
    wh, ww = h, w
    for _ in range(2):
        if max(wh, ww) < 2 * cfg.min_side or softness_ratio(grey) >= cfg.soft_ratio:
            break
        wh, ww = wh // 2, ww // 2
        grey = cv2.resize(grey, (grey.shape[1] // 2, grey.shape[0] // 2),
                          interpolation=cv2.INTER_AREA)
    return (ww / w, wh / h) if (wh, ww) != (h, w) else (1.0, 1.0)


def to_working(image: np.ndarray, exclude: np.ndarray | None, focal_px: float,
               scale: tuple[float, float]
               ) -> tuple[np.ndarray, np.ndarray | None, float]:
    """Return the image, the static-region mask and the known focal length at ``scale``.

    ``focal_px`` <= 0 (unknown) stays as it is; a known one scales with the width.
    """
    img = np.asarray(image)
    h, w = img.shape[:2]
    size = (max(int(round(w * scale[0])), 1), max(int(round(h * scale[1])), 1))
    src = img if img.dtype in _RESIZABLE else img.astype(np.float32)
    small = cv2.resize(np.ascontiguousarray(src), size, interpolation=cv2.INTER_AREA)
    if img.ndim == 3 and small.ndim == 2:
        small = small[:, :, None]
    ex = None
    if exclude is not None:
        ex = cv2.resize(np.asarray(exclude, np.uint8), size,
                        interpolation=cv2.INTER_NEAREST).astype(bool)
    return small, ex, (focal_px * scale[0] if focal_px > 0 else focal_px)


def _back(scale: tuple[float, float]) -> np.ndarray:
    """Return the 2x3 affine from working to camera pixels (pixel-centre convention)."""
    sx, sy = scale
    return np.array([[1.0 / sx, 0.0, 0.5 / sx - 0.5], [0.0, 1.0 / sy, 0.5 / sy - 0.5]])


def _surface(affine: np.ndarray, s: Surface) -> Surface:
    return replace(s, polygon=affine_points(affine, np.asarray(s.polygon, float).reshape(-1, 2)))


def _details(details, affine: np.ndarray, scale: tuple[float, float]) -> dict:
    """Return the details with the outline's far plane mapped back and the scale recorded.

    The stage drawings the overlay reads (outline track, posts, skyline, slope
    candidates) stay in working pixels; ``details['work_scale']`` lets
    :func:`~bendpath_ros.core.render.overlay` map them.  The nested results of the
    ``auto`` fusion (``'bending'``, ``'forest'``) are mapped the same way.
    """
    out = dict(details)
    if isinstance(out.get('outline_surface'), Surface):
        out['outline_surface'] = _surface(affine, out['outline_surface'])
    for key in ('bending', 'forest'):
        if isinstance(out.get(key), dict):
            out[key] = _details(out[key], affine, scale)
    out['work_scale'] = (float(scale[0]), float(scale[1]))
    return out


def to_camera(result: SceneUnderstanding, shape: tuple[int, int],
              scale: tuple[float, float]) -> SceneUnderstanding:
    """Map a result of the working frame back to the camera's ``shape`` (H, W).

    The mask is resized nearest-neighbour (labels are not blended); segments, vanishing
    points and surface polygons are mapped by the pixel-centre affine; the estimated
    focal length is divided by the scale; slopes, motions, confidences and the 3D quads
    are unchanged.
    """
    h, w = int(shape[0]), int(shape[1])
    affine = _back(scale)
    van = map_vanishing(affine, result.vanishing)
    if van is not None and van.focal_px is not None:
        van = replace(van, focal_px=float(van.focal_px) / scale[0])
    mask = cv2.resize(np.ascontiguousarray(result.mask), (w, h),
                      interpolation=cv2.INTER_NEAREST)
    return replace(result, image_shape=(h, w), mask=mask,
                   segments=affine_segments(affine, result.segments), vanishing=van,
                   surfaces=tuple(_surface(affine, s) for s in result.surfaces),
                   details=_details(result.details, affine, scale))
