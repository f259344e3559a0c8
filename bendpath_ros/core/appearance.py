"""One path / ground appearance model, seeded from geometry found in the frame.

The model (after Alvarez and Lopez, "Road detection based on illuminant invariance",
IEEE T-ITS 2011): in log-chromaticity ``(log(R/G), log(B/G))`` a shadow mostly shifts
intensity, not chromaticity, so a track in sun and shade stays one cluster.  Their single
invariant direction needs a calibrated camera; without calibration both axes are kept and
the path is a Gaussian fitted to seed pixels -- a robust mean (the median), then one
re-fit on the seed pixels within the threshold, so a minority of other pixels in the seed
(a hood, a verge, a stone) does not shape the model -- plus a noise floor ``min_sigma``.
A second, scalar cue is the chromatic greenness ``(2G - R - B) / (R + G + B)``: bare
trails are less green than the vegetation around them.

Where the seed comes from is the point of this module: not a fixed image region (which
holds only for one camera height, mount and field of view, and may be a vehicle hood) but
geometry the frame itself shows -- the wedge between the path's two layout lines (the
forest method's contour lines Psi^1, Psi^2 through the path's vanishing point; any
polygon of the near path, e.g. a path outline, serves) cut to a band of rows between
the horizon and the frame's bottom (:func:`geometric_seed`).  A static region over a
stream (a hood, a bumper, a lens mark) is *detected* (:class:`StaticRegion`) and left
out of the seed, never assumed.

API (the forest road uses all of it; the path outline its Lab Gaussians, :func:`gaussian`
and :func:`mahalanobis_map`; the slope stage's colour checks still use mean colours of
their own):

- :func:`features` -- (H, W, 2) log-chromaticity and (H, W) greenness of a BGR image;
- :func:`fit` -- an :class:`AppearanceModel` from features and a seed mask (None when the
  seed is too small or the image has no chromaticity);
- :meth:`AppearanceModel.distance` / :meth:`AppearanceModel.accepts` -- squared
  Mahalanobis distance / the pixels like the seed;
- :meth:`AppearanceModel.separation` -- the share of a region the model rejects (how
  much the path differs from its surroundings: ~0 for a single-colour scene);
- :func:`gaussian` / :func:`mahalanobis_map` -- a Gaussian of colour samples with a
  noise floor and the squared distance of every pixel to it (three channels);
- :func:`geometric_seed` -- the seed from a near-path polygon and the horizon row;
- :class:`StaticRegion` -- pixels that do not change over a stream.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from bendpath_ros.core._config import param
from bendpath_ros.core.lines import prepare_bgr

__all__ = ['AppearanceConfig', 'AppearanceModel', 'Features', 'features', 'fit', 'StaticConfig',
           'log_chromaticity', 'excess_green', 'geometric_seed', 'StaticRegion', 'gaussian',
           'mahalanobis_map']


@dataclass(frozen=True)
class AppearanceConfig:
    """Parameters of the appearance model."""

    threshold: float = param(4.0, 'squared Mahalanobis distance of a pixel like the seed',
                                  0.1, 100.0)
    min_sigma: float = param(0.08, 'noise floor of the log-chromaticity model (added to the '
                                   'covariance as min_sigma**2 * I); JPEG and sensor noise set '
                                   'it, not the path', 1e-4, 1.0)
    blur: int = param(5, 'Gaussian blur kernel before the features (odd, px)', 1, 31)
    refit: bool = param(True, 're-fit the model once on the seed pixels within the threshold')
    max_green_excess: float = param(0.03, 'accepted pixels may be at most this much greener '
                                          '(excess_green) than the seed median (>= 1 disables)',
                                          0.0, 1.0)
    min_seed_px: int = param(8, 'fewest seed pixels to fit a model', 2, 10 ** 6)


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


def excess_green(image: np.ndarray) -> np.ndarray:
    """Chromatic greenness ``(2G - R - B) / (R + G + B)`` of a BGR image, (H, W) float32.

    Bare trails (soil, gravel, leaf litter) are less green than the vegetation around
    them in 97% of the ycor-dev frames; the value depends on chromaticity only.
    """
    b, g, r = (c.astype(np.float32) for c in cv2.split(np.ascontiguousarray(image)))
    return (2.0 * g - r - b) / (b + g + r + 3.0)


@dataclass(frozen=True)
class Features:
    """Per-pixel appearance features: ``chroma`` (H, W, K) float32, ``green`` (H, W)."""

    chroma: np.ndarray
    green: np.ndarray


def features(image: np.ndarray, config: AppearanceConfig | None = None,
             space: str = 'logchroma', lightness_weight: float = 0.5) -> Features | None:
    """Blurred colour features and greenness of an (H, W, 3) uint8 BGR image.

    ``space='logchroma'``: (H, W, 2) :func:`log_chromaticity` (shadow-tolerant, the forest
    road's); ``'lab'``: (H, W, 3) CIE Lab with L scaled by ``lightness_weight`` (what the
    path outline's colour checks use).  None for an image without colour channels.
    """
    cfg = config or AppearanceConfig()
    if image.ndim != 3 or image.shape[2] != 3:
        return None
    k = int(cfg.blur) | 1
    img = cv2.GaussianBlur(image, (k, k), 0) if k > 1 else image
    if space == 'lab':
        lab = cv2.cvtColor(img, cv2.COLOR_BGR2Lab).astype(np.float32)
        lab[..., 0] *= float(lightness_weight)
        return Features(lab, excess_green(img))
    if space != 'logchroma':
        raise ValueError(f"space must be 'logchroma' or 'lab', not {space!r}")
    return Features(log_chromaticity(img), excess_green(img))


@dataclass(frozen=True)
class AppearanceModel:
    """A Gaussian in the colour features plus a greenness ceiling, fitted to seed pixels.

    Attributes
    ----------
    mean : (K,) float
    inv_cov : (K, K) float
    green : float
        Median greenness of the seed.
    consistency : float
        0..1, the share of the seed within the threshold of its own model (low when the
        seed mixes several surfaces).
    n_seed : int
    config : AppearanceConfig
    """

    mean: np.ndarray
    inv_cov: np.ndarray
    green: float
    consistency: float
    n_seed: int
    config: AppearanceConfig

    def distance(self, feat: Features) -> np.ndarray:
        """Squared Mahalanobis distance of every pixel to the model, (H, W) float32."""
        return _mahalanobis(feat.chroma, self.mean, self.inv_cov)

    def accepts(self, feat: Features, d2: np.ndarray | None = None,
                threshold: float | None = None) -> np.ndarray:
        """Pixels like the seed, (H, W) bool: within the threshold, not much greener.

        ``threshold`` replaces the config's squared-distance threshold (a tighter growth
        of the same model).
        """
        d2 = self.distance(feat) if d2 is None else d2
        ok = d2 < (self.config.threshold if threshold is None else threshold)
        if self.config.max_green_excess < 1.0:
            ok &= feat.green < self.green + self.config.max_green_excess
        return ok

    def separation(self, d2: np.ndarray, region: np.ndarray) -> float:
        """Share of ``region`` (H, W) bool outside the threshold (0 when it is empty)."""
        return float(np.mean(d2[region] >= self.config.threshold)) if region.any() else 0.0


def _mahalanobis(feat: np.ndarray, mu: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """Squared Mahalanobis distance of (..., K) features; written out for K = 2 (fast)."""
    if feat.shape[-1] == 2:
        dx, dy = feat[..., 0] - mu[0], feat[..., 1] - mu[1]
        return (inv[0, 0] * dx * dx + (2.0 * inv[0, 1]) * dx * dy + inv[1, 1] * dy * dy
                ).astype(np.float32)
    d = feat - np.asarray(mu, np.float32)
    return np.einsum('...i,ij,...j->...', d, inv.astype(np.float32), d).astype(np.float32)


def gaussian(samples: np.ndarray, floor_var: float = 4.0, cap: int = 4000
             ) -> tuple[np.ndarray, np.ndarray, float]:
    """Fit a Gaussian to (N, K) colour samples: ``(mean, inverse covariance, log det)``.

    The path outline's path and ground models (Lab, grey levels).  At most ``cap``
    samples, evenly strided, are used (the cost stays bounded for any region);
    ``floor_var`` is added to the covariance's diagonal (a noise floor: a region of one
    flat colour still gives a finite distance).
    """
    x = samples[::max(1, samples.shape[0] // cap)]
    mu = x.mean(axis=0)
    cov = np.cov(x.T) + np.eye(x.shape[1]) * floor_var
    return mu, np.linalg.inv(cov), float(np.log(np.linalg.det(cov)))


def mahalanobis_map(feat: np.ndarray, mu: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """Squared Mahalanobis distance of every pixel of ``(H, W, 3)`` float32 features.

    Computed by whitening (a Cholesky factor of ``inv`` applied with ``cv2.transform``),
    the fast form for three channels; ``(H, W)`` float32.
    """
    a = np.linalg.cholesky(inv).T.astype(np.float32)           # a^T a = inv
    m = np.hstack([a, (-a @ mu.astype(np.float32))[:, None]]).astype(np.float32)
    z = cv2.transform(feat, m)
    return cv2.transform(cv2.multiply(z, z), np.ones((1, 3), np.float32))


def fit(feat: Features | None, seed: np.ndarray, config: AppearanceConfig | None = None
        ) -> AppearanceModel | None:
    """Fit the model to the ``seed`` (H, W) bool pixels of ``feat``.

    Returns None when there are fewer than ``min_seed_px`` seed pixels, no features (a
    grey image) or no chromaticity anywhere (a BGR image with R = G = B everywhere).  A
    single-colour image is still a model: it accepts every pixel, and
    :meth:`AppearanceModel.separation` of any region is 0 -- no path stands out.
    """
    cfg = config or AppearanceConfig()
    if feat is None or int(np.count_nonzero(seed)) < cfg.min_seed_px:
        return None
    chroma = feat.chroma
    if not cv2.countNonZero(chroma.reshape(chroma.shape[0], -1)):
        return None
    seed_px = chroma[seed]          # indexed once: the boolean gather is the costly part
    sample = seed_px
    k = chroma.shape[-1]
    mu = np.median(sample, axis=0)
    used = (mu, np.eye(k))
    d_seed = np.zeros(len(seed_px), np.float32)
    for _ in range(1 + int(cfg.refit)):
        cov = np.cov((sample - mu).T).reshape(k, k) + np.eye(k) * cfg.min_sigma ** 2
        used = (mu, np.linalg.inv(cov))
        d_seed = _mahalanobis(seed_px, *used)
        inlier = d_seed < cfg.threshold
        if inlier.sum() < cfg.min_seed_px:
            break
        # the re-fit moves the mean for the next round only: the model is the last
        # (mean, covariance) pair whose threshold test was made
        sample = seed_px[inlier]
        mu = sample.mean(axis=0)
    mu, inv = used
    green = float(np.median(feat.green[seed]))
    return AppearanceModel(mean=np.asarray(mu, float), inv_cov=inv, green=green,
                           consistency=float(np.mean(d_seed < cfg.threshold)),
                           n_seed=int(np.count_nonzero(seed)), config=cfg)


def geometric_seed(shape: tuple[int, int], polygon: np.ndarray, horizon_y: float,
                   rows: tuple[float, float] = (0.4, 0.8), core: float = 0.5,
                   exclude: np.ndarray | None = None, green: np.ndarray | None = None,
                   candidates: int = 1, off_axis_penalty: float = 0.05,
                   reach: float = 0.5) -> np.ndarray:
    """Seed pixels of the near path from geometry found in the frame, (H, W) bool.

    Parameters
    ----------
    shape : (H, W)
    polygon : (P, 2) float
        The near path in pixels (the wedge between the contour lines, a path outline).
    horizon_y : float
        Row of the path's vanishing point / horizon (pixels).
    rows : (lo, hi)
        Band of rows as fractions of the distance from the horizon (0) to the bottom row
        (1): near enough to be the path, short of the bottom rows (where a vehicle part
        may be).
    core : float
        Each row keeps a window of ``core`` times the polygon's span on that row, centred
        on the span (the path's edges and the verge beside them stay out).
    exclude : (H, W) bool, optional
        Pixels that must not seed (e.g. a :class:`StaticRegion`).  The frame's bottom is
        then the lowest row on which they cover less than half of the polygon's span:
        ``rows`` are fractions of the distance from the horizon to it.
    green : (H, W) float, optional
        Greenness (:func:`excess_green`); with ``candidates > 1`` the window slides across
        the span to ``candidates`` positions and the least green one (median, plus
        ``off_axis_penalty`` per unit of offset from the centre as a share of the span) is
        the seed -- the grass strip of a two-track or a verge inside a wide wedge loses
        to the bare track beside it.
    reach : float
        Largest offset of a candidate window's centre from the span's centre, as a share
        of the span (at most ``(1 - core) / 2``: the window stays inside the span).

    Examples
    --------
    >>> s = geometric_seed((10, 10), np.array([[0., 10], [10, 10], [5, 0]]), 0.0)
    >>> int(s[:4].sum()), bool(s[6, 5]), bool(s[6, 0])
    (0, True, False)
    """
    h, w = shape
    inside = np.zeros((h, w), np.uint8)
    poly = np.asarray(polygon, float)
    if poly.ndim == 2 and len(poly) >= 3 and np.isfinite(poly).all():
        cv2.fillPoly(inside, [np.round(poly).astype(np.int32)], 1)
    y0 = float(np.clip(horizon_y, 0, h - 1))
    bottom = h
    if exclude is not None:
        ex = np.asarray(exclude, bool)
        # the visible ground ends where the excluded part (a hood) covers most of the
        # polygon's rows: the band is placed between the horizon and that row, as on the
        # same frame with the hood cut away
        span = np.count_nonzero(inside, axis=1)
        inside[ex] = 0
        seen = np.flatnonzero((span > 0) & (2 * np.count_nonzero(inside, axis=1) >= span))
        seen = seen[seen > y0]
        if len(seen):
            bottom = int(seen[-1]) + 1
    r0 = int(np.ceil(y0 + rows[0] * (bottom - y0)))
    r1 = max(int(np.ceil(y0 + rows[1] * (bottom - y0))), r0 + 1)
    seed = np.zeros((h, w), bool)
    band = inside[r0:r1].astype(bool)
    if not band.any():
        return seed
    # per row: the polygon's span [first, last] and a window of `core` of it
    has = band.any(axis=1)
    first = np.where(has, np.argmax(band, axis=1), 0)
    last = np.where(has, w - 1 - np.argmax(band[:, ::-1], axis=1), -1)
    mid, span = (first + last) / 2.0, (last - first).astype(float)
    cols = np.arange(w)[None, :]
    n = max(1, int(candidates)) if green is not None else 1
    r = min(float(reach), (1.0 - core) / 2.0)
    offsets = np.linspace(-r, r, n) if n > 1 else [0.0]
    best, best_score = None, np.inf
    for o in offsets:
        c = mid + o * span
        win = (np.abs(cols - c[:, None]) <= span[:, None] * core / 2.0) & band
        if not win.any():
            continue
        score = 0.0 if n == 1 else float(np.median(green[r0:r1][win])) + \
            off_axis_penalty * abs(o)
        if score < best_score:
            best, best_score = win, score
    if best is not None:
        seed[r0:r1] = best
    return seed


@dataclass(frozen=True)
class StaticConfig:
    """Parameters of :class:`StaticRegion`."""

    size: tuple[int, int] = param((64, 48), 'working size (W, H) of the change statistics')
    min_frames: int = param(8, 'frames before any pixel can be static', 2, 10 ** 6)
    max_change: float = param(1.5, 'mean absolute grey change per frame (levels) below which '
                              'a pixel is static', 0.0, 255.0)
    min_scene_change: float = param(
        5.0, 'the 90th percentile of the change in the lower half of the frame must reach '
        'this (levels) for the frame to count: the ground next to a moving vehicle changes, '
        'a standing robot shows no static region', 0.0, 255.0)
    min_width: int = param(
        3, 'static parts thinner than this (cells of the working size) are dropped (a '
        'morphological opening): the edges of a straight path do not move while driving '
        'straight, a vehicle part is a blob', 1, 64)
    bottom_only: bool = param(True, 'keep only the static parts connected to the bottom row '
                              '(a hood, a bumper; not a uniform sky)')
    max_fraction: float = param(0.4, 'a static region larger than this share of the frame is '
                                'no vehicle part (a textureless view): none is reported',
                                0.0, 1.0)
    cut_change: float = param(
        10.0, 'a frame whose static region changed by more than this (median, levels) is a '
        'cut -- another camera or mount: the statistics restart', 0.0, 255.0)


class StaticRegion:
    """Pixels that stay the same over a stream while the scene moves (a hood, a bumper).

    Feed every frame to :meth:`update`; :attr:`mask` is the static region at the size of
    the last frame (all False until ``min_frames`` moving frames were seen).  Only frames
    in which the scene moves (the ground in the lower half changes: its 90th percentile of
    change at least ``min_scene_change``) count, so a standing robot does not turn its view
    static.  A pixel is static when its mean change per counted frame is below
    ``max_change``; parts thinner than ``min_width`` cells are dropped (the edges of a
    straight path stay in place while driving straight); with ``bottom_only`` the region is
    the static parts connected to the bottom row (a vehicle part enters the view from
    below; a uniform sky is static too but no part of the vehicle); a region larger than
    ``max_fraction`` of the frame is none.  The statistics restart on :meth:`reset`, on a
    change of the image size, and at a cut: a frame in which the static region itself
    changed by more than ``cut_change`` (the camera was moved or switched).
    """

    def __init__(self, config: StaticConfig | None = None) -> None:
        self.config = config or StaticConfig()
        self.reset()

    def reset(self) -> None:
        """Forget every frame seen (the next frame starts a new stream)."""
        self._prev: np.ndarray | None = None
        self._sum: np.ndarray | None = None
        self._n = 0
        self._shape: tuple[int, int] | None = None
        self._small: np.ndarray | None = None

    def update(self, image: np.ndarray) -> np.ndarray:
        """Add one frame (grey, BGR or BGRA); return :attr:`mask`.

        Other dtypes than uint8 are scaled as the pipeline scales them
        (:func:`~bendpath_ros.core.lines.prepare_bgr`).
        """
        img = np.asarray(image)
        if img.ndim == 3 and img.shape[2] == 1:
            img = img[:, :, 0]
        if img.ndim == 3 or img.dtype != np.uint8:
            img = cv2.cvtColor(prepare_bgr(img)[0], cv2.COLOR_BGR2GRAY)
        shape = img.shape[:2]
        if shape != self._shape:
            self.reset()
            self._shape = shape
        small = cv2.resize(img, self.config.size, interpolation=cv2.INTER_AREA
                           ).astype(np.float32)
        if self._prev is not None:
            change = np.abs(small - self._prev)
            held = self._static_small()
            if held.any() and float(np.median(change[held])) > self.config.cut_change:
                self._sum, self._n = None, 0
            elif float(np.percentile(change[change.shape[0] // 2:], 90)) >= \
                    self.config.min_scene_change:
                self._sum = change if self._sum is None else self._sum + change
                self._n += 1
                self._small = None
        self._prev = small
        return self.mask

    def _static_small(self) -> np.ndarray:
        """(H, W) bool static region at the working size (cached until the next count)."""
        cfg = self.config
        if self._sum is None or self._n < cfg.min_frames:
            return np.zeros(cfg.size[::-1], bool)
        if self._small is None:
            static = (self._sum / self._n < cfg.max_change).astype(np.uint8)
            if cfg.min_width > 1:
                k = np.ones((int(cfg.min_width), int(cfg.min_width)), np.uint8)
                static = cv2.morphologyEx(static, cv2.MORPH_OPEN, k,
                                          borderType=cv2.BORDER_REPLICATE)
            if cfg.bottom_only and static.any():
                n, comp = cv2.connectedComponents(static, connectivity=8)
                keep = np.zeros(n, bool)
                keep[comp[-1][static[-1] > 0]] = True
                keep[0] = False
                static = keep[comp].astype(np.uint8)
            if static.mean() > cfg.max_fraction:
                static[:] = 0
            self._small = static.astype(bool)
        return self._small

    @property
    def mask(self) -> np.ndarray:
        """(H, W) bool static pixels of the last frame's size."""
        if self._shape is None:
            return np.zeros((0, 0), bool)
        h, w = self._shape
        static = self._static_small()
        if not static.any():
            return np.zeros((h, w), bool)
        return cv2.resize(static.astype(np.uint8), (w, h),
                          interpolation=cv2.INTER_NEAREST).astype(bool)
