"""Sloping gradient from the outline of the path: the width of a constant-width path per row.

Beyond the paper (Sec. 3.6 finds ``G`` from the vanishing point ``Psi`` of a bending
surface's two receding edges, Eq. 32-33).  Those edges are the weak part on real paths:
far kerbs are seldom whole segments, plank ends are ragged, bends curve them.  The path's
*outline* is dense evidence of the same geometry: a path of constant width on one plane
has an image width that is linear in the image row and vanishes at that plane's
vanishing row (the row of its ``Psi``).  A sloped section ahead is a second plane, so the
width profile has a kink where it starts and the far part's line vanishes at a different
row, higher for an up-slope, lower for a down-slope.  A down-slope steeper than the line of
sight is hidden behind its crest: the path ends while it is still wide.

Steps (:func:`outline_slope`):

1. :func:`path_score` -- per-pixel log-likelihood ratio "path" versus "ground" of two
   Gaussians in Lab (lightness weighted by :attr:`OutlineConfig.lightness_weight`),
   learned from the near board plane of :func:`~bendpath_ros.core.slope.board_edge_planes`
   (inside its edges) and the ground beside it; pixels far from the path colour
   (Mahalanobis squared above :attr:`OutlineConfig.gate_d2`) are not path.
2. :func:`track_outline` -- from the nearest board row upwards, each row's left and right
   edge is the strongest path/ground step (a box of :attr:`OutlineConfig.step_px` pixels
   inside path-like, outside ground-like) within a small window around the edge predicted
   from the rows below; an edge without a step keeps its prediction (a post or rope in
   front), the track ends when both are missing or the inside stops looking like path for
   :attr:`OutlineConfig.max_miss_rows` rows.  A loop over rows (at most the image height,
   a few array operations each); the step responses are computed for the whole image at
   once.  Second tracker (``track_mode='dp'``, :func:`_track_dp`): each edge is the
   column path of the strongest steps that departs from the line through its start and
   the near vanishing point by at most :attr:`OutlineConfig.dp_max_step` px per row, each
   pixel of departure costing :attr:`OutlineConfig.dp_cost` -- dynamic programming, a
   global optimum over the rows, so a rope or post hiding an edge does not end the track
   and a rail touching the edge for some rows does not pull it away; the row tracker's
   free drift follows sharp bends better.  ``'both'`` (default) combines their verdicts
   (:func:`outline_slope`).
3. :func:`fit_width_profile` -- heading-corrected widths ``w(y) cos(theta(y))`` (a bend
   widens a row's cut of the path by ``1 / cos theta``; ``theta`` from the centre line
   back-projected onto the near plane) are fitted by ``w = A + B y + C (y_b - y)+`` with the
   break row ``y_b`` searched on a grid (robust: residuals beyond 2.5 MAD are dropped and
   the fit repeated).  The near line vanishes at ``y_1 = -A / B`` (the near plane's
   horizon row), the far line at ``y_2``; ``G`` is Eq. 33 with ``D = f`` between the two
   vanishing rows at the near plane's vanishing column.
4. :func:`crest_end` -- the track ends (lost, not thinned out) while the path is still
   at least :attr:`OutlineConfig.crest_min_width_px` wide and half as wide as the near
   plane would be there (a visible down-slope thins out to its own horizon), at least
   :attr:`OutlineConfig.crest_min_drop_frac` of the image height below ``y_1``, with its
   centre where the near centre line predicts (a bend turning out of sight is no crest)
   and the rows just above not path-like: a down-slope hidden behind its crest.  ``G`` is
   then at most minus the depression of the sight line to the crest (and at least 1.5 dead
   bands steep, so the advice is to brake); the true slope is steeper.

Without a board plane (or no outline from it) the near plane comes from the colour just
in front of the camera (:func:`seed_plane`, :attr:`OutlineConfig.seed_fallback`); only a
clear verdict from it is used.  Since session 10 (:func:`seeded_outline`; measured in
``docs/experiments.md``, "Outline on boardless paths"): the seed's near edges are searched
up to mid-image (a wide path leaves the image at the bottom), up to three colour gates are
tried, a seeded profile must agree with the seed's vanishing row, its fit drops the rows
from where the width grows upwards (an edge on a post), and a weak one whose fitted rows
reach most of the way to its horizon is kept as a weak level verdict.

Focal length: :func:`~bendpath_ros.core.slope.prior_focal` (the camera's when known,
else ``SlopeConfig.focal_frac * max(H, W)``; the vanishing points' own estimate was
measured to be worse on generated, rendered and real road frames).

How the frame's slope uses it: :func:`~bendpath_ros.core.slope_cues.verdict.outline_verdict`
turns the outline into a verdict (a deciding profile: slope or level; a crest; a weak
profile: a weak level verdict), and :func:`~bendpath_ros.core.slope_cues.arbitrate.arbitrate`
gives a deciding outline precedence over the other cues.  The measurements behind the
thresholds, and the variants tried and not kept, are in ``docs/experiments.md``
("Path outline").

The outline's far plane (the fitted rows above the break row of a deciding profile,
:func:`far_section_polygon`) is reported by the pipeline as a bending surface with the
outline's G and its tilted 3D quad, so that the published surfaces carry the slope the
advice comes from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from bendpath_ros.core._config import param
from bendpath_ros.core._fit import robust_grid_lsq
from bendpath_ros.core.appearance import gaussian, mahalanobis_map
from bendpath_ros.core.lines import prepare_bgr
from bendpath_ros.core.slope import (
    DominantSlope,
    EdgePlane,
    SlopeConfig,
    _edge_x,
    _rays,
    motion_for_slope,
    prior_focal,
    robot_plane_normal,
)
from bendpath_ros.core.types import DEAD_BAND_RAD

__all__ = ['OutlineConfig', 'PathTrack', 'WidthProfile', 'OutlineSlope', 'path_score',
           'profile_is_clear', 'outline_decides', 'far_section_polygon', 'track_outline',
           'track_outlines', 'fit_width_profile', 'crest_end', 'outline_slope', 'choose_slope',
           'seed_plane', 'combine_verdicts', 'profile_reach', 'seeded_outline_kept',
           'seeded_outline']

_SCORE_CLIP = 8.0
TRACK_MODES = ('steps', 'dp', 'both')


@dataclass(frozen=True)
class OutlineConfig:
    """Parameters of the path-outline slope estimator (module docstring)."""

    enabled: bool = param(True, 'estimate the slope from the path outline (width profile)')
    half_resolution: bool = param(True, 'learn and apply the path colour model on the image '
                                   'halved (about 4 ms less at 640x480)')
    lightness_weight: float = param(0.5, 'weight of Lab lightness against the two chroma axes '
                                     'in the path colour model', 0.0, 4.0)
    gap_rows: int = param(9, 'vertical closing of the path score for the path-inside test '
                           '(fills plank gaps up to this many rows)', 1, 63)
    gate_d2: float = param(25.0, 'Mahalanobis distance squared to the path colour beyond '
                            'which a pixel is not path', 1.0, 1000.0)
    step_px: int = param(5, 'box width (pixels) on each side of an edge for the path/ground '
                          'step', 1, 32)
    min_step: float = param(1.0, 'smallest step (mean log-likelihood ratio inside minus '
                             'outside) that is an edge', 0.0, 16.0)
    window_px: float = param(1.5, 'edge search half-window around the prediction, pixels',
                              0.5, 50.0)
    window_frac: float = param(0.02, 'plus this fraction of the predicted width', 0.0, 1.0)
    trend_gain: float = param(0.3, "weight of the newest row in the edges' per-row drift",
                               0.0, 1.0)
    max_miss_rows: int = param(4, 'rows without an edge (or path inside) that end the track',
                                0, 100)
    track_mode: str = param('both', "edge tracker: 'steps' (row by row, follows bends), 'dp' "
                             "(dynamic programming along the vanishing lines, carries through "
                             "occlusions) or 'both' (both verdicts combined, "
                             'outline_slope)')
    max_blind_rows: int = param(12, 'dp: rows with path inside but no edge step on either '
                                 'side that end the track', 0, 100)
    dp_reach_frac: float = param(0.15, 'dp: largest offset of an edge from its guide line, '
                                  'fraction of the image width', 0.01, 1.0)
    dp_max_step: int = param(4, 'dp: largest change of the offset per row, pixels', 1, 32)
    dp_row_step: int = param(1, 'dp: rows per dynamic-programming step (each row is then '
                             'refined to its response peak within a pixel)', 1, 8)
    dp_cost: float = param(3.0, 'dp: cost of one pixel of offset change, in step-response '
                           'units', 0.0, 100.0)
    dp_cap: float = param(6.0, 'dp: step responses are capped at this (one strong structure '
                          'does not outweigh many rows of edge)', 0.1, 16.0)
    veto_rows: int = param(6, "both: rows beyond a crest from which the other tracker's "
                           'measured edges count against it', 0, 100)
    veto_min: int = param(5, 'both: this many measured rows of the other tracker beyond a '
                          'crest veto it (a bend it followed, not a crest)', 1, 10000)
    seed_fallback: bool = param(True, 'without a board plane or an outline from it, seed the '
                                'outline from the colour in front of the camera (seed_plane); '
                                'only a clear verdict is used')
    seed_track_mode: str = param('steps', 'track_mode of the outline on a seed plane')
    seed_gate_d2: float = param(9.0, 'seed_plane: Mahalanobis distance squared to the seed '
                                'colour within which a pixel is path', 1.0, 1000.0)
    seed_retry_tight_d2: float = param(6.0, 'seed_plane is tried again with this (tighter) '
                                       'gate when seed_gate_d2 gives no kept outline '
                                       '(seeded_outline); 0 = not', 0.0, 1000.0)
    seed_retry_loose_d2: float = param(16.0, 'then with this (looser) gate; 0 = not', 0.0,
                                       1000.0)
    seed_top_frac: float = param(0.5, 'seed_plane: top of the rows searched for the near '
                                 'edges, fraction of the image height', 0.3, 0.9)
    seed_rows: int = param(30, 'seed_plane: the lowest rows with both edges inside the image '
                           'used (on the image halved); 0 = all', 0, 1000)
    seed_run: bool = param(False, 'seeded_outline: where a gate gives no seed plane, try it '
                           "again with each row's edge points at the ends of the path "
                           "pixels' run through the centre column (a trunk or verge of the "
                           "path's colour that touches the path no longer carries the row "
                           'to the image border)')
    seed_widen_trim: float = param(0.1, 'widen_trim of the outline on a seed plane (an edge '
                                   'that climbs a post or a trunk)', 0.0, 10.0)
    seed_level_reach: float = param(0.75, 'a seeded profile too weak to decide is kept as '
                                    'a weak level verdict when its fitted rows reach this '
                                    'fraction of the way to its near vanishing row; 0 = '
                                    'never', 0.0, 2.0)
    seed_agree: float = param(0.5, "largest difference of the seed's vanishing row and the "
                              "seeded profile's near vanishing row, fraction of the track's "
                              'rows to the latter', 0.0, 10.0)
    seed_long_far: bool = param(True, 'a seeded profile decides only with min_far_rows far '
                                'rows (not by a short far part, short_far_rows)')
    seed_level_agree: float = param(0.1, 'seed_agree for the weak level verdict of '
                                    'seed_level_reach', 0.0, 10.0)
    monochrome_crests: bool = param(False, 'a crest of the outline decides on a monochrome '
                                   'frame too (off: lightness alone does not tell where the '
                                   'path ends)')
    min_width_px: float = param(4.0, 'rows narrower than this are not used in the fit',
                                 1.0, 1000.0)
    max_heading_rad: float = param(0.6, 'rows whose path heading (bend) exceeds this are not '
                                    'used in the fit', 0.0, 1.5)
    near_frac: float = param(0.4, 'lowest fraction of the rows from the first row to the near '
                              'horizon taken as the near plane', 0.05, 0.9)
    break_grid: int = param(40, 'break rows tried by the hinge fit', 2, 400)
    min_far_rows: int = param(12, 'rows above the break a profile verdict needs', 1, 1000)
    min_gain: float = param(0.4, 'fraction of the straight-line residual the hinge must '
                             'explain for a profile verdict', 0.0, 1.0)
    steep_rise_rad: float = param(0.0, 'G reported for a rise whose far width line does not '
                                  'narrow (vanishing row out of reach), rad; 0 = no verdict',
                                  0.0, 1.0)
    short_far_rows: int = param(4, 'a far part this short decides when it departs by '
                                 'short_min_sigmas residual deviations', 1, 1000)
    short_min_sigmas: float = param(40.0, 'departure of a short far part from the near line, '
                                     'in residual standard deviations', 0.0, 1e6)
    crest_min_width_px: float = param(12.0, 'a crest needs the path at least this wide where '
                                       "it ends, pixels, and half the near plane's width there",
                                       1.0, 10000.0)
    crest_min_drop_frac: float = param(0.085, 'a crest ends at least this fraction of the '
                                        'image height below the near horizon', 0.0, 1.0)
    crest_straight_tol: float = param(0.3, "a crest's end deviates from the near centre "
                                       'line by at most this fraction of the width', 0.0, 5.0)
    crest_above_max: float = param(0.15, 'largest fraction of path-like rows just above a '
                                    'crest', 0.0, 1.0)
    widen_trim: float = param(0.0, 'fit: the track rows from where its width grows upwards '
                              'by this fraction (plus 2 px) are not used; 0 = off', 0.0, 10.0)
    max_rows: int = param(480, 'images taller than this are tracked at a reduced scale',
                           32, 8192)

    def __post_init__(self):
        for name in ('track_mode', 'seed_track_mode'):
            if getattr(self, name) not in TRACK_MODES:
                raise ValueError(f'OutlineConfig.{name}={getattr(self, name)!r} is not one of '
                                 f'{TRACK_MODES}')


@dataclass(frozen=True)
class PathTrack:
    """The path's left and right edge per image row, nearest row first.

    Attributes
    ----------
    rows : (R,) int, image rows (decreasing).
    left, right : (R,) float, edge columns (sub-pixel).
    held : (R,) bool, an edge kept its prediction (no step found on that side).
    end : str, why the track stopped: ``'top'`` (image top), ``'thin'``, ``'lost'``.
    """

    rows: np.ndarray
    left: np.ndarray
    right: np.ndarray
    held: np.ndarray
    end: str


@dataclass(frozen=True)
class WidthProfile:
    """The hinge fit of the width profile (module docstring, step 3).

    Attributes
    ----------
    near_row, far_row : float, vanishing rows of the near and the far width lines.
    near_slope : float, the near line's width per row (pixels / row).
    break_row : float, row where the far plane starts.
    hinge : float, ``C`` (pixels of width per row; > 0 widens ahead = up-slope).
    gain : float, ``1 - rss_hinge / rss_line`` on the kept rows.
    far_rows : int, kept rows above the break.
    deviation_px : float, how far the far line departs from the near one at the farthest
        kept row, ``|C| (y_b - y_top)``, pixels of width.
    sigma_px : float, residual standard deviation of the fit, pixels.
    slope_rad : float, ``G`` of the far plane (see :func:`profile_is_clear` for when it
        is evidence).
    used : (R,) bool, the track rows that entered the fit.
    heading : (R,) float, heading of the path centre per track row, rad.
    """

    near_row: float
    near_slope: float
    far_row: float
    break_row: float
    hinge: float
    gain: float
    far_rows: int
    deviation_px: float
    sigma_px: float
    slope_rad: float
    used: np.ndarray
    heading: np.ndarray


@dataclass(frozen=True)
class OutlineSlope:
    """Verdict of the outline estimator: ``kind`` is ``'profile'``, ``'crest'`` or ``'none'``."""

    slope_rad: float | None
    kind: str
    support: float
    track: PathTrack | None = None
    profile: WidthProfile | None = None
    reason: str = ''
    scale: float = 1.0      # track and profile rows / columns = image coordinates x scale


def is_monochrome(image: np.ndarray) -> bool:
    """Tell whether ``image`` has no colour: one channel, or three equal ones.

    A monochrome camera, or one that publishes its grey image as bgr8 / rgb8.  Every
    fourth row and column is compared (a 640x480 frame: 0.1 ms).
    """
    img = np.asarray(image)
    if img.ndim == 2 or img.shape[2] == 1:
        return True
    s = img[::4, ::4, :3]
    return bool(np.array_equal(s[..., 0], s[..., 1]) and np.array_equal(s[..., 1], s[..., 2]))


def path_score(image: np.ndarray, near: EdgePlane, config: OutlineConfig | None = None
               ) -> np.ndarray | None:
    """Log-likelihood ratio path / ground per pixel, ``(H, W)`` float32, or None.

    Path samples: inside the near plane's edges (inner 80 %) on the rows from its farthest
    board end down to 30 % of the way to the image bottom below its nearest; ground: from
    0.15 to 1 path width outside each edge on the same rows.  Positive = path-like, clipped
    to +-8; beyond :attr:`OutlineConfig.gate_d2` from the path colour -8.  None when either
    sample has fewer than 20 pixels.
    """
    cfg = config or OutlineConfig()
    img = prepare_bgr(image)[0]
    h, w = img.shape[:2]
    # Rows the track can reach: from a third of the height above the near horizon down.
    top = 0
    if abs(near.vp[2]) > 1e-12:
        top = int(np.clip(near.vp[1] / near.vp[2] - h / 3.0, 0, h - 8))
    y_first = max(top - 3, 0)
    # The colour model works on the image halved (pyrDown also blurs); the score is
    # brought back to full resolution (edges keep sub-pixel positions after the blur).
    small = cv2.pyrDown(img[y_first:]) if cfg.half_resolution else cv2.GaussianBlur(
        img[y_first:], (5, 5), 0)
    s_f = 2.0 if cfg.half_resolution else 1.0
    lab = cv2.cvtColor(small, cv2.COLOR_BGR2Lab).astype(np.float32)
    lab[..., 0] *= cfg.lightness_weight
    hs, ws = lab.shape[:2]
    y0 = int(np.clip(near.y_range[0], 0, h - 1))
    y1 = int(np.clip(near.y_range[1] + 0.3 * (h - near.y_range[1]), y0 + 2, h))
    ys = np.arange(y0, y1, 2)
    xl, xr = _edge_x(near.left, ys) / s_f, _edge_x(near.right, ys) / s_f
    pw = (xr - xl)[:, None]
    cols = np.arange(ws)[None, :]
    inner = (cols > xl[:, None] + 0.1 * pw) & (cols < xr[:, None] - 0.1 * pw)
    outer = (((cols < xl[:, None] - 0.15 * pw) & (cols > xl[:, None] - pw))
             | ((cols > xr[:, None] + 0.15 * pw) & (cols < xr[:, None] + pw)))
    band = lab[np.clip(((ys - y_first) / s_f).astype(int), 0, hs - 1)]
    p_samples, g_samples = band[inner], band[outer]
    if len(p_samples) < 20 or len(g_samples) < 20:
        return None
    mp, ip, lp = gaussian(p_samples)
    mg, ig, lg = gaussian(g_samples)
    d_path = mahalanobis_map(lab, mp, ip)
    score = 0.5 * ((mahalanobis_map(lab, mg, ig) + lg) - (d_path + lp))
    score = np.clip(score, -_SCORE_CLIP, _SCORE_CLIP)
    score[d_path > cfg.gate_d2] = -_SCORE_CLIP
    score = score.astype(np.float32)
    if cfg.half_resolution:
        score = cv2.resize(score, (w, h - y_first), interpolation=cv2.INTER_LINEAR)
    else:
        score = cv2.blur(score, (3, 3))
    out = np.full((h, w), -_SCORE_CLIP, np.float32)
    out[y_first:] = score
    out[:top] = -_SCORE_CLIP
    return out


def _gated_step(inside: np.ndarray, outside: np.ndarray) -> np.ndarray:
    """``inside - outside`` where ``inside > 0 > outside``, else +0.0 (float32).

    A multiplication by the condition (a few times faster than ``np.where``); adding +0.0
    turns the -0.0 of a negative difference outside the condition into +0.0, so the values
    are those of ``np.where(cond, inside - outside, 0)`` bit for bit.
    """
    out = inside - outside
    out *= (inside > 0) & (outside < 0)
    out += np.float32(0.0)
    return out


class _StepSums:
    """Left / right edge step responses of a score band, computed where a tracker reads them.

    ``left[y, x]``: mean of ``score[y, x:x+k]`` minus mean of ``score[y, x-k:x]`` where the
    inside is path-like (> 0) and the outside ground-like (< 0), else 0; ``right`` mirrored
    (inside ``x-k+1..x``).  Columns beyond the image count as ground.  The responses are
    computed in blocks of :attr:`BLOCK` rows, on first use: the row tracker starts at the
    band's bottom row and often stops long before its top, the dynamic-programming
    tracker asks for all of them (:meth:`maps`).  Every block is computed with the same
    float32 operations, so the values do not depend on which rows were asked for first.
    """

    BLOCK = 32

    def __init__(self, score: np.ndarray, k: int) -> None:
        self.score = score
        self.k, self.h, self.w = int(k), int(score.shape[0]), int(score.shape[1])
        self._left = np.empty((self.h, self.w), np.float32)
        self._right = np.empty((self.h, self.w), np.float32)
        self._done = np.zeros(-(-self.h // self.BLOCK), bool)

    def _compute(self, blk: int) -> None:
        r0, r1 = blk * self.BLOCK, min((blk + 1) * self.BLOCK, self.h)
        k, w, pad = self.k, self.w, self.k + 1
        padded = cv2.copyMakeBorder(self.score[r0:r1], 0, 0, pad, pad, cv2.BORDER_CONSTANT,
                                    value=-_SCORE_CLIP)
        # box[:, c] = mean of padded[:, c : c + k] (a one-row box filter, summed in double
        # precision by OpenCV); score column x is padded column x + pad
        box = cv2.blur(padded, (k, 1), anchor=(0, 0), borderType=cv2.BORDER_CONSTANT)
        after = box[:, pad:pad + w + 1]            # score[x : x+k], x = 0..w
        before = box[:, pad - k:pad - k + w + 1]   # score[x-k : x]
        # the right edge's inside score[x-k+1 : x+1] is ``before`` one column on, its
        # outside score[x+1 : x+1+k] ``after`` one column on (the same sums)
        self._left[r0:r1] = _gated_step(after[:, :w], before[:, :w])
        self._right[r0:r1] = _gated_step(before[:, 1:], after[:, 1:])
        self._done[blk] = True

    def rows(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Row ``j``'s left and right responses, ``(W,)`` each."""
        blk = j // self.BLOCK
        if not self._done[blk]:
            self._compute(blk)
        return self._left[j], self._right[j]

    def maps(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the whole ``(left_map, right_map)``, each ``(H, W)`` float32."""
        for blk in np.flatnonzero(~self._done):
            self._compute(int(blk))
        return self._left, self._right


def _subpixel(resp: np.ndarray, i: int) -> float:
    """Sub-pixel position of the peak ``i`` of ``resp`` (a parabola's vertex).

    The parabola runs through the peak and its two neighbours; ``i`` itself at the ends of
    ``resp`` or where the three values do not form a peak.
    """
    if 0 < i < resp.size - 1:
        a, b, c = resp[i - 1:i + 2].tolist()
        d = a - 2.0 * b + c
        if d < 0:
            return i + 0.5 * (a - c) / d
    return float(i)


def _start_interval(row_score: np.ndarray, near: EdgePlane, y: int,
                    x_centre: float | None = None) -> tuple[float, float] | None:
    """Return the run of path-like pixels of row ``y`` around the near plane's centre.

    ``row_score`` is the score of that row (``(W,)``); ``x_centre`` replaces the plane's
    centre column when given.
    """
    xc = 0.5 * float(_edge_x(near.left, y) + _edge_x(near.right, y))
    if x_centre is not None:
        xc = float(x_centre)
    row = (row_score > 0).astype(np.uint8)[None]
    row = cv2.morphologyEx(row, cv2.MORPH_CLOSE, np.ones((1, 5), np.uint8))[0]
    d = np.diff(np.concatenate([[0], row, [0]]).astype(np.int8))
    st, en = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    hit = np.flatnonzero((st <= xc) & (en > xc))
    if hit.size == 0:
        return None
    return float(st[hit[0]]) - 0.5, float(en[hit[0]]) - 0.5


def _start_edges(left_row: np.ndarray, right_row: np.ndarray, run: tuple[float, float],
                 near: EdgePlane, y0: int, cfg: OutlineConfig) -> tuple[float, float]:
    """First row's edges: the strongest steps near the ends of the path run ``run``.

    ``run`` is the row's run of path-like pixels around the near plane's centre (the score
    is the better guide where the board ends missed the edges); the steps are searched
    within 15 % of its width (plus 5 px) of each end.  An end with no step of
    :attr:`OutlineConfig.min_step` there stays where the run ends.
    """
    w = left_row.size
    reach = 0.15 * max(run[1] - run[0], 1.0) + 5.0
    edges = []
    for resp, x, shift in ((left_row, run[0], -0.5), (right_row, run[1], 0.5)):
        a = int(np.clip(math.floor(x - reach), 0, w - 1))
        b = int(np.clip(math.ceil(x + reach), a + 1, w))
        seg = resp[a:b]
        i = int(seg.argmax())
        edges.append(a + _subpixel(seg, i) + shift if seg[i] >= cfg.min_step else x)
    if edges[1] - edges[0] < 2.0:
        return run
    return edges[0], edges[1]


def _start_drift(score: np.ndarray, near: EdgePlane, y0: int, run: tuple[float, float],
                 rows_up: int = 16) -> tuple[float, float]:
    """Per-row drift of the two edges at the start, from the path runs ``rows_up`` rows up.

    Falls back to the near plane's edge lines when that run is missing or implausible
    (narrower than a third, or wider than the start run).
    """
    dl = float(_edge_x(near.left, y0 - 1) - _edge_x(near.left, y0))
    dr = float(_edge_x(near.right, y0 - 1) - _edge_x(near.right, y0))
    y1 = y0 - rows_up
    if y1 < 0:
        return dl, dr
    up = _start_interval(score[y1], near, y1, x_centre=0.5 * (run[0] + run[1]))
    if up is None or not (run[1] - run[0]) / 3.0 < up[1] - up[0] <= run[1] - run[0]:
        return dl, dr
    return (up[0] - run[0]) / rows_up, (up[1] - run[1]) / rows_up


def track_outline(score: np.ndarray, near: EdgePlane, config: OutlineConfig | None = None
                  ) -> PathTrack:
    """Follow the path's two edges from the nearest board row upwards (module step 2).

    Parameters
    ----------
    score : (H, W) float32 from :func:`path_score`.
    near : EdgePlane, the near board plane (its lines seed the first row and the drift).
    config : OutlineConfig, optional; ``track_mode`` ``'dp'`` tracks by dynamic
        programming, ``'steps'`` and ``'both'`` row by row (:func:`track_outlines` gives
        both tracks from one set of step responses).

    Returns
    -------
    PathTrack
        Empty (``end='noinit'``) when the first row has no path run at the plane's centre.
    """
    cfg = config or OutlineConfig()
    mode = 'dp' if cfg.track_mode == 'dp' else 'steps'
    return track_outlines(score, near, cfg, (mode,))[mode]


def track_outlines(score: np.ndarray, near: EdgePlane, config: OutlineConfig | None = None,
                   modes: tuple[str, ...] = ('steps', 'dp')) -> dict[str, PathTrack]:
    """Tracks of :func:`track_outline` for each of ``modes`` (``'steps'``, ``'dp'``)."""
    cfg = config or OutlineConfig()
    start = _track_start(score, near, cfg)
    return {m: _track_from(start, near, m, cfg) for m in modes}


@dataclass(frozen=True)
class _TrackStart:
    """What both trackers start from: step responses, integral of the closed score, row 0."""

    steps: _StepSums
    cs: np.ndarray
    top: int
    y0: int
    edges: tuple[float, float]
    drift: tuple[float, float]


def _track_start(score: np.ndarray, near: EdgePlane, cfg: OutlineConfig) -> _TrackStart | None:
    """Step responses and the first row's edges; None when that row has no path run."""
    h, w = score.shape
    y0 = int(np.clip(near.y_range[1], 1, h - 2))
    visited = np.flatnonzero((score[:y0 + 1] > -_SCORE_CLIP).any(axis=1))
    top = int(visited[0]) if visited.size else 0
    band = score[top:y0 + 1]
    # "Path inside" is tested on a vertical closing of the score: it fills the dark gaps
    # between transverse planks (up to ``gap_rows`` rows) without moving the outline.  The
    # first row's path run is taken from it too: the nearest board end can lie on a gap,
    # whose raw row holds only a sliver of path (then no track started, or one far too
    # narrow; docs/experiments.md, "Path outline, moved from the code").
    closed = cv2.morphologyEx(band, cv2.MORPH_CLOSE, np.ones((int(cfg.gap_rows), 1), np.uint8))
    start = _start_interval(closed[-1], near, y0)      # closed[-1] is row y0
    if start is None:
        return None
    steps = _StepSums(band, int(cfg.step_px))
    cs = np.zeros((closed.shape[0], w + 1), np.float32)
    np.cumsum(closed, axis=1, dtype=np.float32, out=cs[:, 1:])
    edges = _start_edges(*steps.rows(closed.shape[0] - 1), start, near, y0, cfg)
    drift = _start_drift(score, near, y0, edges)
    return _TrackStart(steps, cs, top, y0, edges, drift)


def _track_from(start: _TrackStart | None, near: EdgePlane, mode: str, cfg: OutlineConfig
                ) -> PathTrack:
    """Run the ``mode`` tracker (``'dp'`` or ``'steps'``) from ``start``."""
    if start is None:
        return PathTrack(np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0, bool),
                         'noinit')
    if mode == 'dp':
        return _track_dp(*start.steps.maps(), start.cs, start.top, start.y0,
                         *start.edges, near, cfg)
    return _track_steps(start.steps, start.cs, start.top, start.y0, start.edges,
                        start.drift, cfg)


def _track_steps(steps: _StepSums, cs: np.ndarray, top: int, y0: int,
                 start: tuple[float, float], drift: tuple[float, float],
                 cfg: OutlineConfig) -> PathTrack:
    """Track both edges row by row (module step 2; see :func:`track_outline`)."""
    w = steps.w
    lft, rgt = start
    dl, dr = drift
    rows, ls, rs, held = [], [], [], []
    # above ``top`` no pixel is path-like: a track reaching it has lost the path
    miss, end = 0, ('top' if top == 0 else 'lost')
    held_l = held_r = 0
    min_step, max_miss = float(cfg.min_step), int(cfg.max_miss_rows)
    window_px, window_frac, gain = float(cfg.window_px), float(cfg.window_frac), cfg.trend_gain
    floor, ceil = math.floor, math.ceil
    for y in range(y0, top - 1, -1):
        j = y - top                       # row in the step maps
        lp, rp = (lft, rgt) if y == y0 else (lft + dl, rgt + dr)
        width = rp - lp
        if width < 2.0:
            end = 'thin'
            break
        # An edge held for n rows is searched n times wider (re-acquired after a post, or
        # when it switches between the two sides of a kerb board), up to a tenth of the width.
        win = window_px + window_frac * width
        widest = max(win, 0.1 * width)
        win_l = min(win * (1 + held_l), widest)
        win_r = min(win * (1 + held_r), widest)
        a_l, b_l = max(floor(lp - win_l), 0), min(ceil(lp + win_l), w - 1) + 1
        a_r, b_r = max(floor(rp - win_r), 0), min(ceil(rp + win_r), w - 1) + 1
        left_row, right_row = steps.rows(j)
        il = ir = -1
        ok_l = ok_r = False
        if b_l > a_l:
            seg_l = left_row[a_l:b_l]
            il = int(seg_l.argmax())
            ok_l = seg_l.item(il) >= min_step
        if b_r > a_r:
            seg_r = right_row[a_r:b_r]
            ir = int(seg_r.argmax())
            ok_r = seg_r.item(ir) >= min_step
        ia = min(max(int(lp + 0.2 * width), 0), w - 1)
        ib = min(max(int(rp - 0.2 * width), ia + 1), w)
        inside = (cs.item(j, ib) - cs.item(j, ia)) / (ib - ia)
        if (not ok_l and not ok_r) or inside < 0:
            miss += 1
            if miss > max_miss:
                end = 'lost'
                break
            lft, rgt = lp, rp
            continue
        miss = 0
        held_l = 0 if ok_l else held_l + 1
        held_r = 0 if ok_r else held_r + 1
        # a step peaks on the first / last path pixel: the edge is half a pixel outside
        nl = a_l + _subpixel(seg_l, il) - 0.5 if ok_l else lp
        nr = a_r + _subpixel(seg_r, ir) + 0.5 if ok_r else rp
        if nr - nl < 1.0:
            end = 'thin'
            break
        rows.append(y)
        ls.append(nl)
        rs.append(nr)
        held.append(not (ok_l and ok_r))
        if y != y0:
            dl += gain * ((nl - lft) - dl)
            dr += gain * ((nr - rgt) - dr)
        lft, rgt = nl, nr
    return PathTrack(np.asarray(rows, np.int64), np.asarray(ls, float), np.asarray(rs, float),
                     np.asarray(held, bool), end)


def _guide(x0: float, y0: int, rows: np.ndarray, vp: np.ndarray) -> np.ndarray:
    """Columns of the line from ``(x0, y0)`` to the vanishing point on ``rows`` (flat above it)."""
    if abs(vp[2]) < 1e-12:
        return np.full(rows.size, x0)
    xv, yv = vp[0] / vp[2], vp[1] / vp[2]
    if y0 - yv < 1.0:
        return np.full(rows.size, x0)
    t = np.clip((y0 - rows) / (y0 - yv), 0.0, 1.0)
    return x0 + (xv - x0) * t


def _dp_edges(resp: np.ndarray, guide: np.ndarray, reach: int, max_step: int, cost: float,
              cap: float, stride: int = 2) -> np.ndarray:
    """Best edge columns per row: max of summed response - cost * |offset changes|.

    ``resp`` is ``(E, R, W)`` (E edges, the track rows nearest first), ``guide`` ``(E, R)``
    the guide columns; each edge starts on its guide (offset 0) and its offset from the
    guide changes by at most ``max_step`` pixels per row.  Dynamic programming over the
    offsets ``-reach..reach``, all edges at once (a few array operations per step; ties go
    to the smallest change towards the left).  The steps are ``stride`` rows (the best
    response of the rows of a step at each offset, the offset changing by up to
    ``stride * max_step``): half the time for ``stride = 2``; the caller refines each row's
    column to the response peak within a pixel.  Returns ``(E, R)`` columns.
    """
    n_e, n_rows, w = resp.shape
    offs = np.arange(-reach, reach + 1)
    n = offs.size
    cols = np.rint(guide[:, :, None] + offs[None, None, :]).astype(np.int64)
    inside = (cols >= 0) & (cols < w)
    ev = np.take_along_axis(resp, np.clip(cols, 0, w - 1), axis=2)
    ev = np.where(inside, np.minimum(ev, np.float32(cap)), np.float32(0.0)).astype(np.float32)
    stride = max(int(stride), 1)
    n_steps = -(-n_rows // stride)
    if stride > 1:
        pad = n_steps * stride - n_rows
        ev = np.pad(ev, ((0, 0), (0, pad), (0, 0))).reshape(n_e, n_steps, stride, n).max(axis=2)
    n_rows_in = n_rows
    n_rows = n_steps
    m = int(max_step) * stride
    # window index k (after reversing) = change d = k - m from the previous row's offset
    pen = (cost * np.abs(np.arange(-m, m + 1))).astype(np.float32)
    score = np.full((n_e, n), -np.inf, np.float32)
    score[:, reach] = ev[:, 0, reach]
    padded = np.full((n_e, n + 2 * m), -np.inf, np.float32)
    # a view that follows ``padded``: win[e, k, o] = previous score at offset o - (k - m)
    # (the offsets innermost, so the reductions over k run along contiguous memory)
    win = np.moveaxis(np.lib.stride_tricks.sliding_window_view(padded, 2 * m + 1, axis=1),
                      2, 1)[:, ::-1]
    cand = np.empty((n_e, 2 * m + 1, n), np.float32)
    pen = pen[:, None]
    back = np.zeros((n_e, n_rows, n), np.int8)
    for j in range(1, n_rows):
        padded[:, m:m + n] = score
        np.subtract(win, pen, out=cand)
        back[:, j] = cand.argmax(axis=1)
        score = cand.max(axis=1) + ev[:, j]
    back -= m
    path = np.zeros((n_e, n_rows), np.int64)
    path[:, -1] = np.argmax(score, axis=1)
    e = np.arange(n_e)
    for j in range(n_rows - 1, 0, -1):
        path[:, j - 1] = path[:, j] - back[e, j, path[:, j]]
    path = np.repeat(path, stride, axis=1)[:, :n_rows_in]
    return guide + offs[path]


def _peaks_near(resp: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Per row of ``resp`` ``(R, W)``, the column of the largest response within 1 px of ``x``."""
    w = resp.shape[1]
    c = np.clip(np.rint(x).astype(np.int64), 0, w - 1)
    cand = np.clip(c[:, None] + np.array([-1, 0, 1]), 0, w - 1)
    vals = np.take_along_axis(resp, cand, axis=1)
    return cand[np.arange(c.size), np.argmax(vals, axis=1)]


def _subpixel_rows(resp: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """:func:`_subpixel` for each row of ``resp`` ``(R, W)`` at the columns ``idx``."""
    w = resp.shape[1]
    r = np.arange(idx.size)
    lo, hi = np.clip(idx - 1, 0, w - 1), np.clip(idx + 1, 0, w - 1)
    a, b, c = resp[r, lo], resp[r, idx], resp[r, hi]
    d = a - 2.0 * b + c
    ok = (idx > 0) & (idx < w - 1) & (d < 0)
    shift = np.where(ok, 0.5 * (a - c) / np.where(ok, d, -1.0), 0.0)
    return idx + shift


def _track_dp(left_map: np.ndarray, right_map: np.ndarray, cs: np.ndarray, top: int, y0: int,
              lft: float, rgt: float, near: EdgePlane, cfg: OutlineConfig) -> PathTrack:
    """Both edges by dynamic programming along guide lines to the near vanishing point.

    Each edge is the path of strongest path/ground steps that departs from the line
    through its start and the near plane's vanishing point by at most
    :attr:`OutlineConfig.dp_max_step` pixels per row (each pixel of departure costs
    :attr:`OutlineConfig.dp_cost`): a global optimum over the rows, so a rope or post
    across an edge does not end the track and a rail that merges with the edge for a few
    rows does not pull it away.  The track then ends where the path inside stops
    (``max_miss_rows``) or neither edge has a step for ``max_blind_rows`` rows.
    """
    w = left_map.shape[1]
    rows = np.arange(y0, top - 1, -1)
    j = rows - top
    vp = np.asarray(near.vp, float)
    reach = int(min(cfg.dp_reach_frac * w, w))
    lm, rm = left_map[j], right_map[j]
    guides = np.stack([_guide(lft, y0, rows, vp), _guide(rgt, y0, rows, vp)])
    xl, xr = _dp_edges(np.stack([lm, rm]), guides, reach, cfg.dp_max_step, cfg.dp_cost,
                       cfg.dp_cap, cfg.dp_row_step)
    r = np.arange(rows.size)
    il, ir = _peaks_near(lm, xl), _peaks_near(rm, xr)
    ok_l, ok_r = lm[r, il] >= cfg.min_step, rm[r, ir] >= cfg.min_step
    width = xr - xl
    ia = np.clip((xl + 0.2 * width).astype(np.int64), 0, w - 1)
    ib = np.clip(np.maximum((xr - 0.2 * width).astype(np.int64), ia + 1), 0, w)
    inside = (cs[j, ib] - cs[j, ia]) / np.maximum(ib - ia, 1)
    nl = np.where(ok_l, _subpixel_rows(lm, il) - 0.5, xl)
    nr = np.where(ok_r, _subpixel_rows(rm, ir) + 0.5, xr)
    keep = np.zeros(rows.size, bool)
    miss = blind = 0
    end = 'top' if top == 0 else 'lost'
    for k in range(rows.size):
        if width[k] < 2.0:
            end = 'thin'
            break
        if inside[k] < 0 or not (ok_l[k] or ok_r[k]):
            miss, blind = (miss + 1, blind) if inside[k] < 0 else (miss, blind + 1)
            if miss > cfg.max_miss_rows or blind > cfg.max_blind_rows:
                end = 'lost'
                break
            continue
        miss = blind = 0
        keep[k] = True
    return PathTrack(rows[keep].astype(np.int64), nl[keep].astype(float),
                     nr[keep].astype(float), ~(ok_l & ok_r)[keep], end)


def _headings(track: PathTrack, vp: np.ndarray, vp2: np.ndarray, f: float,
              c: np.ndarray) -> np.ndarray:
    """Heading ``(R,)`` of the path centre on the near plane relative to the MVP direction.

    The centre of each row is back-projected onto the plane through the camera's foot with
    normal :func:`robot_plane_normal` (camera height 1); the heading is the direction of
    the centre line over +-5 rows.  Rows above the plane's horizon get the last finite one.
    """
    n = robot_plane_normal(vp, vp2, f, c)
    fwd = _rays(vp, f, c)[0]
    fwd = fwd if fwd[2] > 0 else -fwd
    ez = fwd - np.dot(fwd, n) * n
    ez /= max(float(np.linalg.norm(ez)), 1e-12)
    ex = np.cross(n, ez)
    ex = ex if ex[0] >= 0 else -ex
    x = 0.5 * (track.left + track.right)
    ray = np.stack([(x - c[0]) / f, (track.rows - c[1]) / f, np.ones_like(x)], axis=1)
    dn = ray @ n
    t = np.where(dn < -1e-9, -1.0 / np.minimum(dn, -1e-9), np.nan)
    gx, gz = (ray @ ex) * t, (ray @ ez) * t
    theta = np.zeros(x.size)
    fin = np.flatnonzero(np.isfinite(gx))
    k = 5
    if fin.size > 2 * k + 1:
        px, pz = gx[fin], gz[fin]
        th = np.zeros(fin.size)
        th[k:-k] = np.arctan2(px[2 * k:] - px[:-2 * k], np.maximum(pz[2 * k:] - pz[:-2 * k],
                                                                    1e-9))
        th[:k], th[-k:] = th[k], th[-k - 1]
        theta[fin] = th
        theta[~np.isfinite(gx)] = th[-1]
    return theta


def _hinge_fit(y: np.ndarray, wv: np.ndarray, grid: np.ndarray, iters: int = 3):
    """Best ``w = A + B y + C (y_b - y)+`` over the break rows ``grid`` (batched LSQ, robust)."""
    basis = np.stack([np.ones((grid.size, y.size)), np.broadcast_to(y, (grid.size, y.size)),
                      np.clip(grid[:, None] - y[None, :], 0.0, None)], axis=2)  # (G, N, 3)
    coef, rss, g, keep = robust_grid_lsq(basis, wv, min_keep=8, iters=iters, mad_floor=0.5)
    return coef[g], float(grid[g]), float(rss[g]), keep


def _g_between_rows(near_row: float, far_row: float, x_v: float, f: float, c: np.ndarray
                    ) -> float:
    """Eq. 33 with ``D = f``: the angle between the vanishing rows ``near_row`` and ``far_row``."""
    den = math.hypot(f, x_v - c[0])
    return math.atan((c[1] - far_row) / den) - math.atan((c[1] - near_row) / den)


def _before_widening(wv: np.ndarray, use: np.ndarray, tol: float, k: int = 5) -> np.ndarray:
    """Mask ``(R,)`` of the track rows before its width first grows upwards beyond ``tol``.

    On any plane in front of the camera the path narrows upwards; a used row whose width
    (median of ``k`` used rows) exceeds the narrowest such width below it by ``tol`` of
    that width (plus 2 px) is an edge that left the path (a post, a rope, the verge); the
    rows from the last narrowest one on are dropped.
    """
    keep = np.ones(wv.size, bool)
    idx = np.flatnonzero(use)
    if idx.size < 2 * k:
        return keep
    v = np.median(np.lib.stride_tricks.sliding_window_view(wv[idx], k), axis=1)
    run_min = np.minimum.accumulate(v)
    bad = np.flatnonzero(v > run_min * (1.0 + tol) + 2.0)
    if bad.size:
        j = int(bad[0])
        last = int(np.flatnonzero(v[:j] <= run_min[j - 1])[-1])
        keep[idx[last + k // 2] + 1:] = False
    return keep


def fit_width_profile(track: PathTrack, vp: np.ndarray, vp2: np.ndarray, f: float,
                      c: np.ndarray, config: OutlineConfig | None = None,
                      max_abs_slope_rad: float = float(np.deg2rad(35.0))
                      ) -> WidthProfile | None:
    """Hinge fit of the heading-corrected width profile (module step 3); None if too few rows.

    Parameters
    ----------
    track : PathTrack
    vp : (3,) near plane's vanishing point (normalised, ``w = 1``).
    vp2 : (3,) VP2 (horizon direction, for the headings).
    f : float, focal length, pixels; c : (2,) principal point.
    max_abs_slope_rad : float, cap of ``|G|`` (``SlopeConfig.max_abs_slope_rad``).
    """
    cfg = config or OutlineConfig()
    if track.rows.size < 20:
        return None
    theta = _headings(track, vp, vp2, f, c)
    width = track.right - track.left
    wv = width * np.cos(theta)
    use = (~track.held) & (width >= cfg.min_width_px) & (np.abs(theta) < cfg.max_heading_rad)
    if cfg.widen_trim > 0:
        use &= _before_widening(wv, use, cfg.widen_trim)
    if use.sum() < 20:
        return None
    y = track.rows[use].astype(np.float64)
    w_use = wv[use]
    y_first, y_h = float(track.rows[0]), float(vp[1])
    near_top = y_first - cfg.near_frac * (y_first - y_h)
    if (y >= near_top).sum() < 8 or near_top <= y.min() + 6:
        return None
    grid = np.linspace(y.min() + 6.0, near_top, cfg.break_grid)
    (a, b, hinge), y_b, rss, keep = _hinge_fit(y, w_use, grid)
    line = np.stack([np.ones(keep.sum()), y[keep]], axis=1)
    coef0 = np.linalg.lstsq(line, w_use[keep], rcond=None)[0]
    rss0 = float(((line @ coef0 - w_use[keep]) ** 2).sum())
    far_rows = int((keep & (y < y_b)).sum())
    near_row = -a / b if abs(b) > 1e-12 else float('nan')
    b2, a2 = b - hinge, a + hinge * y_b
    far_row = -a2 / b2 if abs(b2) > 1e-12 else -math.inf
    # The hinge's sign is the slope's: a far part wider than the near line predicts rises.
    # A far line that does not narrow upwards (b2 <= 0) has its vanishing row out of reach:
    # over at least min_far_rows rows that is a steep rise, reported as steep_rise_rad (the
    # profile cannot measure it; kept moderate so the node's smoothing does not carry a
    # false one far); a shorter one gives no slope (a track that ran into rails or
    # background at a down-slope's end looks the same), as does a vanishing row that
    # disagrees with the hinge (docs/experiments.md, "Path outline, moved from the code").
    cap = float(max_abs_slope_rad)
    g = 0.0
    if b2 <= 0 and hinge > 0 and far_rows >= cfg.min_far_rows:
        g = min(cap, cfg.steep_rise_rad)
    if np.isfinite(near_row) and np.isfinite(far_row) and b2 > 0:
        g_rows = _g_between_rows(near_row, far_row, float(vp[0]), f, c)
        if g_rows * hinge > 0:
            g = float(np.clip(g_rows, -cap, cap))
    used = np.zeros(track.rows.size, bool)
    used[np.flatnonzero(use)[keep]] = True
    return WidthProfile(near_row=float(near_row), near_slope=float(b), far_row=float(far_row),
                        break_row=y_b, hinge=float(hinge), gain=float(1.0 - rss / max(rss0, 1e-9)),
                        far_rows=far_rows, deviation_px=float(abs(hinge) * (y_b - y[keep].min())),
                        sigma_px=float(math.sqrt(rss / max(int(keep.sum()) - 3, 1))),
                        slope_rad=float(g), used=used, heading=theta)


def profile_is_clear(profile: WidthProfile, config: OutlineConfig | None = None) -> bool:
    """Tell whether the far part of a width profile is evidence enough for a verdict.

    Never when the fit gave no slope (a far part widening upwards).  Otherwise either
    :attr:`OutlineConfig.min_far_rows` far rows whose hinge explains
    :attr:`OutlineConfig.min_gain` of the straight line's residual, or a short far part
    (:attr:`OutlineConfig.short_far_rows`) departing from the near line by
    :attr:`OutlineConfig.short_min_sigmas` residual deviations (a far plane seen over few
    rows: steep, or far away).
    """
    cfg = config or OutlineConfig()
    if profile.slope_rad == 0.0:
        return False
    if profile.far_rows >= cfg.min_far_rows and profile.gain >= cfg.min_gain:
        return True
    return (profile.far_rows >= cfg.short_far_rows
            and profile.deviation_px >= cfg.short_min_sigmas * max(profile.sigma_px, 0.3))


def _straight_end(track: PathTrack, near_top: float, tol: float) -> bool:
    """Tell whether the track's last rows are centred where the near centre line predicts."""
    sel = (~track.held) & (track.rows >= near_top)
    if sel.sum() < 5:
        return False
    centre = 0.5 * (track.left + track.right)
    a, b = np.polyfit(track.rows[sel].astype(float), centre[sel], 1)
    last = slice(-14, -4) if track.rows.size > 20 else slice(-6, None)
    dev = np.abs(centre[last] - (a * track.rows[last] + b))
    return bool(np.max(dev) < tol * max(float(np.max((track.right - track.left)[last])), 1.0))


def _continuation_path_like(track: PathTrack, score: np.ndarray, near_top: float,
                            near_row: float) -> float:
    """Fraction of the rows just above the track's end whose predicted middle is path-like.

    The near edges (lines fitted to the near rows) predict where a flat path would
    continue; the middle 60 % of that interval on the 2-10 rows above the last row.
    """
    sel = (~track.held) & (track.rows >= near_top)
    if sel.sum() < 5:
        return 1.0
    ys = track.rows[sel].astype(float)
    al, bl = np.polyfit(ys, track.left[sel], 1)
    ar, br = np.polyfit(ys, track.right[sel], 1)
    y_end = int(track.rows[-1])
    rows = np.arange(max(y_end - 10, int(near_row) + 2, 0), max(y_end - 2, 0))
    if rows.size == 0:
        return 1.0
    lq, rq = al * rows + bl, ar * rows + br
    a = np.clip(lq + 0.2 * (rq - lq), 0, score.shape[1] - 1).astype(int)
    b = np.clip(rq - 0.2 * (rq - lq), 0, score.shape[1] - 1).astype(int) + 1
    good = b > a + 1
    if not good.any():
        return 1.0
    cs = np.cumsum(np.pad(score[rows[good]], ((0, 0), (1, 0))), axis=1)
    r = np.arange(good.sum())
    means = (cs[r, b[good]] - cs[r, a[good]]) / (b[good] - a[good])
    return float(np.mean(means > 0))


def _wide_path_above_end(track: PathTrack, score: np.ndarray) -> float:
    """Fraction of the box above the track's end covered by path-like regions as wide as it.

    Rows 2-12 above the last row, from half a width left of its left edge to half a width
    right of its right edge; the path-like pixels are opened with a rectangle 3 rows tall
    and 0.3 of the end width (5-15 px) wide, so thin structures (fence rails and ropes
    converging over a crest, 1-2 rows) drop out and a path that bends on sideways stays: far
    away it is a strip only a few rows tall (the depth extent of its width), which a disc
    of the same width would remove, making far bends look like crests.
    """
    h, w = score.shape
    y_end = int(track.rows[-1])
    width = float(track.right[-1] - track.left[-1])
    r0, r1 = max(y_end - 12, 0), max(y_end - 2, 0)
    c0 = int(np.clip(track.left[-1] - 0.5 * width, 0, w))
    c1 = int(np.clip(track.right[-1] + 0.5 * width + 1, 0, w))
    if r1 <= r0 or c1 <= c0:
        return 0.0
    pad = 8
    box = (score[max(r0 - pad, 0):min(r1 + pad, h), c0:c1] > 0).astype(np.uint8)
    k = int(np.clip(0.3 * width, 5, 15))
    opened = cv2.morphologyEx(box, cv2.MORPH_OPEN, np.ones((3, k), np.uint8))
    off = r0 - max(r0 - pad, 0)
    return float(opened[off:off + (r1 - r0)].mean())


def crest_end(track: PathTrack, profile: WidthProfile, score: np.ndarray, vp: np.ndarray,
              f: float, c: np.ndarray, config: OutlineConfig | None = None,
              dead_band_rad: float = DEAD_BAND_RAD) -> float | None:
    """``G`` bound of a crest at the track's end (module step 4), or None if no crest."""
    cfg = config or OutlineConfig()
    h, w = score.shape
    if track.end != 'lost' or track.rows.size < 20 or not np.isfinite(profile.near_row):
        return None
    end_width = float(np.max((track.right - track.left)[-6:]))
    y_end = float(track.rows[-1])
    near_top = float(track.rows[0]) - cfg.near_frac * (float(track.rows[0]) - float(vp[1]))
    near_width = profile.near_slope * (y_end - profile.near_row)
    if (end_width < max(cfg.crest_min_width_px, 0.5 * near_width)
            or y_end - profile.near_row < cfg.crest_min_drop_frac * h
            or track.left[-1] <= 2 or track.right[-1] >= w - 3
            or not _straight_end(track, near_top, cfg.crest_straight_tol)
            or _continuation_path_like(track, score, near_top, profile.near_row)
            > cfg.crest_above_max
            or _wide_path_above_end(track, score) > cfg.crest_above_max):
        return None
    depression = _g_between_rows(profile.near_row, y_end, float(vp[0]), f, c)
    g_far = profile.slope_rad if profile_is_clear(profile, cfg) else 0.0
    return min(g_far, depression, -1.5 * dead_band_rad)


def outline_slope(image: np.ndarray, near: EdgePlane, vp2: np.ndarray,
                  config: OutlineConfig | None = None, slope_config: SlopeConfig | None = None
                  ) -> OutlineSlope:
    """Estimate the path-outline slope of a frame (module steps 1-4).

    With :attr:`OutlineConfig.track_mode` ``'both'`` (default) the edges are tracked row by
    row first; a clear profile from that track stands.  Otherwise (no clear profile, or a
    crest) they are tracked again by dynamic programming, each track with its own verdict
    (profile fit, crest test), combined by :func:`combine_verdicts` (the DP only where
    the row tracker is not clear: as many slopes right as always running both, at less
    cost).  There a crest is first dropped when the other track measured the path
    beyond it (:attr:`OutlineConfig.veto_min` rows more than ``veto_rows`` above its end:
    a bend the other tracker followed).  Then: one deciding verdict is taken; two of the
    same sign give the DP one (its edges are the more accurate); opposite signs give the
    crest if just one is a crest, else horizontal.  The measurements behind these choices
    are in ``docs/experiments.md`` ("Path outline, moved from the code").

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array.
    near : EdgePlane, the near board plane or :func:`seed_plane` (seeds the colours and the
        track).
    vp2 : (3,) homogeneous VP2.
    config : OutlineConfig; slope_config : SlopeConfig (focal prior, dead band).

    Returns
    -------
    OutlineSlope
        ``kind='none'`` with ``reason`` when there is no usable outline.
    """
    cfg = config or OutlineConfig()
    scfg = slope_config or SlopeConfig()
    h, w = int(image.shape[0]), int(image.shape[1])
    if abs(near.vp[2]) < 1e-12:
        return OutlineSlope(None, 'none', 0.0, reason='near vanishing point at infinity')
    scale = min(1.0, cfg.max_rows / float(h))
    f = prior_focal((h, w), scfg) * scale
    vp = np.asarray(near.vp, float) / near.vp[2]
    if scale < 1.0:
        image = cv2.resize(image, (max(int(round(w * scale)), 8), max(int(round(h * scale)), 8)),
                           interpolation=cv2.INTER_AREA)
        near = _scaled_plane(near, scale)
        vp = vp * np.array([scale, scale, 1.0])
        h, w = int(image.shape[0]), int(image.shape[1])
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    score = path_score(image, near, cfg)
    if score is None:
        return OutlineSlope(None, 'none', 0.0, reason='no path / ground colour samples')
    if cfg.track_mode != 'both':
        out = _verdict(track_outline(score, near, cfg), score, vp, vp2, f, c, cfg, scfg)
        return replace(out, scale=scale)
    start = _track_start(score, near, cfg)
    a = _verdict(_track_from(start, near, 'steps', cfg), score, vp, vp2, f, c, cfg, scfg)
    if a.kind == 'profile' and outline_decides(a, cfg):
        return replace(a, scale=scale)  # a clear row-tracker profile stands; no DP needed
    b = _verdict(_track_from(start, near, 'dp', cfg), score, vp, vp2, f, c, cfg, scfg)
    return replace(combine_verdicts(a, b, cfg), scale=scale)


def far_section_polygon(outline: OutlineSlope | None, config: OutlineConfig | None = None,
                        min_rows: int = 3) -> np.ndarray | None:
    """Image polygon ``(P, 2)`` of the far plane of a deciding width profile, or None.

    The far plane of the hinge fit (module step 3) is the path between its tracked edges
    on the fitted rows above the break row: its left edge from the break row up to the
    farthest fitted row, then its right edge back down, in full-image pixels (the track's
    coordinates divided by :attr:`OutlineSlope.scale`).  A crest has no visible far plane
    (the down-slope is hidden behind it) and a profile that does not decide
    (:func:`outline_decides`) is no evidence of one: both give None, as do a verdict whose
    slope is not its profile's (two trackers that disagree, set horizontal) and fewer than
    ``min_rows`` fitted rows above the break.
    """
    if (outline is None or outline.kind != 'profile' or outline.track is None
            or not outline_decides(outline, config)
            or outline.slope_rad != outline.profile.slope_rad):
        return None
    t, prof = outline.track, outline.profile
    far = prof.used & (t.rows <= prof.break_row)
    if int(far.sum()) < min_rows:
        return None
    rows = t.rows[far].astype(float)
    left = np.stack([t.left[far], rows], axis=1)
    right = np.stack([t.right[far], rows], axis=1)[::-1]
    return np.concatenate([left, right]) / float(outline.scale)


def combine_verdicts(a: OutlineSlope, b: OutlineSlope, config: OutlineConfig | None = None
                     ) -> OutlineSlope:
    """Combine the row tracker's verdict ``a`` and the DP tracker's ``b`` (see outline_slope).

    A crest is dropped when the other track measured the path beyond it; then one deciding
    verdict is taken, two of the same sign give ``b``, opposite signs the crest if just one
    is a crest, else horizontal.
    """
    cfg = config or OutlineConfig()
    a, b = _crest_vetoed(a, b, cfg), _crest_vetoed(b, a, cfg)
    da, dbb = outline_decides(a, cfg), outline_decides(b, cfg)
    if da and dbb:
        if np.sign(a.slope_rad) != np.sign(b.slope_rad):
            # a crest that survived the veto (the other track did not go on beyond it)
            # outweighs a profile; two profiles of opposite sign leave the frame horizontal
            if (a.kind == 'crest') != (b.kind == 'crest'):
                return a if a.kind == 'crest' else b
            return replace(a, slope_rad=0.0, kind='profile', reason='trackers disagree')
        return b
    if da:
        return a
    if dbb:
        return b
    return a


def _crest_vetoed(v: OutlineSlope, other: OutlineSlope, cfg: OutlineConfig) -> OutlineSlope:
    """``v`` without its crest when the ``other`` track follows the path beyond the crest."""
    if v.kind != 'crest' or other.track is None or v.track is None:
        return v
    meas = other.track.rows[~other.track.held]
    beyond = int((meas < v.track.rows[-1] - cfg.veto_rows).sum())
    if beyond < cfg.veto_min:
        return v
    g = v.profile.slope_rad if v.profile is not None and profile_is_clear(v.profile, cfg) else 0.0
    return replace(v, slope_rad=g, kind='profile', reason='crest vetoed by the other track')


def _verdict(track: PathTrack, score: np.ndarray, vp: np.ndarray, vp2: np.ndarray, f: float,
             c: np.ndarray, cfg: OutlineConfig, scfg: SlopeConfig) -> OutlineSlope:
    profile = fit_width_profile(track, vp, np.asarray(vp2, float), f, c, cfg,
                                scfg.max_abs_slope_rad)
    if profile is None:
        return OutlineSlope(None, 'none', 0.0, track, reason=f'track too short ({track.end})')
    crest = crest_end(track, profile, score, vp, f, c, cfg, scfg.dead_band_rad)
    support = float(profile.used.sum())
    if crest is not None:
        return OutlineSlope(float(crest), 'crest', support, track, profile)
    return OutlineSlope(profile.slope_rad, 'profile', support, track, profile)


def _fit_x_of_y(y: np.ndarray, x: np.ndarray) -> tuple[float, float, int]:
    """Line ``x = a y + b`` by least squares, refitted once without residuals > 2.5 MAD."""
    a, b = np.polyfit(y, x, 1)
    r = x - (a * y + b)
    keep = np.abs(r) <= 2.5 * 1.4826 * float(np.median(np.abs(r))) + 0.5
    if keep.sum() >= 4:
        a, b = np.polyfit(y[keep], x[keep], 1)
    return float(a), float(b), int(keep.sum())


def seed_plane(image: np.ndarray, config: OutlineConfig | None = None,
               exclude: np.ndarray | None = None) -> EdgePlane | None:
    """Find a near path plane from the colour of the ground just in front of the camera.

    For frames where :func:`~bendpath_ros.core.slope.board_edge_planes` finds no board
    plane (boards too thin, no kerbs): the robot stands on its path, so the bottom-centre
    box (rows 88-98 %, columns 42-58 %) is path.  Its Lab Gaussian marks the pixels of
    the lower half (rows from :attr:`OutlineConfig.seed_top_frac`, on the image halved:
    about 2.5 ms at 640x480) within Mahalanobis squared :attr:`OutlineConfig.seed_gate_d2`;
    the connected region of them that holds the box is the path, its leftmost and
    rightmost pixel of each row (through the centre column) a left and a right edge point
    (shadows, joints and a grass strip inside the path leave holes, not edges), and
    robust lines through those of the lowest :attr:`OutlineConfig.seed_rows` rows with both
    ends inside the image meet at the plane's vanishing point (a wide path leaves the image
    in the bottom rows: its near edges are searched higher up, still nearest first); the
    track starts on the lowest row where both lines lie inside the image.  None
    when fewer than 8 rows give both ends inside the image, the edges do not converge
    upwards or the vanishing point is not above the rows.

    ``exclude`` (H, W) bool, a static region of the stream (a vehicle hood, found by
    :class:`~bendpath_ros.core.appearance.StaticRegion`): its pixels are never path, the
    box's rows are 88-98 % of the way down to the visible ground (the first row whose box
    columns are mostly excluded), and a row whose edge point borders it has no edge there
    (the hood's outline converges upwards like a path's edges).
    """
    cfg = config or OutlineConfig()
    sd = _seed_distance(image, cfg, exclude)
    return None if sd is None else _seed_plane_from(sd, np.shape(image)[:2], cfg,
                                                    cfg.seed_gate_d2)


@dataclass(frozen=True)
class _SeedDistance:
    """The seed's distance map on the halved rows below ``seed_top_frac * H``.

    ``d2``: squared Mahalanobis distance to the seed box's Lab Gaussian (infinite on
    excluded pixels); ``bottom``: the row below the visible ground (full resolution; the
    image height without an excluded region); ``excluded``: the excluded pixels on the
    halved rows, or None.
    """

    d2: np.ndarray
    bottom: int
    excluded: np.ndarray | None


def _seed_box(h: int, w: int, y_lo: int, bottom: int | None = None) -> tuple[slice, slice]:
    """Return the bottom-centre seed box of :func:`seed_plane` (halved rows below ``y_lo``).

    Rows 88-98 % of the way down to ``bottom`` (the visible ground's end; ``h`` by default).
    """
    b = h if bottom is None else bottom
    return np.s_[max(int(0.88 * b) - y_lo, 0) // 2:max(int(0.98 * b) - y_lo, 2) // 2,
                 int(0.42 * w) // 2:int(0.58 * w) // 2]


def _visible_bottom(excluded: np.ndarray, h: int, w: int, y_lo: int) -> int:
    """Return the row below the visible ground (full resolution).

    That is the first halved row whose box columns (42-58 % of the width) are mostly
    excluded (a hood in front of the camera); the image height when there is none.
    """
    cols = excluded[:, int(0.42 * w) // 2:int(0.58 * w) // 2]
    blocked = np.flatnonzero(cols.mean(axis=1) >= 0.5)
    return h if not blocked.size else min(h, y_lo + 2 * int(blocked[0]))


def _seed_distance(image: np.ndarray, cfg: OutlineConfig,
                   exclude: np.ndarray | None = None) -> _SeedDistance | None:
    """Return the seed box's Lab Gaussian as a distance map (:func:`seed_plane`), or None.

    On the rows below ``seed_top_frac * H``, the image halved; it does not depend on the
    gate ``seed_gate_d2``, so :func:`seeded_outline` computes it once for all its gates.
    ``exclude`` (H, W) bool (a vehicle part found over a stream): its pixels are never
    path, and the seed box moves up to the visible ground above it.  None for an image
    smaller than 32 pixels, or when less than a tenth of the rows below ``seed_top_frac``
    stay visible.
    """
    if np.ndim(image) < 2 or min(np.shape(image)[:2]) < 32:
        return None
    img = prepare_bgr(image)[0]
    h, w = img.shape[:2]
    y_lo = int(cfg.seed_top_frac * h)
    # on the image halved (pyrDown also blurs): pixel (i, j) covers full-resolution
    # (y_lo + 2 i + 0.5, 2 j + 0.5)
    lab = cv2.cvtColor(cv2.pyrDown(img[y_lo:]), cv2.COLOR_BGR2Lab).astype(np.float32)
    lab[..., 0] *= cfg.lightness_weight
    excluded, bottom = None, h
    if exclude is not None and np.any(exclude):
        excluded = cv2.resize(np.asarray(exclude, np.uint8)[y_lo:],
                              (lab.shape[1], lab.shape[0]),
                              interpolation=cv2.INTER_NEAREST).astype(bool)
        bottom = _visible_bottom(excluded, h, w, y_lo)
        if bottom - y_lo < 0.1 * (h - y_lo):
            return None
    box = lab[_seed_box(h, w, y_lo, bottom)]
    if excluded is not None:
        box = box[~excluded[_seed_box(h, w, y_lo, bottom)]]
        if len(box) < 8:
            return None
    mu, inv, _ = gaussian(box.reshape(-1, 3))
    d2 = mahalanobis_map(lab, mu, inv)
    if excluded is not None:
        d2[excluded] = np.inf
    return _SeedDistance(d2, bottom, excluded)


def _seed_plane_from(sd: _SeedDistance, shape: tuple[int, int], cfg: OutlineConfig,
                     gate: float, run: bool = False) -> EdgePlane | None:
    """Return the near plane of :func:`seed_plane` from its distance map and ``gate``.

    ``run``: each row's edge points are the ends of its run through the centre column
    (:func:`_run_through`) instead of the path component's extreme pixels on the row.
    A row whose edge point borders an excluded pixel has no edge there (it is the
    excluded part's outline).
    """
    h, w = int(shape[0]), int(shape[1])
    y_lo = int(cfg.seed_top_frac * h)
    d2 = sd.d2
    hs, ws = d2.shape[:2]
    box = _seed_box(h, w, y_lo, sd.bottom)
    near = (d2 < gate).astype(np.uint8)
    near = cv2.morphologyEx(near, cv2.MORPH_CLOSE, np.ones((3, 5), np.uint8))
    if sd.excluded is not None:
        near[sd.excluded] = 0
    rows = np.arange(1, min(hs, (int(0.97 * sd.bottom) - y_lo) // 2))
    c = ws // 2
    # the path: the component of path-coloured pixels that holds most of the box; its
    # leftmost and rightmost pixel per row are the edge points (holes inside -- shadows,
    # a grass strip, joints -- do not cut the row short)
    n_lab, comp = cv2.connectedComponents(near, connectivity=4)
    count = np.bincount(comp[box].reshape(-1), minlength=n_lab)
    count[0] = 0
    if count.max() == 0:
        return None
    m = comp[rows] == int(np.argmax(count))
    a, b = _run_through(m, c) if run else _row_extremes(m)
    good = m[:, c] & (a > 1) & (b < ws - 1) & (b - a > 0.1 * ws)
    if sd.excluded is not None:
        ex = sd.excluded[rows]
        r = np.arange(len(rows))
        good &= ~ex[r, np.clip(a - 1, 0, ws - 1)] & ~ex[r, np.clip(b, 0, ws - 1)]
    if cfg.seed_rows > 0:
        # the lowest such rows: nearest the camera, on the near plane
        good &= np.cumsum(good[::-1])[::-1] <= cfg.seed_rows
    ys = y_lo + 2.0 * rows[good] + 0.5
    pts_l = np.stack([ys, 2.0 * a[good] - 0.5], axis=1)
    pts_r = np.stack([ys, 2.0 * b[good] - 0.5], axis=1)
    if len(pts_l) < 8:
        return None
    pl, pr = pts_l, pts_r
    al, bl, nl = _fit_x_of_y(pl[:, 0], pl[:, 1])
    ar, br, nr = _fit_x_of_y(pr[:, 0], pr[:, 1])
    if not (al < 0.0 < ar):
        return None
    y_v = (br - bl) / (al - ar)
    if not y_v < pl[:, 0].min() - 0.05 * h:
        return None
    vp = np.array([al * y_v + bl, y_v, 1.0])
    # the track starts on the lowest row whose both fitted edges lie inside the image
    y_near = min(float(pl[:, 0].max()), (0.0 - bl) / al, (w - 1.0 - br) / ar)
    if y_near < pl[:, 0].min() + 8.0:
        return None
    return EdgePlane(vp=vp, left=np.array([1.0, -al, -bl]), right=np.array([1.0, -ar, -br]),
                     n_left=nl, n_right=nr, y_range=(float(pl[:, 0].min()), y_near))


def _row_extremes(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of the mask ``m`` its first True column and one past its last: ``(a, b)``.

    ``(0, W)`` on a row without a True pixel.
    """
    ws = m.shape[1]
    hit = m.any(axis=1)
    return (np.where(hit, m.argmax(axis=1), 0),
            np.where(hit, ws - m[:, ::-1].argmax(axis=1), ws))


def _run_through(m: np.ndarray, c: int) -> tuple[np.ndarray, np.ndarray]:
    """Per row of the mask ``m`` the run of True pixels through column ``c``: ``(a, b)``.

    ``a`` is the run's first column, ``b`` one past its last; an empty run (``b <= a``)
    where ``m[:, c]`` is False.
    """
    ws = m.shape[1]
    off_left = ~m[:, c::-1]                        # columns c, c-1, ..., 0
    n_left = np.where(off_left.any(axis=1), off_left.argmax(axis=1), c + 1)
    off_right = ~m[:, c:]
    n_right = np.where(off_right.any(axis=1), off_right.argmax(axis=1), ws - c)
    return c - n_left + 1, c + n_right


def _scaled_plane(near: EdgePlane, s: float) -> EdgePlane:
    """``near`` in an image scaled by ``s`` (lines ``(a, b, c)`` -> ``(a, b, c s)``)."""
    def line(v):
        return np.array([v[0], v[1], v[2] * s])
    return EdgePlane(vp=np.asarray(near.vp, float) * np.array([s, s, 1.0]),
                     left=line(near.left), right=line(near.right), n_left=near.n_left,
                     n_right=near.n_right,
                     y_range=(near.y_range[0] * s, near.y_range[1] * s))


def seeded_outline(image: np.ndarray, vp2: np.ndarray, config: OutlineConfig | None = None,
                   slope_config: SlopeConfig | None = None,
                   exclude: np.ndarray | None = None) -> OutlineSlope | None:
    """Return the outline seeded by :func:`seed_plane`, or None when none is kept.

    The seed's colour gate :attr:`OutlineConfig.seed_gate_d2` first; when its outline is
    not kept (:func:`seeded_outline_kept`) or there is no seed, the tighter
    :attr:`OutlineConfig.seed_retry_tight_d2` (a verge of a colour close to the path's
    joins it), then the looser :attr:`OutlineConfig.seed_retry_loose_d2` (shadows and
    texture cut the path).  Where a gate's path component gives no seed plane (it reaches
    the image border on the near rows through a trunk, a post or a verge of the path's
    colour that touches the path), :attr:`OutlineConfig.seed_run` tries the gate again
    with each row's edge points at the ends of its run of path pixels through the centre
    column: the component's extremes stay first, as they bridge the holes that joints and
    shadows leave inside a path.  Off by default: on real trail frames the outlines of its
    seeds are tracked and then almost never kept (docs/experiments.md, "Seeds for
    boardless paths, session 13").  The outline is tracked with
    :attr:`OutlineConfig.seed_track_mode` and :attr:`OutlineConfig.seed_widen_trim`.
    ``exclude`` (H, W) bool, a static region of the stream (a vehicle hood): never path,
    and the seed box is placed on the visible ground above it (:func:`seed_plane`).
    """
    cfg = config or OutlineConfig()
    track_cfg = replace(cfg, track_mode=cfg.seed_track_mode, widen_trim=cfg.seed_widen_trim)
    sd = _seed_distance(image, cfg, exclude)        # the same for every gate
    if sd is None:
        return None
    shape = np.shape(image)[:2]
    for gate in (cfg.seed_gate_d2, cfg.seed_retry_tight_d2, cfg.seed_retry_loose_d2):
        if gate <= 0:
            continue
        seed = _seed_plane_from(sd, shape, cfg, gate)
        if seed is None and cfg.seed_run:
            seed = _seed_plane_from(sd, shape, cfg, gate, run=True)
        if seed is None:
            continue
        out = outline_slope(image, seed, vp2, track_cfg, slope_config)
        if seeded_outline_kept(out, seed, cfg):
            return out
    return None


def profile_reach(outline: OutlineSlope | None) -> float:
    """How far up a width profile's fitted rows reach towards its near vanishing row.

    ``(y_first - y_top) / (y_first - near_row)`` from the track's first row to the highest
    fitted row: 1 at the near horizon, above 1 for a path seen above it (a rise); 0 without
    a profile.  On a level path ``1 / (1 - reach)`` is the depth of the highest fitted row
    in depths of the first.
    """
    if (outline is None or outline.profile is None or outline.track is None
            or not outline.profile.used.any()):
        return 0.0
    p, rows = outline.profile, outline.track.rows
    span = float(rows[0]) - p.near_row
    if not np.isfinite(span) or span <= 1.0:
        return 0.0
    return float((float(rows[0]) - float(rows[p.used].min())) / span)


def seeded_outline_kept(outline: OutlineSlope | None, seed: EdgePlane,
                        config: OutlineConfig | None = None) -> bool:
    """Tell whether an outline seeded by :func:`seed_plane` (``seed``) is evidence for the frame.

    Its profile's near vanishing row must agree with the seed's within
    :attr:`OutlineConfig.seed_agree` of the rows from the track's start to it (a seed on
    road markings or shadows, or a near width line that lies about its horizon, does
    not).  Then a deciding outline (:func:`outline_decides`) is kept, and so is a profile
    too weak to decide whose fitted rows reach :attr:`OutlineConfig.seed_level_reach` of
    the way to its near vanishing row, with the rows agreeing within
    :attr:`OutlineConfig.seed_level_agree` (the path traced straight far ahead: a weak
    level verdict, ``slope_cues.verdict.outline_verdict``).
    """
    cfg = config or OutlineConfig()
    if (outline is None or outline.profile is None or outline.track is None
            or outline.slope_rad is None or abs(seed.vp[2]) < 1e-12):
        return False
    s = max(float(outline.scale), 1e-9)
    near_row = outline.profile.near_row / s
    span = float(outline.track.rows[0]) / s - near_row
    off = abs(float(seed.vp[1] / seed.vp[2]) - near_row)
    if not (span > 0 and off <= cfg.seed_agree * span):
        return False
    if outline_decides(outline, cfg):
        return (outline.kind == 'crest' or not cfg.seed_long_far
                or outline.profile.far_rows >= cfg.min_far_rows)
    return (cfg.seed_level_reach > 0 and outline.kind == 'profile'
            and profile_reach(outline) >= cfg.seed_level_reach
            and off <= cfg.seed_level_agree * span)


def outline_decides(outline: OutlineSlope | None, config: OutlineConfig | None = None
                    ) -> bool:
    """Tell whether ``outline`` settles the frame's slope alone (a crest or a clear profile)."""
    if outline is None or outline.slope_rad is None or outline.profile is None:
        return False
    return outline.kind == 'crest' or profile_is_clear(outline.profile, config)


def choose_slope(dom: DominantSlope, outline: OutlineSlope | None, board_kind: str | None,
                 vp_confidence: float, config: OutlineConfig | None = None,
                 slope_config: SlopeConfig | None = None) -> DominantSlope:
    """Combine the outline verdict with the earlier dominant slope (module docstring).

    ``dom`` is the slope after the board-width stage, ``board_kind`` that stage's verdict
    (``'far'``, ``'crest'``, ``'none'`` or None).  A crest, or a profile with enough far rows
    and gain, decides; a weak profile leaves the decision to a board-width verdict, else
    the frame is horizontal; no outline leaves ``dom``.
    """
    cfg = config or OutlineConfig()
    scfg = slope_config or SlopeConfig()
    if outline is None or outline.slope_rad is None or outline.profile is None:
        return dom
    conf = float(np.clip(vp_confidence, 0.0, 1.0))
    if not outline_decides(outline, cfg):
        if board_kind in ('far', 'crest'):
            return dom
        g = 0.0
        conf *= 0.5
    else:
        g = float(outline.slope_rad)
        if abs(g) <= scfg.dead_band_rad:
            g = 0.0
        conf *= outline.support / (outline.support + 100.0)
        if outline.kind == 'crest':
            conf *= 0.5
    return DominantSlope(g, motion_for_slope(g, scfg.dead_band_rad), conf, outline.support,
                         dom.candidates)
