"""Fit and check the map from mask confidence to probability (``core.mask_calibration``).

Run ``python -m bendpath_ros.evaluation.mask_calibration FILE... [--holdout TEXT...]
[--holdout-file FILE...] [--fit]``.  Each FILE holds the per-frame records of
``python -m bendpath_ros.evaluation.mask_robustness DATA --method all --variants none
--json FILE`` for one data set (a source).  A frame's event is that its mask is right
(:data:`~bendpath_ros.core.mask_calibration.MASK_EVENT_IOU`): a path IoU of at least that
much where the truth has path pixels, no path pixel where it has none.

Frames held out of the fit: the held-out sequences of a data set that has sequences (its
records' ``held_out``, as ``mask_robustness`` splits ycor-dev), every frame whose id
contains one of the ``--holdout`` texts (``_0003_``: slope-dev's third seed), and every
frame of a ``--holdout-file``.  The fit, per method, is an isotonic regression (pool
adjacent violators) of the event on the confidence over the other frames, each source
carrying the same total weight, each block's rate pulled towards the pooled rate by one
frame's weight (no block says 0 or 1 from a handful of frames); the knots are the blocks'
mean confidences.  ``--fit`` writes them to ``core/_mask_calibration_table.py``; without it
the current table is checked.  The command prints, per method, the reliability table of
the raw confidence and of the probability (bin -> fraction right, count) and the Brier
score, on the fitted and on the held-out frames.  ``--variant NAME`` checks the table on
the frames of one camera variation instead (records of ``mask_robustness --variants``,
each mask scored on the pixels the variation keeps): the probability must hold for
cameras and mounts the fit did not see.

The path surfaces' maps (``core.mask_calibration.surface_probability``) are fitted the
same way from the same records (their ``surfaces``: every floor, bending and road surface
that each of ``--methods`` published), one map per method and kind; a surface's
event is that at least
:data:`~bendpath_ros.core.mask_calibration.SURFACE_EVENT_PRECISION` of its polygon lies on
the true path, and a frame's surfaces are held out with the frame.
"""

from __future__ import annotations

import argparse
import json
import pprint
from functools import partial
from pathlib import Path

import numpy as np

from bendpath_ros.core.mask_calibration import (
    MASK_EVENT_IOU,
    PATH_KINDS,
    SURFACE_EVENT_PRECISION,
    mask_probability,
    surface_probability,
)
from bendpath_ros.evaluation.slope_sets import format_reliability, reliability_table

TABLE_FILE = Path(__file__).resolve().parents[1] / 'core' / '_mask_calibration_table.py'


def _records_held_out(data: dict, holdout: tuple[str, ...], held_out_file: bool):
    """Yield ``(record, held out)`` per frame of one records file (module docstring)."""
    sequences = len(set(data.get('sequence') or [0]))
    flags = data.get('held_out') or [False] * len(data['records'])
    for rec, flag in zip(data['records'], flags, strict=False):
        yield rec, (held_out_file or (sequences > 1 and bool(flag))
                    or any(text in rec['id'] for text in holdout))


def frame_samples(data: dict, method: str, source: str, holdout: tuple[str, ...] = (),
                  held_out_file: bool = False, variant: str | None = None) -> list[dict]:
    """Return ``{source, id, confidence, right, held_out}`` per frame of one records file.

    ``variant``: the frames of that camera variation (``mask_robustness --variants``)
    instead of the frames as they are: its masks, scored on the pixels it keeps.
    """
    out = []
    for rec, held in _records_held_out(data, holdout, held_out_file):
        if variant is not None:
            got = rec.get('variants', {}).get(variant, {}).get(method)
            if got is None or 'confidence' not in got:
                continue
            confidence, (tp, fp, fn, _) = got['confidence'], got['path'][0]
        elif method in rec['confidence'] and method in rec['orig']:
            confidence, (tp, fp, fn, _) = rec['confidence'][method], rec['orig'][method]['path']
        else:
            continue
        if tp + fn == 0:
            right = fp == 0                       # no path in the truth: right when empty
        else:
            right = tp / (tp + fp + fn) >= MASK_EVENT_IOU
        out.append({'source': source, 'id': rec['id'], 'confidence': float(confidence),
                    'right': bool(right), 'held_out': held})
    return out


def surface_samples(data: dict, method: str, kind: str, source: str,
                    holdout: tuple[str, ...] = (), held_out_file: bool = False) -> list[dict]:
    """Return ``{source, id, confidence, right, held_out}`` per ``kind`` surface of a file.

    The surfaces ``method`` published on the frames as they are (records of
    ``mask_robustness``, ``surfaces``); a surface is right when at least
    :data:`SURFACE_EVENT_PRECISION` of its scored polygon pixels lie on the true path (a
    polygon wholly outside the scored pixels is left out); held out with its frame.
    """
    out = []
    for rec, held in _records_held_out(data, holdout, held_out_file):
        for k, confidence, on_path, scored in rec.get('surfaces', {}).get(method, []):
            if k != kind or scored <= 0:
                continue
            out.append({'source': source, 'id': rec['id'], 'confidence': float(confidence),
                        'right': bool(on_path >= SURFACE_EVENT_PRECISION * scored),
                        'held_out': held})
    return out


def isotonic_knots(x: np.ndarray, y: np.ndarray, w: np.ndarray, prior: float
                   ) -> tuple[list[float], list[float]]:
    """Weighted pool-adjacent-violators fit of ``y`` on ``x``; ``(knot x, knot rate)``.

    Each block's rate is ``(sum w y + prior * m) / (sum w + m)`` with ``m`` the mean
    weight of one frame (one frame's worth of pull towards ``prior``).
    """
    m = float(w.mean())
    # frames of one confidence form one block from the start (ties: many frames score 0)
    xs, inverse = np.unique(x, return_inverse=True)
    sw = np.bincount(inverse, weights=w)
    swy = np.bincount(inverse, weights=w * y.astype(float))
    blocks: list[list[float]] = []          # [sum w, sum w y, sum w x]
    for xi, wi, wyi in zip(xs, sw, swy, strict=True):
        blocks.append([wi, wyi, wi * xi])
        while len(blocks) > 1 and (blocks[-2][1] / blocks[-2][0]
                                   >= blocks[-1][1] / blocks[-1][0]):
            b = blocks.pop()
            blocks[-1] = [blocks[-1][i] + b[i] for i in range(3)]
    knots_x = [b[2] / b[0] for b in blocks]
    knots_p = [(b[1] + prior * m) / (b[0] + m) for b in blocks]
    return [float(v) for v in knots_x], [float(v) for v in np.maximum.accumulate(knots_p)]


def fit_method(samples: list[dict]) -> dict:
    """Fit one method's map on the samples not held out (each source the same weight)."""
    fit = [s for s in samples if not s['held_out']]
    sources = sorted({s['source'] for s in fit})
    n = {src: sum(s['source'] == src for s in fit) for src in sources}
    w = np.array([len(fit) / (len(sources) * n[s['source']]) for s in fit])
    x = np.array([s['confidence'] for s in fit])
    y = np.array([s['right'] for s in fit])
    prior = float(np.sum(w * y) / np.sum(w))
    kx, kp = isotonic_knots(x, y, w, prior)
    return {'confidence': [round(v, 4) for v in kx], 'probability': [round(v, 4) for v in kp],
            'frames': len(fit), 'sources': sources}


def reliability_rows(p: np.ndarray, right: np.ndarray) -> str:
    """``bin: fraction right (count)`` over the bins of the slope's reliability table."""
    return format_reliability(reliability_table(p, right))


def report(samples: list[dict], method: str, table: dict | None = None,
           probability=mask_probability, what: str = 'frames') -> str:
    """Reliability of the raw confidence and of the probability, per split and source.

    ``table``: the maps to read the probability from (default the shipped ones);
    ``probability``: :func:`mask_probability` or, for surfaces (``method`` then a kind),
    :func:`surface_probability` with its method bound (``(kind, score, table)``).
    """
    lines = []
    for held in (False, True):
        for src in sorted({s['source'] for s in samples}):
            rows = [s for s in samples if s['held_out'] == held and s['source'] == src]
            if not rows:
                continue
            c = np.array([s['confidence'] for s in rows])
            right = np.array([s['right'] for s in rows])
            p = np.array([probability(method, v, table) for v in c])
            name = f"{method}, {src}, {'held out' if held else 'fitted'} ({len(rows)} {what}, " \
                   f'{right.mean():.2f} right)'
            lines.append(f'{name}\n  raw confidence: {reliability_rows(c, right)}; '
                         f'Brier {np.mean((c - right) ** 2):.3f}')
            if np.all(np.isfinite(p)):
                lines.append(f'  probability:    {reliability_rows(p, right)}; '
                             f'Brier {np.mean((p - right) ** 2):.3f}')
    return '\n'.join(lines)


def write_table(methods: dict, surfaces: dict) -> None:
    """Write ``core/_mask_calibration_table.py`` with the fitted maps."""
    TABLE_FILE.write_text(
        '"""Fitted by ``python -m bendpath_ros.evaluation.mask_calibration --fit``; do not edit.'
        '\n\nOne map per method from the mask confidence to the probability that the mask is'
        '\nright, one per path surface kind from the surface confidence to the probability'
        '\nthat the surface lies on the path (``core.mask_calibration``): knots'
        '\n``confidence`` -> ``probability``.\n"""\n\n'
        'TABLE = ' + pprint.pformat({'event_iou': MASK_EVENT_IOU, 'methods': methods,
                                     'surface_event_precision': SURFACE_EVENT_PRECISION,
                                     'surfaces': surfaces},
                                    width=88, sort_dicts=True) + '\n')


def main(argv: list[str] | None = None) -> int:
    """Check the shipped maps (or fit and write them, ``--fit``) and print the tables."""
    parser = argparse.ArgumentParser(prog='python -m bendpath_ros.evaluation.mask_calibration',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('files', nargs='+', metavar='FILE',
                        help='mask_robustness --json records, one data set each')
    parser.add_argument('--holdout', nargs='*', default=[], metavar='TEXT',
                        help='frames whose id contains TEXT are held out of the fit')
    parser.add_argument('--holdout-file', nargs='*', default=[], metavar='FILE',
                        help='records files held out of the fit entirely')
    parser.add_argument('--methods', default='auto,forest,bending',
                        help='comma-separated methods (default auto,forest,bending)')
    parser.add_argument('--fit', action='store_true', help='write the fitted table')
    parser.add_argument('--variant', metavar='NAME',
                        help="score the frames of this camera variation (e.g. 'hood cut 15%%',"
                             ' recorded by mask_robustness --variants) instead; no fit')
    args = parser.parse_args(argv)
    files = [(f, False) for f in args.files] + [(f, True) for f in args.holdout_file]
    data = {f: json.loads(Path(f).read_text()) for f, _ in files}
    methods = [m for m in args.methods.split(',') if m]
    fitted = {}
    by_method = {}
    for method in methods:
        samples = []
        for f, held in files:
            samples += frame_samples(data[f], method, Path(f).stem, tuple(args.holdout), held,
                                     args.variant)
        if not samples:
            continue
        by_method[method] = samples
        fitted[method] = fit_method(samples)
    fitted_surfaces: dict = {}
    by_kind = {}
    for method in () if args.variant else methods:
        for kind in PATH_KINDS:
            samples = []
            for f, held in files:
                samples += surface_samples(data[f], method, kind, Path(f).stem,
                                           tuple(args.holdout), held)
            if samples:
                by_kind[method, kind] = samples
                fitted_surfaces.setdefault(method, {})[kind] = fit_method(samples)
    table = surface_table = None
    if args.fit and args.variant:
        parser.error('--fit fits the frames as they are; it takes no --variant')
    if args.fit:
        write_table(fitted, fitted_surfaces)
        table, surface_table = fitted, fitted_surfaces
        print(f'wrote {TABLE_FILE}')
    for method, samples in by_method.items():
        print(report(samples, method, table))
        print()
    for (method, kind), samples in by_kind.items():
        print(report(samples, kind, surface_table, partial(surface_probability, method),
                     f'{method} surfaces'))
        print()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
