"""Colour consistency of the forest road (beyond the forest-road paper).

The road's appearance model is :mod:`bendpath_ros.core.appearance` (log-chromaticity
Gaussian plus a greenness ceiling) fitted to a seed; the pixels it accepts below the
horizon that are connected to the seed (after an opening that cuts thin bridges into the
verge) form the colour road.  The seed is :func:`~bendpath_ros.core.appearance.
geometric_seed` of the contour wedge (``ColourConfig.seed_source='geometry'``, see
:func:`bendpath_ros.core.forest.understand.understand_forest`) or the fixed box of
:func:`seed_mask` / :func:`choose_seed` (``'box'``, chosen once for ycor-dev's hood).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from bendpath_ros.core._config import param
from bendpath_ros.core.appearance import (
    AppearanceConfig,
    AppearanceModel,
    Features,
    excess_green,
    features,
    fit,
    log_chromaticity,
)

__all__ = ['ColourConfig', 'ColourRoad', 'colour_road', 'seed_mask', 'choose_seed',
           'widest_row', 'visible_ground', 'excess_green', 'log_chromaticity']


@dataclass(frozen=True)
class ColourConfig(AppearanceConfig):
    """Parameters of the colour road: appearance model (inherited), seed and growth."""

    seed_source: str = param('geometry', "where the road model is seeded: 'geometry' (the contour"
                                         " wedge in a band of rows below the horizon) or 'box' "
                                         '(the fixed seed_box)')
    seed_rows: tuple[float, float] = param(
        (0.5, 1.0),
        "seed_source 'geometry': band of rows as fractions from the horizon (0) to the bottom row"
        ' (1)')
    seed_core: float = param(0.25, "seed_source 'geometry': width of the seed window as a share "
                                   'of the wedge on each row', 0.01, 1.0)
    seed_candidates: int = param(5, "seed_source 'geometry': window positions across the wedge; "
                                    'the least green (plus centre_penalty per unit of offset) '
                                    'seeds', 1, 64)
    seed_reach: float = param(0.15, "seed_source 'geometry': largest offset of a candidate window"
                                    " from the wedge's centre (share of the wedge's width on the "
                                    'row)', 0.0, 0.5)
    reseed_widest: float = param(0.7, "seed_source 'geometry': when the colour road is widest "
                                      'nearer the horizon than this share of the rows from the '
                                      'horizon (0) to the bottom (1) -- a path seen from a camera'
                                      ' on it is widest near the camera -- seed again on '
                                      'reseed_rows and keep the road that is widest nearer the '
                                      'camera (0 = never)', 0.0, 1.0)
    reseed_rows: tuple[float, float] = param(
        (0.75, 1.0),
        "seed_source 'geometry': band of rows of the second seed (fractions from the horizon to "
        'the bottom row, as seed_rows)')
    seed_box: tuple[float, float, float, float] = param(
        (0.38, 0.62, 0.62, 0.80),
        'seed region (x0, x1, y0, y1) as fractions of width / height; above the bottom rows, '
        'where vehicle hoods are')
    seed_search: int = param(1, 'candidate seed boxes across the seed rows (1 = the fixed box)',
                                1, 64)
    seed_span: tuple[float, float] = param(
        (0.2, 0.8), 'first and last centre of the candidate seed boxes (fraction of W)')
    centre_penalty: float = param(0.05, 'greenness penalty per unit of |x - 0.5| (fraction of '
                                        'width) of a candidate seed box: prefers the box ahead of'
                                        ' the vehicle', 0.0, 10.0)
    min_seed_share: float = param(0.02, 'a component is road when it holds this share of the seed'
                                        ' pixels', 0.0, 1.0)
    fill_holes: bool = param(False, 'fill holes of the colour road not connected to the image '
                                    'border')
    open_px: int = param(7, 'opening kernel before the connected components (px at work size): '
                            'cuts thin bridges from the road into the verge', 1, 63)
    close_px: int = param(7, 'closing kernel of the colour road (px at work size)', 1, 63)
    spill_width: float = param(0.5, 'a colour road whose mean width over spill_rows is more than '
                                    "this share of the frame's width has spilled over the ground "
                                    'beside the path (a path seen from on it narrows towards the '
                                    'horizon): it is grown again at the tighter spill_thresholds '
                                    '(1 disables)', 0.0, 1.0)
    spill_rows: tuple[float, float] = param(
        (0.1, 0.35),
        'band of rows of the spill test, as fractions from the horizon (0) to the bottom of the '
        'visible ground (1)')
    spill_thresholds: tuple[float, ...] = param(
        (2.0, 1.0),
        'tighter squared Mahalanobis thresholds tried in turn on a spilled road (each half the '
        'one before); the first road that does not spill is kept, else the road at threshold')

    def __post_init__(self) -> None:
        if self.seed_source not in ('geometry', 'box'):
            raise ValueError(f"seed_source must be 'geometry' or 'box', not "
                             f'{self.seed_source!r}')
        for name in ('seed_rows', 'reseed_rows', 'spill_rows'):
            band = getattr(self, name)
            if len(band) != 2 or not 0.0 <= band[0] < band[1] <= 1.0:
                raise ValueError(f'{name} must be (lo, hi) with 0 <= lo < hi <= 1, got {band}')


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
    model : AppearanceModel or None
        The fitted model.
    green : (H, W) float32 or None
        The greenness feature (:func:`~bendpath_ros.core.appearance.excess_green`).
    """

    mask: np.ndarray
    distance: np.ndarray
    confidence: float
    contrast: float = 0.0
    model: AppearanceModel | None = None
    green: np.ndarray | None = None


def seed_mask(image_shape: tuple[int, int], config: ColourConfig | None = None) -> np.ndarray:
    """Return the seed box of :class:`ColourConfig` as an (H, W) bool mask."""
    cfg = config or ColourConfig()
    h, w = image_shape
    x0, x1, y0, y1 = cfg.seed_box
    m = np.zeros((h, w), bool)
    m[int(y0 * h):max(int(y1 * h), int(y0 * h) + 1), int(x0 * w):max(int(x1 * w),
                                                                     int(x0 * w) + 1)] = True
    return m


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


def widest_row(mask: np.ndarray, top: float, bottom: int | None = None,
               smooth: int = 5, near_max: float = 0.9) -> float:
    """Where a road region is widest, as a share of the rows from ``top`` to ``bottom``.

    A path seen from a camera on it is widest near the camera: its width on a row grows
    with the row's distance below the horizon (perspective), until the frame's sides or a
    bend cut it.  A "road" widest far from the camera -- the sky or a far field below a
    horizon voted too high, a band of trunks -- grew from a seed that missed the near
    path.

    Parameters
    ----------
    mask : (H, W) bool
        The road region.
    top : float
        The horizon row (pixels); the share is 0 there.
    bottom : int, optional
        The row after the last visible ground row (share 1); the frame's height by default.
    smooth : int
        Rows of the moving average over the per-row width.
    near_max : float
        The road counts as widest on every row at least ``near_max`` times the largest
        (smoothed) width; the lowest such row is taken (a road that fills the frame's width
        over many rows is widest at their bottom).

    Returns
    -------
    float
        ``(row + 0.5 - top) / (bottom - top)`` of that row, in 0..1; 0 for an empty road.

    Examples
    --------
    A triangle widening downwards is widest at its bottom row; the same triangle upside
    down near its top (its rows 0 and 1, 10 and 9 pixels wide, are both within 0.9 of
    the widest; the lower one counts):

    >>> m = np.tril(np.ones((10, 10), bool))
    >>> round(widest_row(m, 0.0, smooth=1), 2), round(widest_row(m[::-1], 0.0, smooth=1), 2)
    (0.95, 0.15)
    """
    h = mask.shape[0]
    y0 = int(np.clip(np.ceil(top), 0, h))
    y1 = h if bottom is None else int(np.clip(bottom, y0, h))
    width = np.count_nonzero(mask[y0:y1], axis=1).astype(float)
    if not width.any():
        return 0.0
    k = max(1, int(smooth))
    if k > 1:
        width = np.convolve(width, np.ones(k) / k, mode='same')
    row = int(np.flatnonzero(width >= near_max * width.max())[-1])
    return float((row + 0.5) / len(width))


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """Set the background pixels that are not 4-connected to the border, (H, W) uint8."""
    inv = (mask == 0).astype(np.uint8)
    n, lab = cv2.connectedComponents(inv, connectivity=4)
    border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    hole = np.ones(n, bool)
    hole[border] = False
    hole[0] = False
    return (mask.astype(bool) | hole[lab]).astype(np.uint8)


def _grow(accepted: np.ndarray, seed: np.ndarray, allowed: np.ndarray | None,
          cfg: ColourConfig) -> np.ndarray:
    """Return the road grown from the accepted pixels, (H, W) bool.

    Opened, cut to the connected components holding the seed, closed (holes filled when
    configured), inside ``allowed``.
    """
    m = accepted.astype(np.uint8)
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
    return m.astype(bool)


def visible_ground(allowed: np.ndarray) -> tuple[int, int] | None:
    """Return the ground rows ``(top, bottom)`` of the region a road may take, or None.

    ``top`` is the first row ``allowed`` (H, W) bool holds (the horizon); ``bottom`` the
    row after the last one on which it covers at least half the width (the visible ground
    ends above a static region such as a hood).  None when no row is half covered.
    """
    w = allowed.shape[1]
    seen = np.flatnonzero(2 * np.count_nonzero(allowed, axis=1) >= w)
    if not len(seen):
        return None
    return int(np.argmax(allowed.any(axis=1))), int(seen[-1]) + 1


def _spill_rows(allowed: np.ndarray | None, shape: tuple[int, int],
                cfg: ColourConfig) -> tuple[int, int] | None:
    """Return the rows ``[a, b)`` of the spill test, or None when there are none.

    ``cfg.spill_rows`` are fractions of the ground rows (:func:`visible_ground`); the
    whole frame without ``allowed``.
    """
    ground = (0, shape[0]) if allowed is None else visible_ground(allowed)
    if ground is None:
        return None
    top, bottom = ground
    lo, hi = cfg.spill_rows
    a, b = int(top + lo * (bottom - top)), int(top + hi * (bottom - top))
    return (a, b) if b > a else None


def _spilled(road: np.ndarray, rows: tuple[int, int], cfg: ColourConfig) -> bool:
    """Tell whether the road is too wide just below the horizon to be a path seen from on it.

    A straight path's width on a row grows linearly with the row's distance below the
    horizon, from 0 at its vanishing point.  Over the ``rows`` of :func:`_spill_rows`
    (``cfg.spill_rows`` of the ground) its mean width is then about 0.22 of its width at
    the bottom; a mean above ``cfg.spill_width`` of the frame's width means a path more
    than twice as wide as the frame's bottom -- the road model accepted the meadow or
    brush beside the path (which a tighter threshold on the same model may leave out), or
    the path fills the view (which a tighter threshold keeps).
    """
    a, b = rows
    return float(np.count_nonzero(road[a:b]) / ((b - a) * road.shape[1])) > cfg.spill_width


def colour_road(image: np.ndarray, seed: np.ndarray, allowed: np.ndarray | None = None,
                config: ColourConfig | None = None, feat: Features | None = None
                ) -> ColourRoad:
    """Grow the road from ``seed`` by appearance consistency.

    The pixels the seed's model accepts, opened, cut to the connected components that hold
    the seed and closed.  A road that has spilled over the ground beside the path
    (:func:`_spilled`: too wide just below the horizon for a path seen from on it) is grown
    again from the same model at ``config.spill_thresholds`` in turn, and the first road
    that does not spill replaces it: a meadow or brush of nearly the path's colour lies
    further from the model than the path does.

    Parameters
    ----------
    image : (H, W, 3) uint8 BGR
        A grey image gives an empty, zero-confidence result (no chromaticity).
    seed : (H, W) bool
        Pixels that are road with high probability.
    allowed : (H, W) bool, optional
        Pixels the road may occupy (e.g. below the horizon).
    config : ColourConfig, optional
    feat : Features, optional
        :func:`~bendpath_ros.core.appearance.features` of ``image`` when already computed.

    Returns
    -------
    ColourRoad
    """
    cfg = config or ColourConfig()
    h, w = seed.shape
    empty = ColourRoad(np.zeros((h, w), bool), np.full((h, w), np.inf, np.float32), 0.0)
    feat = features(image, cfg) if feat is None else feat
    model = fit(feat, seed, cfg)
    if model is None:
        return empty
    d2 = model.distance(feat)
    road = _grow(model.accepts(feat, d2), seed, allowed, cfg)
    rows = _spill_rows(allowed, (h, w), cfg) if cfg.spill_width < 1.0 else None
    if rows is not None and _spilled(road, rows, cfg):
        for threshold in cfg.spill_thresholds:
            if threshold >= cfg.threshold:
                continue
            tighter = _grow(model.accepts(feat, d2, threshold), seed, allowed, cfg)
            if tighter.any() and not _spilled(tighter, rows, cfg):
                road = tighter
                break
    outside = ~road if allowed is None else (allowed & ~road)
    return ColourRoad(road, d2, model.consistency, model.separation(d2, outside),
                      model=model, green=feat.green)
