"""Colour consistency inside the geometric road region (beyond the forest-road paper).

After Alvarez and Lopez, "Road detection based on illuminant invariance" (IEEE T-ITS
2011): in log-chromaticity ``(log(R/G), log(B/G))`` a shadow mostly shifts intensity, not
chromaticity, so a track in sun and shade stays one cluster.  Their single invariant
direction needs a calibrated camera; without calibration we keep both log-chromaticity
axes and model the road by a Gaussian fitted to a seed region (the bottom centre of the
image, intersected with the geometric road when there is one), with a robust mean (the
median) and one re-fit on the seed pixels within the threshold.  Pixels within the
Mahalanobis threshold that are connected to the seed form the colour road.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass(frozen=True)
class ColourConfig:
    """Parameters of the log-chromaticity road model."""

    seed_box: tuple[float, float, float, float] = field(default=(0.38, 0.62, 0.62, 0.80),
                                                         metadata={
        'description': 'seed region (x0, x1, y0, y1) as fractions of width / height; above '
                       'the bottom rows, where vehicle hoods are'})
    threshold: float = field(default=4.0, metadata={
        'description': 'squared Mahalanobis distance of a road pixel', 'range': (0.1, 100.0)})
    seed_search: int = field(default=1, metadata={
        'description': 'candidate seed boxes across the seed rows (1 = the fixed box)',
        'range': (1, 64)})
    seed_span: tuple[float, float] = field(default=(0.2, 0.8), metadata={
        'description': 'first and last centre of the candidate seed boxes (fraction of W)'})
    centre_penalty: float = field(default=0.05, metadata={
        'description': 'greenness penalty per unit of |x - 0.5| (fraction of width) of a '
                       'candidate seed box: prefers the box ahead of the vehicle',
        'range': (0.0, 10.0)})
    min_sigma: float = field(default=0.08, metadata={
        'description': 'noise floor of the log-chromaticity model (added to the covariance '
                       'as min_sigma**2 * I); JPEG and sensor noise set it, not the road',
        'range': (1e-4, 1.0)})
    blur: int = field(default=5, metadata={
        'description': 'Gaussian blur kernel before the colour model (odd, px)',
        'range': (1, 31)})
    min_seed_share: float = field(default=0.02, metadata={
        'description': 'a component is road when it holds this share of the seed pixels',
        'range': (0.0, 1.0)})
    refit: bool = field(default=True, metadata={
        'description': 're-fit the model once on the seed pixels within the threshold'})
    max_green_excess: float = field(default=0.03, metadata={
        'description': 'road pixels may be at most this much greener (excess_green) than '
                       'the seed median (>= 1 disables)', 'range': (0.0, 1.0)})
    fill_holes: bool = field(default=False, metadata={
        'description': 'fill holes of the colour road not connected to the image border'})
    open_px: int = field(default=7, metadata={
        'description': 'opening kernel before the connected components (px at work '
                       'size): cuts thin bridges from the road into the verge',
        'range': (1, 63)})
    close_px: int = field(default=7, metadata={
        'description': 'closing kernel of the colour road (px at work size)',
        'range': (1, 63)})


@dataclass(frozen=True)
class ColourRoad:
    """The colour road.

    Attributes
    ----------
    mask : (H, W) bool array
    distance : (H, W) float32 array
        Squared Mahalanobis distance to the road colour model.
    confidence : float
        0..1: the share of the seed region that is consistent with its own model.
    contrast : float
        0..1: the share of the allowed pixels outside the road that the colour model
        itself rejects (``distance >= threshold``).  A road that differs from its
        surroundings has a high contrast; on noise or a uniform scene the road is cut out
        by the greenness gate and connectivity only, and the contrast is low.
    """

    mask: np.ndarray
    distance: np.ndarray
    confidence: float
    contrast: float = 0.0


#: log(v + 1) of every uint8 value, so log-chromaticity is three table look-ups.
_LOG_LUT = np.log(np.arange(256, dtype=np.float32) + 1.0)


def log_chromaticity(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) BGR uint8 image -> (H, W, 2) float32 ``(log(R/G), log(B/G))`` (+1 in each).

    Examples
    --------
    >>> log_chromaticity(np.array([[[0, 0, 0]]], np.uint8)).tolist()
    [[[0.0, 0.0]]]
    """
    lg = _LOG_LUT[image]
    return np.stack([lg[..., 2] - lg[..., 1], lg[..., 0] - lg[..., 1]], axis=-1)


def seed_mask(image_shape: tuple[int, int], config: ColourConfig | None = None) -> np.ndarray:
    """Return the seed box of :class:`ColourConfig` as an (H, W) bool mask."""
    cfg = config or ColourConfig()
    h, w = image_shape
    x0, x1, y0, y1 = cfg.seed_box
    m = np.zeros((h, w), bool)
    m[int(y0 * h):max(int(y1 * h), int(y0 * h) + 1), int(x0 * w):max(int(x1 * w),
                                                                     int(x0 * w) + 1)] = True
    return m


def excess_green(image: np.ndarray) -> np.ndarray:
    """Chromatic greenness ``(2G - R - B) / (R + G + B)`` of a BGR image, (H, W) float32.

    Bare trails (soil, gravel, leaf litter) are less green than the vegetation around
    them in 97% of the development frames; the value depends on chromaticity only.
    """
    b, g, r = (c.astype(np.float32) for c in cv2.split(np.ascontiguousarray(image)))
    return (2.0 * g - r - b) / (b + g + r + 3.0)


def choose_seed(image: np.ndarray, config: ColourConfig | None = None) -> np.ndarray:
    """Pick the least green of ``seed_search`` boxes along the seed rows, (H, W) bool.

    The boxes have the width of ``seed_box`` and centres spread over ``seed_span``; the
    score is the median greenness plus ``centre_penalty * |x_centre - 0.5|``.  With
    ``seed_search == 1`` (or a grey image) this is :func:`seed_mask`.
    """
    cfg = config or ColourConfig()
    h, w = image.shape[:2]
    if cfg.seed_search <= 1 or image.ndim != 3:
        return seed_mask((h, w), cfg)
    x0, x1, y0, y1 = cfg.seed_box
    half = (x1 - x0) / 2.0
    centres = np.linspace(cfg.seed_span[0], cfg.seed_span[1], int(cfg.seed_search))
    r0, r1 = int(y0 * h), max(int(y1 * h), int(y0 * h) + 1)
    band = excess_green(image[r0:r1])
    cols = np.arange(w) / max(w - 1, 1)
    inside = np.abs(cols[None, :] - centres[:, None]) <= half
    score = np.array([np.median(band[:, m]) if m.any() else np.inf for m in inside])
    score = score + cfg.centre_penalty * np.abs(centres - 0.5)
    seed = np.zeros((h, w), bool)
    seed[r0:r1] = inside[int(np.argmin(score))][None, :]
    return seed


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """Set the background pixels that are not 4-connected to the border, (H, W) uint8."""
    inv = (mask == 0).astype(np.uint8)
    n, lab = cv2.connectedComponents(inv, connectivity=4)
    border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    hole = np.ones(n, bool)
    hole[border] = False
    hole[0] = False
    return (mask.astype(bool) | hole[lab]).astype(np.uint8)


def colour_road(image: np.ndarray, seed: np.ndarray, allowed: np.ndarray | None = None,
                config: ColourConfig | None = None) -> ColourRoad:
    """Grow the road from ``seed`` by log-chromaticity consistency.

    Parameters
    ----------
    image : (H, W, 3) uint8 BGR
        A grey image gives an empty, zero-confidence result (no chromaticity).
    seed : (H, W) bool
        Pixels that are road with high probability.
    allowed : (H, W) bool, optional
        Pixels the road may occupy (e.g. below the horizon).
    config : ColourConfig, optional

    Returns
    -------
    ColourRoad
    """
    cfg = config or ColourConfig()
    h, w = seed.shape
    empty = ColourRoad(np.zeros((h, w), bool), np.full((h, w), np.inf, np.float32), 0.0)
    if image.ndim != 3 or image.shape[2] != 3 or seed.sum() < 8:
        return empty
    k = int(cfg.blur) | 1
    img = cv2.GaussianBlur(image, (k, k), 0) if k > 1 else image
    feat = log_chromaticity(img)
    sample = feat[seed]
    if np.ptp(sample, axis=0).max() == 0 and np.ptp(feat.reshape(-1, 2), axis=0).max() == 0:
        return empty
    mu = np.median(sample, axis=0)
    d2 = None
    for _ in range(1 + int(cfg.refit)):
        cov = np.cov((sample - mu).T) + np.eye(2) * cfg.min_sigma ** 2
        inv = np.linalg.inv(cov)
        dx, dy = feat[..., 0] - mu[0], feat[..., 1] - mu[1]
        d2 = (inv[0, 0] * dx * dx + (2.0 * inv[0, 1]) * dx * dy + inv[1, 1] * dy * dy
              ).astype(np.float32)
        inlier = d2[seed] < cfg.threshold
        if inlier.sum() < 8:
            break
        sample = feat[seed][inlier]
        mu = sample.mean(axis=0)
    m = (d2 < cfg.threshold).astype(np.uint8)
    if cfg.max_green_excess < 1.0:
        exg = excess_green(img)
        m &= (exg < np.median(exg[seed]) + cfg.max_green_excess).astype(np.uint8)
    if allowed is not None:
        m &= allowed.astype(np.uint8)
    o = int(cfg.open_px)
    if o > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((o, o), np.uint8))
    n, lab = cv2.connectedComponents(m)
    counts = np.bincount(lab[seed], minlength=n)
    counts[0] = 0
    keep = counts > cfg.min_seed_share * seed.sum()
    m = keep[lab].astype(np.uint8)
    c = int(cfg.close_px)
    if c > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((c, c), np.uint8))
    if cfg.fill_holes:
        m = _fill_holes(m)
    if allowed is not None:
        m &= allowed.astype(np.uint8)
    conf = float(np.mean(d2[seed] < cfg.threshold))
    outside = ~m.astype(bool) if allowed is None else (allowed & ~m.astype(bool))
    contrast = float(np.mean(d2[outside] >= cfg.threshold)) if outside.any() else 0.0
    return ColourRoad(m.astype(bool), d2, conf, contrast)
