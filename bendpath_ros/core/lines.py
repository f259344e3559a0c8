"""Line segments and their vectorised geometry (Section 3.1 of the bending-path paper).

Segments are ``(N, 4)`` float64 arrays ``[x1, y1, x2, y2]`` (Eq. 1) in full-resolution
pixel coordinates (origin top-left, y down).  Lines and points are homogeneous ``(N, 3)``
arrays; a point with ``w == 0`` is at infinity, so the intersection Gamma of Eq. 13 is a
cross product that also works for parallel lines.

The detector is OpenCV's LSD (``cv2.createLineSegmentDetector``), or the Fast Line
Detector of ``cv2.ximgproc`` when LSD is missing (OpenCV 4.1-4.5.0 shipped without it).
OpenCV 4.x returns ``(N, 1, 4)`` or ``None``, OpenCV 5.x ``(N, 4)`` or an empty array;
:func:`detect_segments` normalises all of them to ``(N, 4)`` float64.

References
----------
.. [1] R. Grompone von Gioi et al., "LSD: a Line Segment Detector", IPOL 2012.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import cv2
import numpy as np

__all__ = [
    'LineConfig', 'detect_segments', 'prepare_grey', 'prepare_bgr', 'segment_midpoints',
    'segment_lengths', 'segment_directions', 'segment_angles', 'segments_to_lines',
    'intersect_lines', 'normalize_points', 'projection_angle', 'filter_segments',
    'affine_points', 'affine_homogeneous', 'affine_segments',
]


@dataclass(frozen=True)
class LineConfig:
    """Parameters of line-segment detection.

    The order of operations is: grey conversion, reduction to the working resolution
    ``max_side`` (by LSD's own Gaussian subsampling down to ``lsd_scale``, by INTER_AREA
    resizing before it when more is needed; LSD always subsamples by at least 0.8, its
    anti-aliasing default), LSD, coordinates back in full resolution, dropping segments
    shorter than ``min_length``, ranking by length (longest first), keeping the
    ``ceil(lambda_l * N)`` longest (Fig. 8), the hard cap ``max_segments``, and the
    sub-pixel re-fit of the ``refine_segments`` longest on the full-resolution image
    (only when the image was reduced; :func:`refine_segments`).

    The default working side (256) and the re-fit were chosen on yud-dev's vanishing point
    accuracy against time (docs/experiments.md, "Moved from the code").
    """

    lambda_l: float = field(default=1.0, metadata={
        'description': 'fraction of the detected segments kept, longest first '
                       '(lambda_l of Fig. 8: 0 keeps none, 1 keeps all)',
        'range': (0.0, 1.0)})
    max_segments: int = field(default=600, metadata={
        'description': 'hard cap on the number of segments returned (longest kept)',
        'range': (0, 20000)})
    max_side: int = field(default=256, metadata={
        'description': 'working resolution of LSD: max(H, W) is brought down to this '
                       '(LSD Gaussian subsampling, INTER_AREA beyond lsd_scale); bounds '
                       'the time of any input size',
        'range': (32, 8192)})
    min_length: float = field(default=8.0, metadata={
        'description': 'segments shorter than this (full-resolution pixels) are dropped',
        'range': (0.0, 1000.0)})
    lsd_scale: float = field(default=0.4, metadata={
        'description': 'smallest Gaussian subsampling factor LSD applies itself (OpenCV '
                       'default 0.8); larger reductions are done by INTER_AREA first',
        'range': (0.1, 1.0)})
    lsd_quant: float = field(default=4.0, metadata={
        'description': 'LSD gradient quantisation bound; larger ignores weak gradients and '
                       'runs faster (OpenCV default 2.0)',
        'range': (0.5, 20.0)})
    refine_segments: int = field(default=300, metadata={
        'description': 'the longest segments found at the working resolution are re-fitted '
                       'to the full-resolution edge (sub-pixel); 0 disables',
        'range': (0, 5000)})
    refine_samples: int = field(default=16, metadata={
        'description': 'edge samples per refined segment',
        'range': (4, 64)})
    refine_window: float = field(default=1.5, metadata={
        'description': 'half-width of the refinement profile in working-resolution pixels '
                       '(full-resolution half-width = round(refine_window * W / w), 2..8)',
        'range': (0.5, 4.0)})
    lsd_refine: bool = field(default=True, metadata={
        'description': 'LSD_REFINE_STD (split curved segments) instead of LSD_REFINE_NONE'})

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.lambda_l) <= 1.0:
            raise ValueError(f'lambda_l must be in [0, 1], got {self.lambda_l}')
        if int(self.max_segments) < 0:
            raise ValueError(f'max_segments must be >= 0, got {self.max_segments}')
        if not 32 <= int(self.max_side) <= 8192:
            raise ValueError(f'max_side must be in [32, 8192], got {self.max_side}')
        if float(self.min_length) < 0.0:
            raise ValueError(f'min_length must be >= 0, got {self.min_length}')
        if not 0.1 <= float(self.lsd_scale) <= 1.0:
            raise ValueError(f'lsd_scale must be in [0.1, 1], got {self.lsd_scale}')
        if float(self.lsd_quant) <= 0.0 or int(self.refine_segments) < 0:
            raise ValueError('lsd_quant must be > 0 and refine_segments >= 0')
        if int(self.refine_samples) < 4 or float(self.refine_window) <= 0.0:
            raise ValueError('refine_samples must be >= 4 and refine_window > 0')


# --------------------------------------------------------------------------- detection

_LOCAL = threading.local()


def _detector(scale: float, quant: float = 2.0, refine: bool = True):
    """Return a cached LSD (or FLD fallback) instance; raise RuntimeError if none exists.

    The cache is per thread (an OpenCV detector object is not shared between threads).
    """
    cache = _LOCAL.__dict__.setdefault('detectors', {})
    key = (scale, quant, refine)
    if key in cache:
        return cache[key]
    if len(cache) > 32:  # many image sizes: keep the cache bounded
        cache.clear()
    errors = []
    det = None
    if hasattr(cv2, 'createLineSegmentDetector'):
        try:
            mode = cv2.LSD_REFINE_STD if refine else cv2.LSD_REFINE_NONE
            det = cv2.createLineSegmentDetector(mode, scale, 0.6, quant)
            det.detect(np.zeros((16, 16), np.uint8))
        except cv2.error as exc:  # OpenCV 4.1-4.5.0: LSD removed for licence reasons
            errors.append(f'cv2.createLineSegmentDetector: {exc}')
            det = None
    if det is None and hasattr(cv2, 'ximgproc'):
        try:
            det = cv2.ximgproc.createFastLineDetector()
        except cv2.error as exc:
            errors.append(f'cv2.ximgproc.createFastLineDetector: {exc}')
            det = None
    if det is None:
        raise RuntimeError(
            'no line segment detector in this OpenCV build (%s): need LSD '
            '(cv2.createLineSegmentDetector, OpenCV >= 4.5.1) or cv2.ximgproc '
            '(opencv-contrib). %s' % (cv2.__version__, '; '.join(errors)))
    cache[key] = det
    return det


def _as_segments(raw) -> np.ndarray:
    """Normalise detector output (``None``, ``(N, 1, 4)``, ``(N, 4)``) to ``(N, 4)`` float64."""
    if raw is None:
        return np.zeros((0, 4))
    arr = np.asarray(raw, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 4))
    return arr.reshape(-1, 4)


def prepare_bgr(image: np.ndarray) -> tuple[np.ndarray, bool]:
    """Convert any supported image to contiguous 3-channel BGR uint8 and tell if it had colour.

    Grey and single-channel images are expanded, BGRA loses alpha; dtypes other than uint8
    (uint16, float, bool, ...) are scaled by 255 / max (NaN/inf become 0).  Returns
    ``(bgr, has_colour)``; raises ``ValueError`` for an unsupported shape or an empty image.
    """
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        raise ValueError(f'expected an HxW, HxWx3 or HxWx4 image, got shape {img.shape}')
    if img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f'expected a non-empty image, got shape {img.shape}')
    if img.dtype != np.uint8:
        f = np.nan_to_num(img.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        hi = float(f.max()) if f.size else 0.0
        img = (f * (255.0 / hi)).clip(0, 255).astype(np.uint8) if hi > 0 else f.astype(
            np.uint8)
    if img.ndim == 2:
        return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), False
    if img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return np.ascontiguousarray(img), True


def prepare_grey(image: np.ndarray) -> np.ndarray:
    """Convert any supported image to a contiguous 2-D uint8 grey image.

    Parameters
    ----------
    image : (H, W), (H, W, 1), (H, W, 3) BGR or (H, W, 4) BGRA array
        uint8 is used as is; other dtypes (uint16, float, bool, ...) are stretched
        min-max to 0..255 (a constant image becomes all zeros); NaN/inf become 0.

    Returns
    -------
    (H, W) uint8 array

    Raises
    ------
    ValueError
        If the array is not an image of a supported shape.
    """
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        raise ValueError(f'expected an HxW, HxWx1, HxWx3 or HxWx4 image, got shape '
                         f'{img.shape}')
    if img.size == 0:
        return np.zeros(img.shape[:2], np.uint8)
    if img.dtype == np.bool_:
        img = img.astype(np.uint8) * 255
    elif img.dtype not in (np.uint8, np.uint16, np.float32):
        img = img.astype(np.float32)
    if img.dtype == np.float32 and not np.all(np.isfinite(img)):
        img = np.nan_to_num(img, nan=0.0, posinf=0.0, neginf=0.0)
    # colour to grey first (cvtColor handles 8U, 16U and 32F), then stretch to 8 bits
    if img.ndim == 3:
        code = cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        img = cv2.cvtColor(np.ascontiguousarray(img), code)
    if img.dtype != np.uint8:
        lo, hi, _, _ = cv2.minMaxLoc(img)
        scale = 255.0 / (hi - lo) if hi > lo else 0.0
        img = cv2.convertScaleAbs(img, alpha=scale, beta=-lo * scale)
    return np.ascontiguousarray(img)


def detect_segments(image: np.ndarray, config: LineConfig | None = None) -> np.ndarray:
    """Detect line segments (Eq. 1) in full-resolution coordinates.

    Parameters
    ----------
    image : array
        Grey or colour (BGR/BGRA) image, uint8 or uint16 (any dtype, see
        :func:`prepare_grey`), any size including empty and 1x1.
    config : LineConfig, optional

    Returns
    -------
    (N, 4) float64 array
        ``[x1, y1, x2, y2]`` per segment, sorted by decreasing length, ``N <=
        config.max_segments``.  ``(0, 4)`` when nothing is found.

    Notes
    -----
    ``lambda_l`` (Fig. 8 of the paper) is read as the fraction of segments kept, ranked
    by length: the paper tunes it between 0 (no line) and 1 (all lines) and long segments
    are the reliable ones.  LSD maps its own subsampling back itself; coordinates found on
    an INTER_AREA-resized image are mapped back with the pixel-centre convention
    ``x_full = (x + 0.5) * W / w - 0.5``.  The defaults (working side 256, LSD
    subsampling down to 0.4, gradient quantisation 4) were chosen on yud-dev for accuracy per
    millisecond: LSD's Gaussian subsampling of the full image gives more accurate
    segments than resizing first at the same working resolution.

    Examples
    --------
    >>> img = np.zeros((100, 100), np.uint8); img[:, 50:] = 255
    >>> detect_segments(img).shape[1]
    4
    """
    cfg = config or LineConfig()
    grey = prepare_grey(image)
    h, w = grey.shape[:2]
    if h < 4 or w < 4 or cfg.lambda_l <= 0.0 or cfg.max_segments == 0:
        return np.zeros((0, 4))
    total = min(1.0, cfg.max_side / max(h, w))
    # LSD subsamples by at most 1 / lsd_scale itself and never skips its anti-aliasing
    # Gaussian entirely (0.8, the OpenCV default, for images already small enough)
    lsd_scale = round(min(max(total, float(cfg.lsd_scale)), max(0.8, float(cfg.lsd_scale))), 3)
    pre = total / lsd_scale
    if pre < 0.999:
        sw, sh = max(4, round(w * pre)), max(4, round(h * pre))
        small = cv2.resize(grey, (sw, sh), interpolation=cv2.INTER_AREA)
    else:
        sw, sh, small = w, h, grey
    raw = _detector(lsd_scale, float(cfg.lsd_quant), bool(cfg.lsd_refine)).detect(small)
    seg = _as_segments(raw[0] if isinstance(raw, tuple) else raw)
    if seg.shape[0] == 0:
        return seg
    if pre < 0.999:
        fx, fy = w / sw, h / sh
        seg = (seg + 0.5) * np.array([fx, fy, fx, fy]) - 0.5
    seg = filter_segments(seg, cfg)
    if cfg.refine_segments > 0 and total < 0.999 and len(seg):
        win = max(2, min(8, round(cfg.refine_window / total)))
        seg = refine_segments(grey, seg, cfg, window=win)
    return seg


def refine_segments(grey: np.ndarray, segments: np.ndarray, config: LineConfig | None = None,
                    window: int = 3) -> np.ndarray:
    """Re-fit the longest segments to the full-resolution edge (sub-pixel), vectorised.

    LSD runs at the working resolution; its lines are then off by a fraction of a working
    pixel, i.e. by up to a few full-resolution pixels, which costs vanishing-point
    accuracy.  For each of the ``config.refine_segments`` longest segments, the grey
    profile across the segment is sampled (bilinear, ``cv2.remap``) at
    ``config.refine_samples`` points along it and ``2 * window + 1`` offsets along its
    normal; the edge of each profile is the extremum of the central difference, located
    to sub-pixel precision by a parabola (samples with less than half the segment's mean
    gradient are ignored); a weighted least-squares line through the edge offsets
    (weights = gradient magnitude, in the segment's own frame) replaces the segment's line
    and the endpoints are moved onto it along the normal.  A fit that moves an endpoint by
    more than ``window`` pixels or turns the line by more than 3 degrees is rejected (the
    segment is kept as it was).

    Parameters
    ----------
    grey : (H, W) uint8 array
        The full-resolution grey image the segments belong to.
    segments : (N, 4) array, longest first
    config : LineConfig, optional
    window : int
        Half-width of the normal profile, full-resolution pixels.

    Returns
    -------
    (N, 4) float64 array (a copy).
    """
    cfg = config or LineConfig()
    seg = np.array(segments, dtype=np.float64).reshape(-1, 4)
    k = min(len(seg), int(cfg.refine_segments))
    if k == 0 or grey.size == 0:
        return seg
    sub = seg[:k]
    p1, p2 = sub[:, 0:2], sub[:, 2:4]
    d = p2 - p1
    ln = np.hypot(d[:, 0], d[:, 1])
    u = d / np.maximum(ln, 1e-12)[:, None]
    nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
    m = int(cfg.refine_samples)
    tpos = np.linspace(0.1, 0.9, m)
    offs = np.arange(-window, window + 1, dtype=np.float64)
    # (k * m, o) sample grid, float32 maps for cv2.remap
    bx = (p1[:, 0, None] + tpos[None, :] * d[:, 0, None]).reshape(-1, 1)
    by = (p1[:, 1, None] + tpos[None, :] * d[:, 1, None]).reshape(-1, 1)
    mapx = (bx + offs[None, :] * np.repeat(nrm[:, 0], m)[:, None]).astype(np.float32)
    mapy = (by + offs[None, :] * np.repeat(nrm[:, 1], m)[:, None]).astype(np.float32)
    prof = cv2.remap(grey, mapx, mapy, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
    inside = ((mapx.min(axis=1) >= 0) & (mapx.max(axis=1) <= grey.shape[1] - 1)
              & (mapy.min(axis=1) >= 0) & (mapy.max(axis=1) <= grey.shape[0] - 1))
    g = np.abs(prof[:, 2:] - prof[:, :-2])                 # 2 x derivative at offs[1:-1]
    j = np.argmax(g, axis=1)
    rows = np.arange(g.shape[0])
    jj = np.clip(j, 1, g.shape[1] - 2)
    a, b, c = g[rows, jj - 1], g[rows, jj], g[rows, jj + 1]
    den = a - 2 * b + c
    with np.errstate(divide='ignore', invalid='ignore'):
        delta = np.clip(np.where(den < 0, 0.5 * (a - c) / den, 0.0), -0.5, 0.5)
    shift = (offs[1:-1][jj] + delta).reshape(k, m)       # edge offset along the normal
    peak = b.reshape(k, m)
    good = (inside & (j >= 1) & (j <= g.shape[1] - 2)).reshape(k, m)
    good &= peak >= 0.5 * peak.mean(axis=1, keepdims=True)
    wgt = np.where(good, peak, 0.0)
    # weighted line fit offset = a0 + b0 (t - t_c) in the segment's own frame (t along the
    # segment in units of its length); the turn is small (< 3 degrees), so this equals
    # the total-least-squares line up to O(turn^2)
    wsum = wgt.sum(axis=1)
    ok = (wsum > 0) & (good.sum(axis=1) >= 4)
    wn = wgt / np.maximum(wsum, 1e-12)[:, None]
    tc = wn @ tpos
    sc = np.sum(wn * shift, axis=1)
    dt = tpos[None, :] - tc[:, None]
    var = np.sum(wn * dt * dt, axis=1)
    slope = np.sum(wn * dt * (shift - sc[:, None]), axis=1) / np.maximum(var, 1e-12)
    o1 = sc - slope * tc                                     # new offset at p1
    o2 = sc + slope * (1.0 - tc)                             # new offset at p2
    e1 = p1 + o1[:, None] * nrm
    e2 = p2 + o2[:, None] * nrm
    moved = np.maximum(np.abs(o1), np.abs(o2))
    turn = np.abs(slope) / np.maximum(ln, 1e-12)             # tan of the rotation
    ok &= (moved <= window) & (turn <= math.tan(math.radians(3.0)))
    seg[:k] = np.where(ok[:, None], np.concatenate([e1, e2], axis=1), sub)
    return seg


def filter_segments(segments: np.ndarray, config: LineConfig | None = None) -> np.ndarray:
    """Apply ``min_length``, the ``lambda_l`` ranking and the ``max_segments`` cap.

    Parameters
    ----------
    segments : (N, 4) array
    config : LineConfig, optional

    Returns
    -------
    (M, 4) float64 array, sorted by decreasing length.
    """
    cfg = config or LineConfig()
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    seg = seg[np.all(np.isfinite(seg), axis=1)]
    length = segment_lengths(seg)
    keep = length >= max(cfg.min_length, 1e-9)
    seg, length = seg[keep], length[keep]
    order = np.argsort(-length, kind='stable')
    n_keep = min(int(math.ceil(cfg.lambda_l * len(order) - 1e-9)), int(cfg.max_segments))
    return np.ascontiguousarray(seg[order[:n_keep]])


# --------------------------------------------------------------------------- geometry

def segment_midpoints(segments: np.ndarray) -> np.ndarray:
    """Midpoints ``p_m`` of segments: ``(N, 4) -> (N, 2)``."""
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    return 0.5 * (seg[:, 0:2] + seg[:, 2:4])


def segment_lengths(segments: np.ndarray) -> np.ndarray:
    """Euclidean lengths: ``(N, 4) -> (N,)``."""
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    return np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])


def segment_directions(segments: np.ndarray) -> np.ndarray:
    """Return unit direction vectors from the first to the second endpoint: ``(N, 4) -> (N, 2)``.

    A zero-length segment gets ``(1, 0)``.
    """
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    d = seg[:, 2:4] - seg[:, 0:2]
    n = np.hypot(d[:, 0], d[:, 1])
    out = np.zeros_like(d)
    out[:, 0] = 1.0
    ok = n > 0
    out[ok] = d[ok] / n[ok, None]
    return out


def segment_angles(segments: np.ndarray) -> np.ndarray:
    """Undirected orientation of each segment in ``[0, pi)``, image frame (y down)."""
    d = segment_directions(segments)
    return np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi)


def segments_to_lines(segments: np.ndarray) -> np.ndarray:
    """Homogeneous lines through the endpoints, ``l = p1 x p2``, normalised ``a^2 + b^2 = 1``.

    Parameters
    ----------
    segments : (N, 4) array

    Returns
    -------
    (N, 3) float64 array ``[a, b, c]`` with ``a x + b y + c = 0`` on the line; ``(a, b)``
    is the unit normal, so ``l . [x, y, 1]`` is the signed distance in pixels.  A
    zero-length segment gives the zero line.
    """
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    x1, y1, x2, y2 = seg.T
    lines = np.stack([y1 - y2, x2 - x1, x1 * y2 - x2 * y1], axis=1)
    n = np.hypot(lines[:, 0], lines[:, 1])
    ok = n > 0
    lines[ok] /= n[ok, None]
    lines[~ok] = 0.0
    return lines


def normalize_points(points: np.ndarray, inf_eps: float = 1e-9) -> np.ndarray:
    """Normalise homogeneous points: ``w == 1`` if finite, unit norm with ``w == 0`` if not.

    Parameters
    ----------
    points : (N, 3) or (3,) array
    inf_eps : float
        A point is at infinity when ``|w| <= inf_eps * |(x, y)|``.

    Returns
    -------
    Array of the same shape.  The zero vector is returned unchanged.
    """
    p = np.array(points, dtype=np.float64)
    single = p.ndim == 1
    p = p.reshape(-1, 3)
    xy = np.hypot(p[:, 0], p[:, 1])
    inf = np.abs(p[:, 2]) <= inf_eps * xy
    fin = ~inf & (p[:, 2] != 0)
    p[fin] /= p[fin, 2:3]
    p[inf, 2] = 0.0
    nz = inf & (xy > 0)
    p[nz, :2] /= xy[nz, None]
    return p[0] if single else p


def intersect_lines(lines_a: np.ndarray, lines_b: np.ndarray,
                    normalize: bool = True) -> np.ndarray:
    """Intersection Gamma of two lines (Eq. 13), homogeneous: ``p = l_a x l_b``.

    Parameters
    ----------
    lines_a, lines_b : (N, 3) or (3,) arrays, broadcastable
    normalize : bool
        If true, the result goes through :func:`normalize_points`: ``w == 1`` for a finite
        intersection, ``w == 0`` and unit ``(x, y)`` for parallel lines (the common
        direction, a point at infinity).

    Returns
    -------
    (N, 3) float64 array (or (3,) for two single lines).  Identical lines give the zero
    vector (no unique intersection).
    """
    a = np.asarray(lines_a, dtype=np.float64)
    b = np.asarray(lines_b, dtype=np.float64)
    p = np.cross(a, b)
    return normalize_points(p) if normalize else p


def projection_angle(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Angle beta of Eq. 4-8: ``atan((y - y_c) / (x - x_c))``, vectorised.

    Parameters
    ----------
    points : (M, 2) array, or (M, 3) homogeneous array
        The point seen from the corner: a segment midpoint (Eq. 4-5) or a vanishing point
        (Eq. 6-8).  For a homogeneous point at infinity ``(dx, dy, 0)`` the slope from any
        corner is ``dy / dx``.
    corners : (M, 2) array (broadcastable)
        The intersection ``[x_c, y_c]`` of the angle projection.

    Returns
    -------
    (M,) float64 array in ``[-pi/2, pi/2]``.

    Notes
    -----
    The paper writes ``atan`` of a slope, so this is read literally as the one-argument
    arctangent with values in ``(-pi/2, pi/2)`` -- an undirected line orientation, not the
    two-argument ``atan2``.  Image coordinates have y down, so beta is positive for a point
    below-right or above-left of the corner.  A vertical direction (``x == x_c``) gives
    ``+pi/2`` or ``-pi/2`` by the sign of ``y - y_c`` (``+pi/2`` for a point at
    infinity); a point equal to the corner gives 0.
    """
    p = np.asarray(points, dtype=np.float64)
    c = np.asarray(corners, dtype=np.float64)
    if p.shape[-1] == 3:
        w = p[..., 2]
        dx = p[..., 0] - w * c[..., 0]
        dy = p[..., 1] - w * c[..., 1]
        # a finite point with w < 0 flips both signs; the slope is unchanged.
    else:
        dx = p[..., 0] - c[..., 0]
        dy = p[..., 1] - c[..., 1]
    with np.errstate(divide='ignore', invalid='ignore'):
        beta = np.arctan(dy / dx)
    vertical = dx == 0
    if np.any(vertical):
        beta = np.where(vertical, np.where(dy < 0, -np.pi / 2, np.pi / 2), beta)
        if p.shape[-1] == 3:
            beta = np.where(vertical & (p[..., 2] == 0), np.pi / 2, beta)
        beta = np.where(vertical & (dy == 0), 0.0, beta)
    return np.asarray(beta, dtype=np.float64)


def affine_points(affine: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Map ``(N, 2)`` (or ``(2,)``) image points by a 2x3 affine."""
    xy = np.asarray(xy, dtype=np.float64)
    return xy @ affine[:, :2].T + affine[:, 2]


def affine_homogeneous(affine: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map homogeneous points ``(N, 3)`` / ``(3,)`` by a 2x3 affine (points at infinity too)."""
    full = np.vstack([affine, [0.0, 0.0, 1.0]])
    return normalize_points(np.asarray(points, dtype=np.float64) @ full.T)


def affine_segments(affine: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Map segments ``(N, 4)`` ``[x1, y1, x2, y2]`` by a 2x3 affine (both ends)."""
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    return np.hstack([affine_points(affine, seg[:, :2]), affine_points(affine, seg[:, 2:])])
