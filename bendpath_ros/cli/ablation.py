"""``bendpath ablation``: what each forest stage and cue adds, baselines in the same run."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

DESCRIPTION = """\
Score the forest-road pipeline stage by stage on a ground-truth data set (the layouts of
'bendpath eval'), in ONE run with the fixed average-mask baselines and the bottom
trapezoid: paper only (Manhattan P1, Eq. 3-16) -> + road vanishing point -> + contour
wedge -> + log-chromaticity colour road -> + greenness gate -> + seed search (= forest)
-> + fusion with bending (= auto) -> + temporal smoother (frames in id order); then
one-change variants of forest and bending alone.  Writes OUT/ablation.md (also printed)
and OUT/ablation.json.  Frames run in order in one process (the temporal row has state).
Exit status 0; 1 when a row raised on some frame; 2 on bad arguments or data.
"""


def register(subparsers, name: str = 'ablation', summary: str = '') -> None:
    """Add the ``ablation`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(name, help=summary, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('data_dir', metavar='DATA_DIR', help='ground-truth data set folder')
    p.add_argument('--limit', type=int, metavar='N', help='first N frames only')
    p.add_argument('--layout', default='auto',
                   help="data set layout (as for 'bendpath eval'; default: detected)")
    p.add_argument('--out', metavar='DIR', default='bendpath-ablation',
                   help='output folder (default ./%(default)s)')
    p.add_argument('--quiet', action='store_true', help='do not print the table')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the ablation; return the exit status."""
    import json

    from bendpath_ros.evaluation.ablation import ablation_markdown, ablation_methods
    from bendpath_ros.evaluation.datasets import open_dataset
    from bendpath_ros.evaluation.report import json_report
    from bendpath_ros.evaluation.runner import evaluate

    if args.limit is not None and args.limit < 1:
        print('bendpath ablation: --limit must be >= 1', file=sys.stderr)
        return 2
    try:
        dataset = open_dataset(args.data_dir, layout=args.layout, limit=args.limit)
    except ValueError as exc:
        print(f'bendpath ablation: {exc}', file=sys.stderr)
        return 2
    parts = [args.data_dir] + (['--limit', str(args.limit)] if args.limit else []) + (
        ['--layout', args.layout] if args.layout != 'auto' else []) + ['--out', args.out]
    command = 'bendpath ablation ' + shlex.join(parts)

    def progress(done, total):
        if not args.quiet and (done == total or done % 50 == 0):
            print(f'  {done}/{total} frames', file=sys.stderr)

    result = evaluate(dataset, ablation_methods(), jobs=1, progress=progress)
    text = ablation_markdown(result, command)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'ablation.md').write_text(text)
    (out / 'ablation.json').write_text(json.dumps(json_report(result, command), indent=1))
    if not args.quiet:
        print(text)
        print(f'wrote {out / "ablation.md"}, {out / "ablation.json"}')
    if result.n_errors:
        print(f'bendpath ablation: {result.n_errors} row runs raised; see '
              f'{out / "ablation.json"}', file=sys.stderr)
        return 1
    return 0
