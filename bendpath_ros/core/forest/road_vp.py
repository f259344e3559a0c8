"""The vanishing point of the road and the horizon (beyond the forest-road paper).

Off-road, the Manhattan vanishing points of the shared core describe tree trunks and
buildings, not the track.  Following the idea of Kong, Audibert and Ponce ("General road
detection from a single image", IEEE TIP 2010) and Rasmussen (CVPR 2004) that the road's
vanishing point is where the *oblique* ground texture converges, every oblique segment
(wheel ruts, track edges, grass borders) below a candidate votes for it with its length
times a Gaussian of the angle between the segment and the ray from its midpoint to the
candidate.  Candidates are a fixed grid over the upper-middle of the image, so the cost
is ``O(grid * N)`` with N capped.

The horizon estimate is the row of the winning candidate, clamped to a plausible band.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class RoadVPConfig:
    """Parameters of the road vanishing point vote."""

    min_oblique_rad: float = field(default=float(np.deg2rad(12.0)), metadata={
        'description': 'segments flatter than this (from horizontal) do not vote',
        'range': (0.0, 1.5)})
    max_oblique_rad: float = field(default=float(np.deg2rad(78.0)), metadata={
        'description': 'segments steeper than this (trunks) do not vote', 'range': (0.0, 1.6)})
    min_length: float = field(default=0.03, metadata={
        'description': 'shortest voting segment, fraction of image width', 'range': (0.0, 1.0)})
    sigma_rad: float = field(default=float(np.deg2rad(4.0)), metadata={
        'description': 'angular spread of a vote (-> VP tolerance)', 'range': (1e-3, 0.5)})
    grid_x: tuple[float, float, int] = field(default=(0.1, 0.9, 32), metadata={
        'description': 'candidate columns: (first, last) fraction of width, count'})
    grid_y: tuple[float, float, int] = field(default=(0.15, 0.7, 14), metadata={
        'description': 'candidate rows: (first, last) fraction of height, count'})
    max_segments: int = field(default=300, metadata={
        'description': 'cap on voting segments (longest first)', 'range': (1, 5000)})
    min_support: float = field(default=0.2, metadata={
        'description': 'vote share (of all voting length) at which confidence reaches 1',
        'range': (1e-3, 1.0)})
    full_length: float = field(default=2.0, metadata={
        'description': 'summed voting length (image widths) at which confidence reaches 1',
        'range': (1e-3, 100.0)})


@dataclass(frozen=True)
class RoadVP:
    """The road's vanishing point.

    Attributes
    ----------
    point : (2,) float array
        Pixels; the image centre when there is no evidence.
    confidence : float
        0..1, the winner's vote share relative to ``min_support``, times the summed
        voting length relative to ``full_length`` (few segments cannot be confident).
    votes : (grid_y, grid_x) float array
        The normalised vote map (for display and tests).
    """

    point: np.ndarray
    confidence: float
    votes: np.ndarray


def road_vanishing_point(segments: np.ndarray, image_shape: tuple[int, int],
                         config: RoadVPConfig | None = None) -> RoadVP:
    """Vote for the road's vanishing point with the oblique segments.

    Parameters
    ----------
    segments : (N, 4) float array
        Pixels.
    image_shape : (H, W)
    config : RoadVPConfig, optional

    Returns
    -------
    RoadVP

    Examples
    --------
    Two rut lines converging on (50, 30) in a 100 x 100 image:

    >>> s = np.array([[10., 90., 40., 45.], [90., 90., 60., 45.]])
    >>> cfg = RoadVPConfig(grid_x=(0.1, 0.9, 17), grid_y=(0.15, 0.7, 12))
    >>> road_vanishing_point(s, (100, 100), cfg).point.round(1).tolist()
    [50.0, 30.0]
    """
    cfg = config or RoadVPConfig()
    h, w = image_shape
    gx = np.linspace(cfg.grid_x[0] * w, cfg.grid_x[1] * w, int(cfg.grid_x[2]))
    gy = np.linspace(cfg.grid_y[0] * h, cfg.grid_y[1] * h, int(cfg.grid_y[2]))
    default = RoadVP(np.array([w / 2.0, h / 2.0]), 0.0, np.zeros((len(gy), len(gx))))
    s = np.asarray(segments, float).reshape(-1, 4)
    d = s[:, 2:4] - s[:, 0:2]
    length = np.hypot(d[:, 0], d[:, 1])
    ang = np.abs(np.arctan2(d[:, 1], d[:, 0]))
    ang = np.minimum(ang, np.pi - ang)
    ok = (ang > cfg.min_oblique_rad) & (ang < cfg.max_oblique_rad) & (
        length >= cfg.min_length * w) & np.isfinite(length)
    if not ok.any():
        return default
    keep = np.flatnonzero(ok)
    keep = keep[np.argsort(-length[keep], kind='stable')[:cfg.max_segments]]
    s, d, length = s[keep], d[keep], length[keep]
    mid = (s[:, 0:2] + s[:, 2:4]) / 2
    cx, cy = np.meshgrid(gx, gy)
    cand = np.stack([cx.ravel(), cy.ravel()], axis=1)
    v = cand[:, None, :] - mid[None]
    cross = np.abs(v[..., 0] * d[None, :, 1] - v[..., 1] * d[None, :, 0])
    sin = cross / (np.hypot(v[..., 0], v[..., 1]) * length[None] + 1e-9)
    below = mid[None, :, 1] > cand[:, None, 1] + 0.02 * h
    ang_err = np.arcsin(np.clip(sin, 0.0, 1.0))
    score = (length[None] * np.exp(-0.5 * (ang_err / cfg.sigma_rad) ** 2) * below).sum(axis=1)
    score /= length.sum()
    best = int(np.argmax(score))
    amount = min(1.0, float(length.sum()) / (cfg.full_length * w))
    conf = float(np.clip(score[best] / cfg.min_support, 0.0, 1.0)) * amount
    return RoadVP(cand[best].copy(), conf, score.reshape(len(gy), len(gx)))
