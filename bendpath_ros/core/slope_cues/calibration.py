"""Calibrated confidence: the probability that a slope decision's Table 3 motion is right.

A logistic model over a few measured quantities of the chosen verdict
(:func:`features`): which cue and kind decided (one indicator per ``source``), how far
its G lies beyond the dead band, its support, the fit quality where the cue has one
(gain, residual, far rows of the width profile), the layout vanishing points'
confidence, and how many other cues agree or disagree.  Its coefficients
(:data:`~._calibration_table.TABLE`) are fitted by
``python -m bendpath_ros.evaluation.slope_calibration --fit`` on development frames of
more than one source (our generator, the independent renderer of slope-dev, real level
roads of kitti-level-dev); the same command prints the reliability table (confidence bin
-> fraction right, count) on the frames held out of the fit.  The model gives
probabilities, not scores: a confidence of 0.8 means that about 8 in 10 such decisions
had the right motion on that data.
"""

from __future__ import annotations

import math

import numpy as np

from bendpath_ros.core.slope_cues._calibration_table import TABLE
from bendpath_ros.core.slope_cues.verdict import SlopeVerdict

__all__ = ['SOURCES', 'FEATURE_NAMES', 'NEAR_DEAD_BAND_DEG', 'features', 'predict']

#: Every ``source`` a deciding verdict can have (one indicator feature each).
SOURCES = ('outline profile', 'outline crest', 'horizontal (weak outline)', 'board width far',
           'board width crest', 'fence posts', 'fence posts level', 'skyline crest',
           'skyline rise', 'skyline level', 'vanishing points')

_CONTINUOUS = ('level', 'margin', 'near_dead_band', 'steep', 'log_support', 'gain', 'sigma',
               'far_rows', 'vp_confidence', 'agree', 'disagree')
#: Width (deg) of the ramp of the ``near_dead_band`` feature: about the median magnitude
#: error of the deciding cues on independent data (1.2-1.8 deg on slope-dev, docs/slope.md).
NEAR_DEAD_BAND_DEG = 2.0
#: Names of the entries of :func:`features`, in order.
FEATURE_NAMES = tuple(f'source={s}' for s in SOURCES) + _CONTINUOUS


def features(verdict: SlopeVerdict, agree: int, disagree: int, vp_confidence: float,
             dead_band_rad: float) -> np.ndarray:
    """Return the feature vector ``(len(FEATURE_NAMES),)`` of a deciding verdict.

    ``margin``: ``(|G| - dead band)`` in degrees over 15, clipped to 0..1 (0 for level);
    ``near_dead_band``: 1 at the dead band's edge falling to 0 :data:`NEAR_DEAD_BAND_DEG`
    beyond it (0 for level): the cues' magnitude errors are one to two degrees, so a G
    just beyond the dead band is about as likely to belong inside it;
    ``steep``: 1 for ``|G| > 20`` deg (steeper than most paths a ground robot drives, and
    where most fits that ran away end);
    ``log_support``: ``log(1 + support) / 6``; ``gain``, ``sigma`` (residual px / 10,
    clipped to 1) and ``far_rows`` (/ 300, clipped) where the verdict has them, else 0;
    ``agree`` / ``disagree`` clipped to 3.
    """
    ev = verdict.evidence
    x = np.zeros(len(FEATURE_NAMES))
    if verdict.source in SOURCES:
        x[SOURCES.index(verdict.source)] = 1.0
    g = abs(float(verdict.slope_rad or 0.0))
    level = verdict.kind == 'level'
    margin = 0.0 if level else np.clip(math.degrees(g - dead_band_rad) / 15.0, 0.0, 1.0)
    near = 0.0 if level else np.clip(1.0 - math.degrees(g - dead_band_rad) / NEAR_DEAD_BAND_DEG,
                                     0.0, 1.0)
    vals = {'level': float(level), 'margin': margin, 'near_dead_band': float(near),
            'steep': float(g > math.radians(20.0)),
            'log_support': math.log1p(max(float(ev.get('support', 0.0)), 0.0)) / 6.0,
            'gain': float(np.clip(ev.get('gain', 0.0), 0.0, 1.0)),
            'sigma': float(np.clip(ev.get('sigma_px', 0.0) / 10.0, 0.0, 1.0)),
            'far_rows': float(np.clip(ev.get('far_rows', 0.0) / 300.0, 0.0, 1.0)),
            'vp_confidence': float(np.clip(vp_confidence, 0.0, 1.0)),
            'agree': float(min(agree, 3)), 'disagree': float(min(disagree, 3))}
    n = len(SOURCES)
    for i, name in enumerate(_CONTINUOUS):
        x[n + i] = vals[name]
    return x


def predict(x: np.ndarray, table: dict | None = None) -> np.ndarray:
    """Probability of the right motion for feature rows ``x`` ``(N, F)`` or ``(F,)``."""
    t = TABLE if table is None else table
    w = np.array([t['weights'].get(name, 0.0) for name in FEATURE_NAMES])
    z = np.asarray(x, float) @ w + float(t['intercept'])
    return 1.0 / (1.0 + np.exp(-np.clip(z, -30.0, 30.0)))
