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

The path surfaces (``Surface.kind`` in :data:`PATH_KINDS`) get the same treatment:
:func:`surface_probability` maps a surface's own confidence to the measured probability
that at least :data:`SURFACE_EVENT_PRECISION` of its image polygon lies on the true path,
one map per method and kind, fitted by the same command on the surfaces each method
publishes.  The
published surfaces (``bendpath/surfaces``, ``segment --json``) carry it as their
confidence; ``Surface.confidence`` stays the score inside the core.
"""

from __future__ import annotations

import math

import numpy as np

from bendpath_ros.core._mask_calibration_table import TABLE

__all__ = ['MASK_EVENT_IOU', 'PATH_KINDS', 'SURFACE_EVENT_PRECISION', 'mask_probability',
           'surface_probability']

#: Path IoU at which a frame's mask counts as right (the usual detection criterion).
MASK_EVENT_IOU = float(TABLE['event_iou'])
#: The surfaces a robot drives on (``Surface.kind``): the ones with a measured probability.
PATH_KINDS = ('floor', 'bending', 'road')
#: Share of a path surface's polygon that must lie on the true path for it to count as right.
SURFACE_EVENT_PRECISION = float(TABLE.get('surface_event_precision', 0.5))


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
    return _read_map((TABLE['methods'] if table is None else table).get(method), confidence)


def _read_map(knots: dict | None, confidence: float | None) -> float:
    """Read a fitted map (``confidence`` -> ``probability`` knots); NaN without one."""
    if knots is None or confidence is None or not math.isfinite(float(confidence)):
        return float('nan')
    return float(np.interp(float(confidence), knots['confidence'], knots['probability']))


def surface_probability(method: str, kind: str, confidence: float,
                        table: dict | None = None) -> float:
    """Return the probability that ``method``'s path surface of ``kind`` is right.

    Right: at least :data:`SURFACE_EVENT_PRECISION` of its image polygon lies on the true
    path.  One map per method and kind of :data:`PATH_KINDS` (``auto`` publishes the
    forest road's ``'road'`` and the bending method's ``'floor'`` and ``'bending'``
    surfaces that agree with its fused mask; the ``bending`` method all of its own, which
    are right far less often on real trails).  NaN for the side and overhead surfaces (no
    data set labels their planes: a fence's plane is mostly the background seen through
    it), for a method or kind without a fitted map and for a non-finite confidence.
    ``table``: the ``surfaces`` part of a table of the shape of
    :data:`~._mask_calibration_table.TABLE` (default the shipped one).

    Examples
    --------
    >>> p = [surface_probability('auto', 'road', c) for c in (0.0, 0.5, 1.0)]
    >>> p == sorted(p) and all(0.0 <= v <= 1.0 for v in p)
    True
    >>> math.isnan(surface_probability('auto', 'left', 0.9))
    True
    """
    maps = (TABLE.get('surfaces', {}) if table is None else table).get(method, {})
    return _read_map(maps.get(kind), confidence)
