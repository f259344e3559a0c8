"""Fit and check the slope confidence calibration (``core.slope_cues.calibration``).

Run ``python -m bendpath_ros.evaluation.slope_calibration SET... --holdout SPLIT...
[--fit] [--records FILE] [--jobs N]``.  SETs are slope sets of
:mod:`bendpath_ros.evaluation.slope_sets` (``gen:SEED[:N]``, a slope-dev or a
kitti-level-dev folder).  Every frame whose decision chose a verdict gives one sample:
the verdict's features (:func:`~bendpath_ros.core.slope_cues.calibration.features`) and
whether its Table 3 motion is right (:func:`~.slope_sets.truth_motion`; frames with a
true slope between 1.5 and 3 deg are not samples).  Frames of the ``--holdout`` splits
are left out of the fit.

The fit is an L2-regularised logistic regression (Newton steps); each source (data set)
carries the same total weight, so the many generated frames do not drown the
independent renderer and the real roads; ``--source-weight gen=0.25`` scales a source
down further (the generator the cues were tuned on).  ``--fit`` writes the coefficients to
``core/slope_cues/_calibration_table.py``; without it the current table is only checked.
The command prints the reliability table (confidence bin -> fraction right, count) on the
fitted and on the held-out frames, and ``--records FILE`` keeps the per-frame records
(JSON) so that a refit does not run the pipeline again.  ``--degrade blur,noise`` adds
every frame's copies through those degradations (:mod:`.degrade`), each as a source of
its own, to the records (and so to a fit); the shipped table is fitted on the frames as
they are (a fit with degraded copies was measured and not kept: docs/experiments.md,
"Degraded images").
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

import numpy as np

from bendpath_ros.evaluation.degrade import DEGRADATIONS, degraded_frames, parse_degradations
from bendpath_ros.evaluation.slope_sets import (
    evaluate_frames,
    open_slope_set,
    reliability_table,
    truth_motion,
)

TABLE_FILE = Path(__file__).resolve().parents[1] / 'core' / 'slope_cues' / '_calibration_table.py'


def samples(records: list[dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(X, y, source, split)`` of the records with a chosen verdict and a truth."""
    rows = [r for r in records if r.get('features') is not None
            and truth_motion(r['truth_deg']) is not None]
    if not rows:
        return np.zeros((0, 0)), np.zeros(0, bool), np.zeros(0, object), np.zeros(0, object)
    x = np.array([r['features'] for r in rows], float)
    y = np.array([r['candidate_motion'] == truth_motion(r['truth_deg']) for r in rows])
    return (x, y, np.array([r['set'] for r in rows], object),
            np.array([str(r['split']) for r in rows], object))


def fit_logistic(x: np.ndarray, y: np.ndarray, weight: np.ndarray, l2: float = 1.0,
                 iterations: int = 50) -> tuple[np.ndarray, float]:
    """Return ``(w, b)`` of ``P = 1 / (1 + exp(-(x w + b)))`` (weighted, L2 on ``w``)."""
    n, d = x.shape
    a = np.hstack([x, np.ones((n, 1))])
    beta = np.zeros(d + 1)
    reg = np.full(d + 1, l2)
    reg[-1] = 0.0
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-np.clip(a @ beta, -30, 30)))
        grad = a.T @ (weight * (p - y)) + reg * beta
        hess = (a * (weight * p * (1 - p))[:, None]).T @ a + np.diag(reg + 1e-9)
        step = np.linalg.solve(hess, grad)
        beta -= step
        if np.max(np.abs(step)) < 1e-8:
            break
    return beta[:-1], float(beta[-1])


def source_weights(source: np.ndarray, scale: dict[str, float] | None = None) -> np.ndarray:
    """Return per-sample weights giving each source the same total weight (mean 1).

    ``scale`` multiplies the weight of the sources whose name starts with a key (e.g.
    ``{'gen': 0.25}``: the generator the cues were tuned on counts a quarter of an
    independent source).
    """
    names, counts = np.unique(source, return_counts=True)
    per = {n: len(source) / (len(names) * c) for n, c in zip(names, counts, strict=True)}
    for n in per:
        for prefix, f in (scale or {}).items():
            if str(n).startswith(prefix):
                per[n] *= f
    return np.array([per[s] for s in source])


def _source_scale(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        if not sep or not name:
            raise SystemExit(f'--source-weight {item!r}: expected NAME=WEIGHT')
        out[name] = float(value)
    return out


def write_table(w: np.ndarray, b: float, note: str, path: Path = TABLE_FILE) -> None:
    """Write the coefficients as the generated module ``_calibration_table.py``."""
    from bendpath_ros.core.slope_cues.calibration import FEATURE_NAMES
    lines = ['"""Coefficients of the slope calibration (generated; do not edit by hand).', '',
             note, '"""', '', 'TABLE = {', f"    'intercept': {b:.6f},", "    'weights': {"]
    lines += [f'        {name!r}: {v:.6f},' for name, v in zip(FEATURE_NAMES, w, strict=True)]
    lines += ['    },', '}', '']
    path.write_text('\n'.join(lines))


def log_loss(conf: np.ndarray, right: np.ndarray) -> float:
    """Mean negative log-likelihood of ``right`` (bool) under the probabilities ``conf``."""
    p = np.clip(np.asarray(conf, float), 1e-6, 1.0 - 1e-6)
    r = np.asarray(right, bool)
    return float(-np.mean(np.where(r, np.log(p), np.log(1.0 - p)))) if r.size else math.nan


def _print_table(title: str, conf: np.ndarray, right: np.ndarray) -> None:
    print(f'\n{title} ({len(conf)} decisions, log-loss {log_loss(conf, right):.3f})\n')
    print('| confidence | decisions | motion right |')
    print('|---|---|---|')
    for lo, hi, n, frac in reliability_table(conf, right):
        print(f"| {lo:.1f}-{hi:.1f} | {n} | {'n/a' if math.isnan(frac) else f'{frac:.2f}'} |")


def main(argv=None) -> int:
    """Run the command; return 0."""
    from bendpath_ros.core.slope_cues.calibration import FEATURE_NAMES, predict
    ap = argparse.ArgumentParser(prog='python -m bendpath_ros.evaluation.slope_calibration',
                                 description=__doc__.split('\n\n')[0])
    ap.add_argument('sets', nargs='*', metavar='SET')
    ap.add_argument('--holdout', nargs='*', default=[], metavar='SPLIT',
                    help='splits left out of the fit (gen seeds, slope-dev seeds, a / b)')
    ap.add_argument('--fit', action='store_true', help='write the fitted table')
    ap.add_argument('--records', metavar='FILE', help='read / write per-frame records here')
    ap.add_argument('--jobs', type=int, default=1)
    ap.add_argument('--l2', type=float, default=1.0, help='L2 penalty on the weights')
    ap.add_argument('--degrade', metavar='NAMES', default='',
                    help='also the copies of every frame degraded by each of these '
                         '(comma-separated: ' + ', '.join(DEGRADATIONS) + '); each '
                         'degraded copy of a set is a source of its own, SET+NAME')
    ap.add_argument('--source-weight', nargs='*', default=[], metavar='NAME=W',
                    help='scale the weight of the sources whose name starts with NAME '
                         '(e.g. gen=0.25)')
    args = ap.parse_args(argv)
    records: list[dict] = []
    if args.records and Path(args.records).is_file():
        records = json.loads(Path(args.records).read_text())
        print(f'{len(records)} records read from {args.records}')
    if args.sets:
        frames = [f for s in args.sets for f in open_slope_set(s)]
        records += evaluate_frames(frames, 'auto', args.jobs)
        if args.degrade:
            with tempfile.TemporaryDirectory(prefix='bendpath-degrade-') as tmp:
                for name in parse_degradations(args.degrade):
                    copies = degraded_frames(frames, name, Path(tmp) / name)
                    records += evaluate_frames(copies, 'auto', args.jobs)
        if args.records:
            Path(args.records).write_text(json.dumps(records))
    x, y, source, split = samples(records)
    held = np.isin(split, args.holdout)
    if args.fit:
        fit = ~held
        weights = source_weights(source[fit], _source_scale(args.source_weight))
        w, b = fit_logistic(x[fit], y[fit].astype(float), weights, args.l2)
        sets = ', '.join(sorted(set(source[fit])))
        write_table(w, b, f'Fitted on {int(fit.sum())} decisions of {sets}\n(held out: '
                          f"{' '.join(args.holdout) or 'none'}; l2 {args.l2:g}; source "
                          f"weights {' '.join(args.source_weight) or 'equal'}) by\n"
                          'python -m bendpath_ros.evaluation.slope_calibration --fit.')
        table = {'intercept': b, 'weights': dict(zip(FEATURE_NAMES, w, strict=True))}
        print('\nweights: ' + ', '.join(f'{n} {v:+.2f}' for n, v in table['weights'].items()
                                         if abs(v) > 1e-3) + f', intercept {b:+.2f}')
    else:
        table = None
    conf = predict(x, table) if len(x) else np.zeros(0)
    for name in sorted(set(source)):
        for part, sel in (('fitted', ~held), ('held out', held)):
            s = (source == name) & sel
            if s.any():
                _print_table(f'{name}, {part}', conf[s], y[s])
    if held.any():
        _print_table('all sources, held out', conf[held], y[held])
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
