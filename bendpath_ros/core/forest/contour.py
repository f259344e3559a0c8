"""Contour layout lines Psi^1, Psi^2 of a forest road (forest-road paper, Eq. 7-11).

Every line of a trunk cluster Y^k has a bottom point p_b (its end with the larger image
y).  The ray from P1 through p_b is intersected with the bottom image edge (Eq. 7-8,
Gamma = intersection of two lines); the extreme intersection per side, eta_b^{*k}, and P1
span the contour line Psi^k (Eq. 9-11).

Readings of the paper chosen here
---------------------------------
- The segment ``[sigma_min, sigma_max]`` of Eq. 7-8: the text prints ``sigma_min`` twice,
  ``sigma_min = [-W/2, -H/2]`` and ``sigma_min = [W/2, -H/2]``; the second is read as
  ``sigma_max``.  Both have y = -H/2 in a centred, y-up frame, so the segment is the
  *bottom image edge*; in our top-left, y-down pixel frame it is the line ``y = H``.
- The text after Eq. 11 says "minimum x" for both clusters, but the sentence before it
  says minimum x for k = 1 and maximum x for k = 2; the latter (the outermost point on
  each side, a road that contains every trunk foot) is the default,
  ``extreme='outer'``.  ``extreme='inner'`` (the trunk foot nearest the road on each side)
  is offered because off-road scenes often have trees far from the track; the ablation
  measures both.
- A bottom point at or above P1 (ray pointing up) cannot reach the bottom edge and is
  dropped.
- A side without any trunk gets the bottom image corner of that side as eta_b^{*k}, and
  the result is flagged so the caller can lower its confidence.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendpath_ros.core.forest.trunks import TrunkPairs


@dataclass(frozen=True)
class ContourConfig:
    """Parameters of the contour layout lines (Eq. 7-11)."""

    extreme: str = field(default='outer', metadata={
        'description': "eta_b^{*k}: 'outer' (paper: min x left, max x right) or 'inner'"})
    min_drop: float = field(default=0.02, metadata={
        'description': 'a bottom point must lie this far below P1 (fraction of height)',
        'range': (0.0, 1.0)})
    max_spread: float = field(default=1.5, metadata={
        'description': 'eta points further than this many widths outside the image are '
                       'clipped there', 'range': (0.0, 10.0)})


@dataclass(frozen=True)
class ContourLines:
    """The layout lines U = {Psi^1, Psi^2} (Eq. 9-11).

    Attributes
    ----------
    p1 : (2,) float array
        The vanishing point the lines meet at (pixels).
    eta : (2, 2) float array
        ``eta_b^{*k=1}`` and ``eta_b^{*k=2}`` on the bottom edge ``y = H`` (pixels).
    lines : (2, 3) float array
        Homogeneous lines Psi^1 and Psi^2, normalised so that ``a**2 + b**2 == 1``.
    from_trunks : (2,) bool array
        Whether each eta came from trunk evidence (False: image-corner default).
    eta_all : tuple of two (L_k, 2) float arrays
        All projected bottom points per cluster (Eq. 7-8), for display.
    """

    p1: np.ndarray
    eta: np.ndarray
    lines: np.ndarray
    from_trunks: np.ndarray
    eta_all: tuple[np.ndarray, np.ndarray]

    @property
    def midpoint(self) -> np.ndarray:
        """p_m^eta of Eq. 16: midpoint of [eta^{*1}, eta^{*2}], (2,) pixels."""
        return self.eta.mean(axis=0)


def line_through(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Homogeneous lines through point arrays p, q of shape (..., 2); ``a^2 + b^2 = 1``."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    ph = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)
    qh = np.concatenate([q, np.ones(q.shape[:-1] + (1,))], axis=-1)
    line = np.cross(ph, qh)
    norm = np.hypot(line[..., 0], line[..., 1])
    return line / np.where(norm > 0, norm, 1.0)[..., None]


def project_to_bottom(p1: np.ndarray, points: np.ndarray, height: float,
                      min_drop: float = 0.0) -> np.ndarray:
    """Gamma([P1, p_b], bottom edge) of Eq. 7-8 for (L, 2) points; returns (L', 2).

    Points not at least ``min_drop * height`` below P1 are dropped.
    """
    points = np.asarray(points, float).reshape(-1, 2)
    dy = points[:, 1] - p1[1]
    ok = dy > max(min_drop * height, 1e-6)
    points, dy = points[ok], dy[ok]
    t = (height - p1[1]) / dy
    x = p1[0] + t * (points[:, 0] - p1[0])
    return np.stack([x, np.full_like(x, height)], axis=1)


def contour_lines(segments: np.ndarray, trunks: TrunkPairs, p1: np.ndarray,
                  image_shape: tuple[int, int],
                  config: ContourConfig | None = None) -> ContourLines:
    """Estimate Psi^1 and Psi^2 from the trunk clusters (Eq. 7-11).

    Parameters
    ----------
    segments : (N, 4) float array
        The segments the trunk pairs index into.
    trunks : TrunkPairs
        Output of :func:`~bendpath_ros.core.forest.trunks.find_trunk_pairs`.
    p1 : (2,) float array
        Main (road) vanishing point, pixels; must be finite.
    image_shape : (H, W)
    config : ContourConfig, optional

    Returns
    -------
    ContourLines

    Examples
    --------
    A trunk whose foot is at (20, 80) and P1 at (50, 40) in a 100 x 100 image: the ray
    through the foot reaches the bottom edge at x = 50 - 30 * 60 / 40 = 5.

    >>> from bendpath_ros.core.forest.trunks import TrunkPairs
    >>> s = np.array([[20, 50, 20, 80], [22, 50, 22, 80.]])
    >>> t = TrunkPairs(np.array([[0, 1]]), np.array([1]), np.zeros(1))
    >>> c = contour_lines(s, t, np.array([50., 40.]), (100, 100))
    >>> float(c.eta[0, 0])
    5.0
    """
    cfg = config or ContourConfig()
    if cfg.extreme not in ('outer', 'inner'):
        raise ValueError(f"ContourConfig.extreme must be 'outer' or 'inner', not {cfg.extreme!r}")
    h, w = image_shape
    p1 = np.asarray(p1, float)
    segments = np.asarray(segments, float).reshape(-1, 4)
    eta = np.array([[0.0, h], [w - 1.0, h]])
    found = np.zeros(2, bool)
    eta_all = []
    for k in (1, 2):
        s = segments[trunks.segments_of(k)]
        bottom = np.where((s[:, 1] > s[:, 3])[:, None], s[:, 0:2], s[:, 2:4])
        proj = project_to_bottom(p1, bottom, h, cfg.min_drop)
        proj[:, 0] = np.clip(proj[:, 0], -cfg.max_spread * w, (1 + cfg.max_spread) * w)
        # Left side keeps the foot on the left of P1 and right side on the right.
        proj = proj[(proj[:, 0] < p1[0]) if k == 1 else (proj[:, 0] > p1[0])]
        eta_all.append(proj)
        if len(proj):
            found[k - 1] = True
            outer_left = cfg.extreme == 'outer'
            pick = np.argmin if (k == 1) == outer_left else np.argmax
            eta[k - 1] = proj[pick(proj[:, 0])]
    lines = line_through(eta, np.broadcast_to(p1, (2, 2)))
    return ContourLines(p1=p1, eta=eta, lines=lines, from_trunks=found,
                        eta_all=(eta_all[0], eta_all[1]))
