"""Exposure normalisation: an under-exposed frame brought to a normal exposure first.

Beyond both papers.  Every stage reads intensity differences against fixed thresholds:
LSD's gradient bound (``LineConfig.lsd_quant``), the step responses of the path outline,
the trunk and skyline contrasts.  A frame with a third of the light (dusk, forest shade,
a camera whose auto-exposure lags a bright sky it just left) has a third of every
gradient, and most of them fall below those thresholds: on such copies of the slope and
mask sets nearly every frame went without an answer (docs/experiments.md, "Exposure").

:func:`normalise_exposure` multiplies the frame by one gain so that its bright end (the
``percentile`` of the brightest colour channel, on every fourth row and column) reaches
``target``, when that gain is at least ``min_gain``; the gain is capped at ``max_gain``.
One gain for all channels and pixels keeps ratios of intensity, hence the colours'
chromaticity and the geometry of every edge; noise is amplified with the signal, which
is what a camera's own gain does.  Frames exposed as a camera normally exposes them (their
highlights within ``min_gain`` of ``target``) are returned unchanged, so the stages tuned
on them see the same pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from bendpath_ros.core._config import param

__all__ = ['ExposureConfig', 'exposure_gain', 'normalise_exposure']


@dataclass(frozen=True)
class ExposureConfig:
    """Parameters of :func:`normalise_exposure`."""

    enabled: bool = param(True, 'bring an under-exposed frame to a normal exposure before '
                                'any stage (one gain for the whole frame)')
    percentile: float = param(99.0, "the frame's bright end: this percentile of the brightest "
                                    'colour channel', 50.0, 100.0)
    target: float = param(200.0, 'grey level the bright end is brought to', 16.0, 255.0)
    min_gain: float = param(2.0, 'frames needing less gain than this are left as they are '
                                 '(normally exposed)', 1.0, 16.0)
    max_gain: float = param(4.0, 'largest gain applied (a nearly black frame stays dark)',
                            1.0, 16.0)


def exposure_gain(image: np.ndarray, config: ExposureConfig | None = None) -> float:
    """Return the gain :func:`normalise_exposure` applies to ``image`` (1.0: none).

    ``image`` (H, W) or (H, W, C) uint8 (other dtypes are never gained: 1.0).  The bright
    end is the configured percentile (the smallest grey level that many samples reach) of
    the brightest of the first three channels per pixel, sampled on every fourth row and
    column (a 640x480 frame: 19 200 samples, about 0.2 ms).
    """
    cfg = config or ExposureConfig()
    img = np.asarray(image)
    if not cfg.enabled or img.dtype != np.uint8 or img.size == 0 or img.ndim not in (2, 3):
        return 1.0
    h, w = img.shape[:2]
    small = cv2.resize(img, (max(w // 4, 1), max(h // 4, 1)), interpolation=cv2.INTER_NEAREST)
    if small.ndim == 3:
        chans = cv2.split(small)[:3]
        small = chans[0] if len(chans) == 1 else np.maximum.reduce(chans)
    counts = np.cumsum(np.bincount(small.ravel(), minlength=256))
    bright = float(np.searchsorted(counts, cfg.percentile / 100.0 * counts[-1]))
    gain = min(cfg.target / max(bright, 1.0), cfg.max_gain)
    return gain if gain >= cfg.min_gain else 1.0


def normalise_exposure(image: np.ndarray, config: ExposureConfig | None = None) -> np.ndarray:
    """Return ``image`` times :func:`exposure_gain` (uint8, clipped), or ``image`` itself.

    The same array object comes back when no gain applies (normal exposure, not uint8,
    or disabled), so callers can tell by identity.  An alpha channel is kept as it is.
    """
    gain = exposure_gain(image, config)
    if gain == 1.0:
        return image
    img = np.asarray(image)
    out = img.copy()
    colour = out[..., :3] if out.ndim == 3 else out
    colour[...] = np.clip(colour.astype(np.float32) * gain + 0.5, 0, 255).astype(np.uint8)
    return out
