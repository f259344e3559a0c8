"""``bendpath eval-slope``: score the slope and its Table 3 advice on slope ground truth."""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from bendpath_ros.cli._checkout import python_in_checkout
from bendpath_ros.cli._json import write_json
from bendpath_ros.cli.segment import add_pipeline_config_argument
from bendpath_ros.evaluation.degrade import DEGRADATIONS, degraded_frames

DESCRIPTION = """\
Score the frame slope (method auto) on slope sets in any of three layouts: gen:SEED[:N[:WxH]]
(N frames of our generator, default 200, rendered at WxH, default 640x480, with the focal
length scaled to the width), a slope-dev style folder (truth.json with
camera entries, <stem>.jpg) or a kitti-level-dev style folder (truth.json, <stem>.png).
Per set: frames scored; Table 3 motion right on |G| > 3 deg (an answer of "no slope"
counts as not right); flat frames (|G| <= 1.5 deg) kept flat; frames answered; confident
false alarms (brake / accelerate with confidence >= --min-confidence where the truth is
another motion); dangerous errors (accelerate where the truth is brake); median |error|
(deg) for |G| in 3-6 / 6-9 / >= 9 deg; and the reliability table of the published
confidence (bin -> fraction of decisions whose motion was right, count).  Frames with a
true slope between 1.5 and 3 deg are not scored.

--baseline DIR runs the same frames through another checkout of this package (e.g. the
previous release: git worktree add /tmp/prev <ref>) in the same run, with that
release's own published confidence, and prints its row under each set.
"""

# Runs in a subprocess with the baseline checkout first on sys.path; uses only API that
# every release has (understand, slope_source, random_spec, render_scene).
_BASELINE_SNIPPET = r"""
import json, math, sys
import cv2
cv2.setNumThreads(1)
from bendpath_ros.core.pipeline import understand, slope_source
for line in sys.stdin:
    job = json.loads(line)
    if job["gen_seed"] >= 0:
        from bendpath_ros.core.synthetic import random_spec, render_scene
        img = render_scene(random_spec(job["gen_seed"])).image
    else:
        img = cv2.imread(job["image_path"], cv2.IMREAD_COLOR)
    r = understand(img, "auto")
    conf = getattr(r, "slope_confidence", None)
    conf = r.confidence if conf is None else conf
    print(json.dumps({"slope_deg": None if r.slope_rad is None else math.degrees(r.slope_rad),
                      "motion": r.motion, "confidence": float(conf),
                      "source": slope_source(r)}), flush=True)
"""


def register(subparsers, name: str = 'eval-slope', summary: str = '') -> None:
    """Add the ``eval-slope`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(name, help=summary, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('sets', nargs='+', metavar='SET',
                   help='gen:SEED[:N[:WxH]] or a folder')
    p.add_argument('--min-confidence', type=float, default=None,
                   help="confidence of a 'confident' false alarm (default: the advisor's "
                        'min_confidence)')
    p.add_argument('--baseline', metavar='DIR',
                   help='a checkout of another release to score in the same run')
    p.add_argument('--jobs', type=int, default=1, help='processes (default %(default)s)')
    p.add_argument('--by-source', action='store_true',
                   help='also a table by the deciding cue (slope_source)')
    p.add_argument('--json', metavar='FILE', help='write the scores and per-frame records')
    p.add_argument('--degrade', metavar='NAME', choices=sorted(DEGRADATIONS),
                   help='score copies of the frames degraded by NAME (written to a '
                        'temporary folder; the baseline reads the same files): '
                        + ', '.join(DEGRADATIONS))
    add_pipeline_config_argument(p)     # for this release's run, not the baseline's
    p.set_defaults(func=run)


def _baseline_records(frames, checkout: Path, jobs: int) -> list[dict]:
    """Run the frames through ``checkout``'s pipeline; records in ``frames``' order."""
    argv, env = python_in_checkout(checkout, _BASELINE_SNIPPET)
    chunks = [frames[i::max(jobs, 1)] for i in range(max(jobs, 1))]
    procs = []
    for chunk in chunks:
        p = subprocess.Popen(argv, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True)
        p.stdin.write(''.join(json.dumps({'gen_seed': f.gen_seed, 'image_path': f.image_path})
                              + '\n' for f in chunk))
        p.stdin.close()
        procs.append(p)
    outs = []
    for p in procs:
        outs.append([json.loads(line) for line in p.stdout])
        if p.wait() != 0:
            raise RuntimeError(f'baseline run in {checkout} failed (exit {p.returncode})')
    records: list[dict | None] = [None] * len(frames)
    for k, (chunk, out) in enumerate(zip(chunks, outs, strict=True)):
        if len(out) != len(chunk):
            raise RuntimeError(f'baseline run in {checkout} returned {len(out)} of '
                               f'{len(chunk)} frames')
        for j, (f, o) in enumerate(zip(chunk, out, strict=True)):
            records[k + j * len(chunks)] = {'set': f.set_name, 'key': f.key, 'split': f.split,
                                            'truth_deg': f.truth_deg, **o}
    return records


def _jsonable(s: dict) -> dict:
    """Return a :func:`score` dict with its range keys as strings."""
    return {**s, 'median_error': {f'{lo:g}-{hi:g}': list(v)
                                  for (lo, hi), v in s['median_error'].items()}}


def _print_reliability(name: str, table) -> None:
    from bendpath_ros.evaluation.slope_sets import format_reliability
    print(f'\nreliability, {name}: ' + format_reliability(table))


def _by_source(records: list[dict]) -> None:
    from bendpath_ros.evaluation.slope_sets import truth_motion
    print('\n| slope_source | frames | motion right |')
    print('|---|---|---|')
    names = sorted({r['source'] for r in records})
    for s in names:
        rows = [r for r in records if r['source'] == s and truth_motion(r['truth_deg'])]
        ok = sum(r['motion'] == truth_motion(r['truth_deg']) for r in rows)
        print(f'| {s} | {len(rows)} | {ok} |')


def run(args) -> int:
    """Run ``bendpath eval-slope``; return 0 on success, 1 on a bad set."""
    from bendpath_ros.core.advisor import AdvisorConfig
    min_conf = (AdvisorConfig().min_confidence if args.min_confidence is None
                else args.min_confidence)
    print('| set | scored | motion right (\\|G\\| > 3) | flat kept flat | answered | '
          'confident false alarms | dangerous | median \\|error\\| 3-6 / 6-9 / >= 9 |')
    print('|---|---|---|---|---|---|---|---|')
    # degraded copies, and generator frames of another size for a baseline, are written to
    # a temporary folder for this run (the baseline reads them)
    with (tempfile.TemporaryDirectory(prefix='bendpath-degrade-')
          if args.degrade or args.baseline else contextlib.nullcontext()) as tmp:
        return _score_sets(args, min_conf, tmp)


def _spec_dir(spec: str) -> str:
    """Return a folder name for a set's degraded copies (one per set)."""
    return ''.join(c if c.isalnum() else '_' for c in spec)


def _score_sets(args, min_conf: float, tmp: str | None) -> int:
    """Score every set (its degraded copies in ``tmp`` with ``--degrade``); 0 or 1."""
    from bendpath_ros.evaluation.slope_sets import (
        evaluate_frames,
        format_score,
        open_slope_set,
        rendered_frames,
        score,
    )
    out = {}
    all_records = []
    for spec in args.sets:
        try:
            frames = open_slope_set(spec)
        except ValueError as exc:
            print(f'bendpath eval-slope: {exc}', file=sys.stderr)
            return 1
        if args.degrade:
            frames = degraded_frames(frames, args.degrade, Path(tmp) / _spec_dir(spec))
        elif args.baseline:             # generator frames of another size reach it as files
            frames = rendered_frames(frames, Path(tmp) / _spec_dir(spec))
        records = evaluate_frames(frames, 'auto', args.jobs, config=args.pipeline_config)
        all_records += records
        s = score(records, min_conf)
        label = (Path(spec).name or spec) + (f'+{args.degrade}' if args.degrade else '')
        print(format_score(label, s))
        entry = {'score': s, 'records': records}
        if args.baseline:
            base = score(_baseline_records(frames, Path(args.baseline), args.jobs), min_conf)
            print(format_score(f'{label}, baseline', base))
            entry['baseline'] = base
        out[spec] = entry
    for spec, entry in out.items():
        _print_reliability(Path(spec).name or spec, entry['score']['reliability'])
        if 'baseline' in entry:
            _print_reliability(f'{Path(spec).name or spec}, baseline',
                               entry['baseline']['reliability'])
    if args.by_source:
        _by_source(all_records)
    if args.json:
        data = {k: {n: v if n == 'records' else _jsonable(v) for n, v in entry.items()}
                for k, entry in out.items()}
        if not write_json(args.json, data, 'eval-slope'):
            return 1
    return 0
