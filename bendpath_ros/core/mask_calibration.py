"""The mask confidence as a measured probability: how often a frame's path mask is right.

Each method gives its mask a confidence (the forest road's colour and geometry support,
the bending method's vanishing points and boards, their vote in ``auto``): a score that
orders frames and weighs the methods in the vote, but not a probability of anything
(docs/measurements.md).  :func:`mask_probability` maps the score to the measured
probability of the event "the mask is right": its path overlaps the true path with an IoU
of at least :data:`MASK_EVENT_IOU`, or it is empty where the frame shows no path at all.

The map is monotone and piecewise linear (knots of an isotonic regression of the event on
the score, each data set carrying the same weight), one per method, in
:data:`~._mask_calibration_table.TABLE`; ``python -m
bendpath_ros.evaluation.mask_calibration`` fits it on development frames of more than one
source and prints the reliability table (probability bin -> fraction right, count) on the
frames held out of the fit.  The score itself stays what the methods and the ``auto``
vote use; only the published ``mask_confidence`` is the probability.
"""

from __future__ import annotations

import math

import numpy as np

from bendpath_ros.core._mask_calibration_table import TABLE

__all__ = ['MASK_EVENT_IOU', 'mask_probability']

#: Path IoU at which a frame's mask counts as right (the usual detection criterion).
MASK_EVENT_IOU = float(TABLE['event_iou'])


def mask_probability(method: str, confidence: float, table: dict | None = None) -> float:
    """Return the probability that ``method``'s mask of a frame with ``confidence`` is right.

    NaN for a method without a fitted map or a non-finite confidence.  ``table``: the
    ``methods`` part of a table of the shape of :data:`~._mask_calibration_table.TABLE`
    (default the shipped one).

    Examples
    --------
    >>> p = [mask_probability('auto', c) for c in (0.0, 0.5, 1.0)]
    >>> p == sorted(p) and all(0.0 <= v <= 1.0 for v in p)
    True
    >>> math.isnan(mask_probability('no such method', 0.5))
    True
    """
    table = (TABLE['methods'] if table is None else table).get(method)
    if table is None or confidence is None or not math.isfinite(float(confidence)):
        return float('nan')
    return float(np.interp(float(confidence), table['confidence'], table['probability']))
