"""Temporal consistency of the road mask over a sequence (beyond the forest-road paper).

A vehicle camera sees nearly the same road in consecutive frames, so a per-pixel
exponential moving average of the road indicator suppresses single-frame flicker (a
shadow that breaks the colour road, a frame without trunks).  The state is the averaged
road probability at the working resolution of the masks it is fed; it resets itself
when the mask size changes or after ``max_gap`` frames without a road.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class TemporalConfig:
    """Parameters of :class:`RoadSmoother`."""

    alpha: float = field(default=0.5, metadata={
        'description': 'weight of the newest frame in the moving average (1 = no memory)',
        'range': (0.0, 1.0)})
    threshold: float = field(default=0.5, metadata={
        'description': 'averaged probability at which a pixel is road', 'range': (0.0, 1.0)})
    max_gap: int = field(default=5, metadata={
        'description': 'frames without any road before the state is forgotten',
        'range': (0, 1000)})


class RoadSmoother:
    """Exponential moving average of per-frame road masks, confidence weighted.

    Examples
    --------
    >>> s = RoadSmoother(TemporalConfig(alpha=0.5))
    >>> a = np.zeros((2, 2), bool); a[0] = True
    >>> s.update(a, 1.0).tolist()
    [[True, True], [False, False]]
    >>> s.update(np.zeros((2, 2), bool), 0.2).tolist()
    [[True, True], [False, False]]
    """

    def __init__(self, config: TemporalConfig | None = None) -> None:
        self.config = config or TemporalConfig()
        self._state: np.ndarray | None = None
        self._gap = 0

    def reset(self) -> None:
        """Forget the past frames."""
        self._state = None
        self._gap = 0

    def update(self, road: np.ndarray, confidence: float = 1.0) -> np.ndarray:
        """Fold in one (H, W) bool road mask of the given confidence; return the smoothed mask.

        The newest frame's weight is ``alpha * confidence`` (a frame without evidence
        barely moves the state); the first frame initialises it.
        """
        cfg = self.config
        road = np.asarray(road, bool)
        if self._state is None or self._state.shape != road.shape or self._gap > cfg.max_gap:
            self._state = road.astype(np.float32)
            self._gap = 0
            return road.copy()
        self._gap = 0 if road.any() else self._gap + 1
        a = float(np.clip(cfg.alpha * confidence, 0.0, 1.0))
        self._state = (1.0 - a) * self._state + a * road.astype(np.float32)
        return self._state >= cfg.threshold
