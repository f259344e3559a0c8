"""``bendpath eval``: score path (and side) masks against a ground-truth data set."""

from __future__ import annotations

import argparse
import shlex
import sys
from functools import partial
from pathlib import Path

from bendpath_ros.evaluation.datasets import LAYOUTS, open_dataset
from bendpath_ros.evaluation.report import markdown_report, write_reports
from bendpath_ros.evaluation.runner import evaluate

DESCRIPTION = """\
Run the pipeline (bendpath_ros.core.pipeline.understand) on every frame of DATA_DIR and
score its mask against the ground truth at the truth's resolution: path = labels {1, 2},
side = {3, 4} (where the truth has sides).  Scores: IoU = TP/(TP+FP+FN), the bending
paper's error = (FP+FN)/(TP+FP+FN), F1; dataset-level (summed counts) and per-image mean.
Beside every method, computed in the same run: the fixed average mask (per-pixel average of
the true path masks, thresholded at the threshold best for it; in-sample and
leave-one-out) and a fixed bottom trapezoid.

Layouts: ycor (<id>/rgb.jpg + labels.png: path = labels 1 and 3, label 0 ignored; strict
variant = label 1 only), trail_mask (<id>/rgb.jpg + trail_mask.png) and synth (what
'bendpath synth' writes; adds slope-sign / Table 3 motion accuracy and |slope error| by
slope range).  Writes OUT/eval.md (also printed), OUT/eval.json (per-frame scores) and
OUT/contact_sheet.png (best, median and worst frame of auto, or of the only method:
image | truth | ours; OUT/contact_sheet_<method>.png for the others).  Exit status 0;
1 when a method raised on some frame (scored as an empty mask); 2 on bad arguments or an
unreadable data set.
"""

METHODS = ('bending', 'forest', 'auto')


def register(subparsers, name: str = 'eval', summary: str = '') -> None:
    """Add the ``eval`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(name, help=summary, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('data_dir', metavar='DATA_DIR', help='ground-truth data set folder')
    p.add_argument('--method', choices=METHODS + ('all',), default='auto',
                   help='method to score; all = bending, forest and auto (default auto)')
    p.add_argument('--strict', action='store_true',
                   help='score only the strict path variant (ycor: label 1); default: '
                        'the normal and, where defined, the strict variant')
    p.add_argument('--limit', type=int, metavar='N', help='first N frames only')
    p.add_argument('--layout', choices=('auto',) + LAYOUTS, default='auto',
                   help='data set layout (default: detected)')
    p.add_argument('--out', metavar='DIR', default='bendpath-eval',
                   help='output folder (default ./%(default)s)')
    p.add_argument('--jobs', type=int, default=1, metavar='J',
                   help='worker processes (default 1)')
    p.add_argument('--quiet', action='store_true', help='do not print the table')
    p.set_defaults(func=run)


def method_callables(names):
    """Return ``{name: image -> SceneUnderstanding}`` for pipeline method names."""
    from bendpath_ros.core.pipeline import understand
    return {n: partial(understand, method=n) for n in names}


def _command_of(args: argparse.Namespace) -> str:
    """Rebuild the command line of ``args`` (printed in the report)."""
    parts = [args.data_dir, '--method', args.method]
    if args.strict:
        parts.append('--strict')
    if args.limit is not None:
        parts += ['--limit', str(args.limit)]
    if args.layout != 'auto':
        parts += ['--layout', args.layout]
    parts += ['--out', args.out, '--jobs', str(args.jobs)]
    return 'bendpath eval ' + shlex.join(parts)


def run(args: argparse.Namespace, methods=None) -> int:
    """Evaluate; ``methods`` (name -> callable) replaces the pipeline (tests, benchmarks)."""
    if args.jobs < 1 or (args.limit is not None and args.limit < 1):
        print('bendpath eval: --jobs and --limit must be >= 1', file=sys.stderr)
        return 2
    try:
        dataset = open_dataset(args.data_dir, layout=args.layout, limit=args.limit)
    except ValueError as exc:
        print(f'bendpath eval: {exc}', file=sys.stderr)
        return 2
    if methods is None:
        names = METHODS if args.method == 'all' else (args.method,)
        methods = method_callables(names)
    variants = ('path_strict',) if args.strict else ('path', 'path_strict')
    if args.strict and not dataset.has_strict:
        print(f'bendpath eval: {dataset.layout} data has no strict variant; scoring the '
              'normal path', file=sys.stderr)
        variants = ('path',)

    def progress(done, total):
        if not args.quiet and (done == total or done % 50 == 0):
            print(f'  {done}/{total} frames', file=sys.stderr)

    try:
        result = evaluate(dataset, methods, jobs=args.jobs, variants=variants,
                          progress=progress)
    except ValueError as exc:
        print(f'bendpath eval: {exc}', file=sys.stderr)
        return 2
    command = _command_of(args)
    paths = write_reports(result, Path(args.out), methods, command)
    if not args.quiet:
        print(markdown_report(result, command))
        print('wrote ' + ', '.join(str(p) for p in paths.values()))
    if result.n_errors:
        print(f'bendpath eval: {result.n_errors} method runs raised; see {paths["json"]}',
              file=sys.stderr)
        return 1
    return 0
