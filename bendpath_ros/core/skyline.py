"""Sloping gradient from the terrain skyline against the near plane's horizon (beyond the paper).

The paper reads ``G`` from the vanishing point of a bending surface (000, Eq. 32-33);
:mod:`~bendpath_ros.core.path_outline` from the path's width per row and
:mod:`~bendpath_ros.core.fence_posts` from the heights of posts.  All three measure the
path (or its fences) itself and lose it where a far bend turns it sideways.  The ground
around the path carries the same slope and ends in a line across the whole image.

Geometry (the reading used here)
--------------------------------
Let ``y_1`` be the near plane's horizon row at its vanishing column (the row where the
near path's width vanishes) and ``f`` the focal length.  Where the ground ahead is the
near plane, its far edge -- the line where it meets what lies beyond it, a treeline, a
forest edge, the sky -- is that horizon: whatever stands far away stands on it.

- A plane of gradient ``theta > 0`` ahead lifts the ground up to its own vanishing line,
  ``f tan(theta)`` above ``y_1``, and hides what stood on the near plane's horizon.
- A plane of gradient ``theta < 0`` starting at depth ``Z_0`` ends the ground at its crest,
  ``f H / Z_0`` below ``y_1`` (camera height ``H``) when it falls faster than the sight line
  to the crest, else at its own vanishing line ``f tan(theta)`` below: the skyline's
  elevation is ``-min(|theta|, atan(H / Z_0))``, and what lies beyond shows down to it.

The skyline's elevation against the near horizon thus tells the sign of the slope ahead
without the path: level within a tolerance, a crest below it, none near it for a rise.
A crest's depression is a bound (the slope is at least as steep); a rise's far edge, where
its ground meets the sky, lies at its gradient.

The line (:func:`find_skyline`)
-------------------------------
The image is cut into :attr:`SkylineConfig.bands` vertical bands; each row of a band is
its median Lab lightness (posts and ropes, a few pixels wide, drop out).  A line is
straight and nearly horizontal (camera roll: at most :attr:`SkylineConfig.max_tilt` rows
per column); its score is the sum over the bands of the lightness step across it, the mean
of :attr:`SkylineConfig.step_rows` rows (at 480 image rows; scaled with the height)
below minus as many above.  A line counts when the
step reaches :attr:`SkylineConfig.min_step` in :attr:`SkylineConfig.min_support` of the
bands it crosses; the best of all rows and tilts (a vectorised Hough search, at most
``2 f tan(...)`` rows by 17 tilts by the bands) wins.  The step is signed, darker above:
the far edge of a hazy or sunlit ground against a treeline or a forest, and the crest of
a down-slope against what lies beyond.  Either polarity counts for the level test
(:attr:`SkylineConfig.min_level_step`): a bright sky directly on the ground, with no dark
band, is a level skyline too.

Verdict (:func:`skyline_slope`)
-------------------------------
- ``'crest'``: the darker-above line lies more than :attr:`SkylineConfig.level_rad`
  below the near horizon (searched down to :attr:`SkylineConfig.max_drop_rad`);
  ``G = -depression``, at least 1.5 dead bands steep (the advice is to brake), like
  :func:`~bendpath_ros.core.path_outline.crest_end`.
- ``'level'``: a line of either polarity within ``level_rad`` of the near horizon.
- ``'rise'``: no line within ``level_rad`` of the horizon nor below it, while that whole
  window lies in the image: the terrain ahead hides the horizon.  ``G`` is the elevation
  of the rising ground's far edge -- the strongest line of either polarity up to
  :attr:`SkylineConfig.max_rise_rad` above the horizon, where the sloped plane's own
  vanishing line meets the sky (:func:`_rise_edge`); at least 1.5 dead bands.  Without
  such a far edge there is no verdict: no line at all near the horizon is what fog, a
  uniform or a featureless image show too, so it is no evidence of a rise.
- ``'none'``: no usable horizon (outside the image, not finite) or an image too small.

How the frame's slope uses it (``core.slope_cues``): only on frames that every other cue
left level or without a slope -- also where the outline's profile decided "level" -- and
only where the path outline's near width line and the board plane's vanishing point agree
on the horizon row (:attr:`SkylineConfig.horizon_agree_frac`); a crest or a rise then
gives the slope, a level skyline speaks only where no other cue did.  Neither publishes a
surface (the skyline is no part of the path).  The measurements behind the rule, and the
variants tried, are in ``docs/experiments.md`` ("Terrain skyline").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from bendpath_ros.core._config import param
from bendpath_ros.core.lines import prepare_bgr
from bendpath_ros.core.types import DEAD_BAND_RAD

__all__ = ['SkylineConfig', 'SkylineLine', 'SkylineSlope', 'SKYLINE_KINDS', 'band_lightness',
           'lightness_steps', 'find_skyline', 'skyline_slope']

#: Verdicts of :func:`skyline_slope`; the first two give the frame a slope.
SKYLINE_KINDS = ('crest', 'rise', 'level', 'none')
_TILTS = 17          # tilts tried between -max_tilt and +max_tilt
_STEP_CAP = 40.0     # a band's step counts at most this much towards a line's score


@dataclass(frozen=True)
class SkylineConfig:
    """Parameters of the terrain-skyline slope stage (module docstring)."""

    enabled: bool = param(True, 'where every other stage left the frame level, read a crest '
                          "or a rise from the terrain skyline against the near plane's "
                          'horizon')
    horizon_agree_frac: float = param(0.04, "the outline's and the board plane's near "
                                      'horizon rows must agree within this fraction of the '
                                      'image height', 0.0, 1.0)
    bands: int = param(32, 'vertical bands; each row of a band is its median lightness',
                       4, 256)
    step_rows: int = param(4, 'rows on each side of the line for the lightness step, at 480 '
                           'image rows (scaled with the image height, at least 2)', 1, 32)
    min_step: float = param(8.0, 'lightness step (Lab L, 0-255), darker above, that a band '
                            'needs to support a skyline', 0.1, 255.0)
    min_level_step: float = param(12.0, 'lightness step of either polarity that a band needs '
                                  'to support a level skyline', 0.1, 255.0)
    min_support: float = param(0.6, 'fraction of the bands a line crosses that must support '
                               'it', 0.05, 1.0)
    max_tilt: float = param(0.04, 'largest tilt of the skyline, rows per column (camera '
                            'roll)', 0.0, 0.5)
    level_rad: float = param(float(np.deg2rad(3.0)), 'a skyline within this angle of the near '
                             'horizon is level; lower is a crest, none up to it a rise, rad',
                             0.001, 0.5)
    max_drop_rad: float = param(float(np.deg2rad(10.0)), 'deepest crest searched below the '
                                'near horizon, rad', 0.01, 1.0)
    max_rise_rad: float = param(float(np.deg2rad(15.0)), "highest far edge of a rise's ground "
                                'searched above the near horizon (its elevation is the '
                                "rise's G), rad", 0.01, 1.0)


@dataclass(frozen=True)
class SkylineLine:
    """A straight line found by :func:`find_skyline`.

    ``row`` is its row at the vanishing column, ``tilt`` its rows per column, ``support``
    the fraction of the crossed bands whose step reaches the threshold, ``score`` the sum
    of the (capped) steps.
    """

    row: float
    tilt: float
    support: float
    score: float


@dataclass(frozen=True)
class SkylineSlope:
    """Verdict of :func:`skyline_slope` (module docstring).

    ``kind`` is one of :data:`SKYLINE_KINDS`; ``slope_rad`` is ``G`` for a crest or a
    rise, 0 for level, None otherwise; ``elevation_rad`` is the skyline's angle above (+)
    or below (-) the near horizon (None without a line); ``line`` the darker-above line
    (or, for a level verdict without one, the line of either polarity); ``horizon_row``
    and ``vp_col`` the near horizon it was measured against.
    """

    kind: str
    slope_rad: float | None
    elevation_rad: float | None = None
    line: SkylineLine | None = None
    horizon_row: float = float('nan')
    vp_col: float = float('nan')
    reason: str = ''

    @property
    def decides(self) -> bool:
        """Tell whether the verdict gives the frame a slope (a crest or a rise)."""
        return self.kind in ('crest', 'rise') and self.slope_rad is not None


def band_lightness(image: np.ndarray, rows: tuple[int, int], bands: int) -> np.ndarray:
    """Return the median Lab lightness of each row of each vertical band, ``(R, bands)``.

    ``rows = (top, bottom)`` (bottom exclusive, clipped to the image); the image's columns
    are cut into ``bands`` equal bands, a remainder of fewer than ``bands`` columns on the
    right is left out.  A column median drops thin posts and ropes.
    """
    img, _ = prepare_bgr(image)
    h, w = img.shape[:2]
    top, bottom = max(0, int(rows[0])), min(h, int(rows[1]))
    bw = w // bands
    if bottom <= top or bw < 1:
        return np.zeros((0, bands), np.float32)
    light = cv2.cvtColor(np.ascontiguousarray(img[top:bottom, :bw * bands]),
                         cv2.COLOR_BGR2LAB)[..., 0]
    strips = light.reshape(bottom - top, bands, bw)
    return np.partition(strips, bw // 2, axis=2)[:, :, bw // 2].astype(np.float32)


def lightness_steps(profile: np.ndarray, step_rows: int) -> np.ndarray:
    """Return, per row and band, the mean lightness of ``step_rows`` rows below minus above.

    Row ``r`` of the result is the step across the boundary between rows ``r - 1`` and
    ``r`` (positive: darker above).  The profile is smoothed over three rows first; rows
    without ``step_rows`` rows on both sides get 0.
    """
    p = cv2.blur(np.ascontiguousarray(profile, np.float32), (1, 3))
    n, k = p.shape[0], int(step_rows)
    steps = np.zeros_like(p)
    if n < 2 * k + 1:
        return steps
    c = np.vstack([np.zeros((1, p.shape[1]), np.float32), np.cumsum(p, axis=0)])
    r = np.arange(k, n - k + 1)      # c[r] sums the rows above r, c[r + k] - c[r] k below
    steps[r] = ((c[r + k] - c[r]) - (c[r] - c[r - k])) / k
    return steps


def find_skyline(steps: np.ndarray, rows: np.ndarray, band_x: np.ndarray, vp_col: float,
                 max_tilt: float, min_step: float, min_support: float) -> SkylineLine | None:
    """Find the best straight line through the step map (module docstring, "The line").

    ``steps`` ``(R, B)`` from :func:`lightness_steps`; ``rows`` the candidate rows of the
    line at ``vp_col``, counted in rows of ``steps``; ``band_x`` ``(B,)`` the bands'
    centre columns.  Every row of ``rows`` and each of 17 tilts in ``[-max_tilt,
    max_tilt]`` is a candidate; a candidate needs ``min_support`` of the bands it crosses
    inside the map with a step of at least ``min_step``; the largest sum of capped steps
    wins.  Returns None when no candidate qualifies.
    """
    n, nb = steps.shape
    if rows.size == 0 or n == 0:
        return None
    tilts = np.linspace(-max_tilt, max_tilt, _TILTS) if max_tilt > 0 else np.zeros(1)
    idx = np.rint(rows[:, None, None] + tilts[None, :, None]
                  * (band_x - vp_col)[None, None, :]).astype(np.int64)
    inside = (idx >= 0) & (idx < n)
    vals = np.where(inside, steps[np.clip(idx, 0, n - 1), np.arange(nb)], 0.0)
    crossed = inside.sum(axis=2)
    support = ((vals >= min_step) & inside).sum(axis=2) / np.maximum(crossed, 1)
    # capped (no band dominates); ties of saturated bands go to the largest raw step
    score = np.clip(vals, -_STEP_CAP, _STEP_CAP).sum(axis=2) + 1e-3 * vals.sum(axis=2)
    ok = (support >= min_support) & (crossed >= max(2, nb // 2))
    if not ok.any():
        return None
    score = np.where(ok, score, -np.inf)
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    return SkylineLine(row=float(rows[i]), tilt=float(tilts[j]), support=float(support[i, j]),
                       score=float(score[i, j]))


def _elevation(row: float, horizon_row: float, vp_col: float, f: float,
               centre: tuple[float, float]) -> float:
    """Angle of image row ``row`` above row ``horizon_row`` at column ``vp_col`` (rad).

    Eq. 33 with ``D = f``, read as in ``core.path_outline``: the difference of the two
    sight lines' elevations in the camera, ``atan((c_y - row) / d) - atan((c_y - y_1) /
    d)`` with ``d = hypot(f, vp_col - c_x)`` and ``c`` the image centre (a pitched camera's
    rows are not evenly spaced in angle).
    """
    d = math.hypot(f, vp_col - centre[0])
    return math.atan((centre[1] - row) / d) - math.atan((centre[1] - horizon_row) / d)


def _step_rows(step_rows: int, height: int) -> int:
    """Return ``step_rows`` (given at 480 image rows) for an image ``height`` rows high.

    The step then spans the same angle at every resolution, so the verdict does not
    depend on the image size (docs/experiments.md, "Moved from the code").
    """
    return max(2, int(round(step_rows * height / 480.0)))


def _none(reason: str, horizon_row: float = float('nan'), vp_col: float = float('nan')
          ) -> SkylineSlope:
    return SkylineSlope('none', None, horizon_row=horizon_row, vp_col=vp_col, reason=reason)


@dataclass(frozen=True)
class _StepMap:
    """The lightness steps of the image rows ``[top, top + len(steps))``, per band."""

    steps: np.ndarray      # (R, B), lightness_steps of band_lightness
    top: int               # image row of steps[0]
    band_x: np.ndarray     # (B,) band centre columns
    k: int                 # step_rows used


def _step_map(img: np.ndarray, y1: float, above_px: float, below_px: float, k: int,
              cfg: SkylineConfig) -> _StepMap | None:
    """Return the step map of the rows from ``above_px`` above to ``below_px`` below ``y1``.

    The rows are widened by the tilt's reach across the image and the step's ``k`` rows
    and clipped to the image; None when fewer than ``2 k + 3`` rows remain.
    """
    h, w = img.shape[:2]
    slack = cfg.max_tilt * w + k + 2
    top = max(0, int(math.floor(y1 - above_px - slack)))
    bottom = min(h, int(math.ceil(y1 + below_px + slack)))
    if bottom - top < 2 * k + 3:
        return None
    steps = lightness_steps(band_lightness(img, (top, bottom), cfg.bands), k)
    return _StepMap(steps, top, (np.arange(cfg.bands) + 0.5) * (w // cfg.bands), k)


def _best_line(sm: _StepMap, first: float, last: float, xv: float, cfg: SkylineConfig,
               either: bool) -> SkylineLine | None:
    """Return :func:`find_skyline`'s line with its row at ``xv`` in image rows [first, last].

    ``either``: steps of either polarity (``min_level_step``), else darker above
    (``min_step``).  Rows without ``k`` step rows of the map on both sides are left out.
    """
    n = sm.steps.shape[0]
    lo = max(float(sm.k), first - sm.top)
    hi = min(float(n - sm.k), last - sm.top)
    rows = np.arange(math.ceil(lo), math.floor(hi) + 1, dtype=np.float64)
    steps, min_step = (np.abs(sm.steps), cfg.min_level_step) if either else (sm.steps,
                                                                              cfg.min_step)
    line = find_skyline(steps, rows, sm.band_x, xv, cfg.max_tilt, min_step, cfg.min_support)
    return None if line is None else replace(line, row=line.row + sm.top)


def skyline_slope(image: np.ndarray, horizon_row: float, vp_col: float, focal_px: float,
                  config: SkylineConfig | None = None,
                  dead_band_rad: float = DEAD_BAND_RAD) -> SkylineSlope:
    """Read a crest, a rise or a level skyline against the near horizon (module docstring).

    ``horizon_row`` / ``vp_col``: the near plane's horizon row at its vanishing column;
    ``focal_px`` the focal length.  Never raises on a finite or non-finite horizon; an
    unsupported image raises ``ValueError`` (from ``prepare_bgr``).
    """
    cfg = config or SkylineConfig()
    img, _ = prepare_bgr(image)
    h, w = img.shape[:2]
    y1, xv, f = float(horizon_row), float(vp_col), float(focal_px)
    if not (math.isfinite(y1) and math.isfinite(xv) and math.isfinite(f) and f > 0):
        return _none('horizon or focal length not finite')
    k = _step_rows(cfg.step_rows, h)
    if w < cfg.bands or h < 4 * k + 4:
        return _none('image too small', y1, xv)
    if abs(xv - w / 2.0) > 100.0 * w:
        return _none('vanishing column far outside the image', y1, xv)
    level_px = f * math.tan(cfg.level_rad)
    drop_px = f * math.tan(max(cfg.max_drop_rad, cfg.level_rad))
    sm = _step_map(img, y1, level_px, drop_px, k, cfg)
    if sm is None or not (k < y1 - sm.top and sm.top + sm.steps.shape[0] - y1 > k):
        return _none('near horizon outside the image', y1, xv)
    floor = 1.5 * dead_band_rad
    centre = ((w - 1) / 2.0, (h - 1) / 2.0)
    line = _best_line(sm, y1 - level_px, y1 + drop_px, xv, cfg, either=False)
    if line is not None:
        elev = _elevation(line.row, y1, xv, f, centre)
        if elev < -cfg.level_rad:
            return SkylineSlope('crest', min(elev, -floor), elev, line, y1, xv,
                                'skyline below the near horizon')
        return SkylineSlope('level', 0.0, elev, line, y1, xv, 'skyline at the near horizon')
    if not (y1 - level_px - k >= 0 and y1 + level_px + k <= h):
        return _none('level window not inside the image', y1, xv)
    either = _best_line(sm, y1 - level_px, y1 + level_px, xv, cfg, either=True)
    if either is not None:
        return SkylineSlope('level', 0.0, _elevation(either.row, y1, xv, f, centre), either,
                            y1, xv, 'skyline at the near horizon (lighter above)')
    edge = _rise_edge(img, y1, xv, f, level_px, k, cfg)
    if edge is None:
        # No line anywhere near the horizon is no evidence of a rise (fog, a uniform or
        # featureless image give the same): no verdict.
        return _none('no skyline at or below the near horizon and no far edge above it',
                     y1, xv)
    elev = _elevation(edge.row, y1, xv, f, centre)
    return SkylineSlope('rise', max(elev, cfg.level_rad, floor), elev, edge, y1, xv,
                        'no skyline at or below the near horizon; far edge above it')


def _rise_edge(img: np.ndarray, y1: float, xv: float, f: float, level_px: float, k: int,
               cfg: SkylineConfig) -> SkylineLine | None:
    """Return the far edge of a rise's ground: the strongest line above the level window.

    An up-slope's ground ends at its own vanishing line, ``f tan(theta)`` above the near
    horizon, where it meets the sky (or whatever lies beyond); the line of either polarity
    (:attr:`SkylineConfig.min_level_step`) between ``level_rad`` and ``max_rise_rad`` above
    the horizon is taken for it.  None when no line qualifies there.
    """
    rise_px = f * math.tan(max(cfg.max_rise_rad, cfg.level_rad))
    sm = _step_map(img, y1, rise_px, -level_px, k, cfg)
    return None if sm is None else _best_line(sm, y1 - rise_px, y1 - level_px, xv, cfg,
                                              either=True)
