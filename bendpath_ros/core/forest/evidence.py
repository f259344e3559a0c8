"""Evidence lines supporting the contour lines (forest-road paper, Sec. 3.4, Eq. 12-15).

For every segment j and contour line Psi^k the relation

    delta_j^k = ||Theta(line_j, Psi^k)|| + ||p_m^j - Psi^k||                 (Eq. 14-15)

combines the angle between the two lines and the distance of the segment midpoint to
Psi^k.  The paper says delta "means the normalised value" without the normalisation;
here each term is divided by its own tolerance (``max_angle_rad`` and ``max_distance``
times the image width), so ``delta <= 1`` is a diamond-shaped acceptance region in
(angle, distance) and "MIN(delta)" of Eq. 13 becomes: a segment is evidence for the contour
line with the smaller delta, when that delta is at most ``max_delta``.  Only segments whose
midpoint lies below P1 (on the ground side of the horizon) qualify.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendpath_ros.core.forest.contour import ContourLines


@dataclass(frozen=True)
class EvidenceConfig:
    """Tolerances of the evidence score (Eq. 14-15)."""

    max_angle_rad: float = field(default=float(np.deg2rad(15.0)), metadata={
        'description': 'angle normaliser of delta (Eq. 14-15)', 'range': (1e-3, 1.6)})
    max_distance: float = field(default=0.12, metadata={
        'description': 'distance normaliser of delta, fraction of image width',
        'range': (1e-3, 2.0)})
    max_delta: float = field(default=1.0, metadata={
        'description': 'largest normalised delta of an evidence line', 'range': (0.0, 4.0)})
    min_length: float = field(default=0.02, metadata={
        'description': 'shortest evidence segment, fraction of image width',
        'range': (0.0, 1.0)})


@dataclass(frozen=True)
class EvidenceLines:
    """The evidence set E (Eq. 12) split by the contour line each segment supports.

    Attributes
    ----------
    index : (E,) int array
        Indices into the input segments.
    side : (E,) int array
        1 (supports Psi^1) or 2 (supports Psi^2).
    delta : (E,) float array
        The normalised delta of Eq. 14-15 against that contour line.
    """

    index: np.ndarray
    side: np.ndarray
    delta: np.ndarray


def evidence_delta(segments: np.ndarray, lines: np.ndarray, width: float,
                   config: EvidenceConfig | None = None) -> np.ndarray:
    """Normalised delta_j^k of Eq. 14-15 for (N, 4) segments and (K, 3) lines -> (N, K).

    ``lines`` must be normalised (``a**2 + b**2 == 1``) so that ``|l . p|`` is a distance.
    """
    cfg = config or EvidenceConfig()
    segments = np.asarray(segments, float).reshape(-1, 4)
    d = segments[:, 2:4] - segments[:, 0:2]
    seg_angle = np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi)
    # The direction of line (a, b, c) is (b, -a).
    line_angle = np.mod(np.arctan2(-lines[:, 0], lines[:, 1]), np.pi)
    theta = np.abs(seg_angle[:, None] - line_angle[None, :])
    theta = np.minimum(theta, np.pi - theta)
    mid = (segments[:, 0:2] + segments[:, 2:4]) / 2
    dist = np.abs(mid @ lines[:, :2].T + lines[None, :, 2])
    return theta / cfg.max_angle_rad + dist / (cfg.max_distance * width)


def find_evidence(segments: np.ndarray, contour: ContourLines, width: float,
                  config: EvidenceConfig | None = None) -> EvidenceLines:
    """Select the evidence lines of Psi^1 and Psi^2 (Eq. 12-15).

    Parameters
    ----------
    segments : (N, 4) float array
    contour : ContourLines
    width : float
        Image width in pixels.
    config : EvidenceConfig, optional

    Returns
    -------
    EvidenceLines

    Examples
    --------
    >>> from bendpath_ros.core.forest.contour import ContourLines, line_through
    >>> p1, eta = np.array([50., 20.]), np.array([[0., 100.], [100., 100.]])
    >>> c = ContourLines(p1, eta, line_through(eta, np.stack([p1, p1])),
    ...                  np.ones(2, bool), (np.zeros((0, 2)), np.zeros((0, 2))))
    >>> s = np.array([[10., 84., 20., 68.], [60., 90., 61., 40.]])
    >>> find_evidence(s, c, 100.0).index.tolist()
    [0]
    """
    cfg = config or EvidenceConfig()
    segments = np.asarray(segments, float).reshape(-1, 4)
    if len(segments) == 0:
        return EvidenceLines(np.zeros(0, int), np.zeros(0, int), np.zeros(0))
    delta = evidence_delta(segments, contour.lines, width, cfg)
    side = np.argmin(delta, axis=1)
    best = delta[np.arange(len(delta)), side]
    mid_y = (segments[:, 1] + segments[:, 3]) / 2
    length = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
    ok = (best <= cfg.max_delta) & (mid_y > contour.p1[1]) & (length >= cfg.min_length * width)
    idx = np.flatnonzero(ok)
    return EvidenceLines(idx, side[idx] + 1, best[idx])
