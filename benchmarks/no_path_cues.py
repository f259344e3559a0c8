r"""A "no path here" rule from the seeded road's separation from the ground beside it.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/no_path_cues.py ../shared/data/ycor-dev \\
        [--held-out] [--threshold T] [--json OUT]

The forest method (defaults) runs on every frame; the cue is the largest of the three
CIE Lab channels' separations of its road from the rest of the ground below the horizon,
``|median(road) - median(rest)| / (std(road) + std(rest))`` at the working size: a rule
"no path when the separation is below T" asks whether the seeded region stands out from
its surroundings, relative to the frame itself, not whether it has a given colour.

On a data set with sequences (ycor-dev; the splits of
:mod:`bendpath_ros.evaluation.mask_robustness`), T is chosen on the development
sequences (the grid 0.20..0.99: most no-trail frames flagged with at most 3 % of the
trail frames flagged), with leave-one-sequence-out cross-validation inside them;
``--held-out`` then applies that T once to the held-out sequences.  On a data set with
a path in every frame (generated scenes, slope-dev) it reports how many frames a given
``--threshold`` flags (each one a false "no path").
"""

from __future__ import annotations

import argparse
import json
import multiprocessing

import cv2
import numpy as np

from bendpath_ros.core.forest import understand_forest
from bendpath_ros.evaluation.mask_robustness import fixed_split, open_frames, sequences_of

GRID = np.round(np.arange(0.20, 1.0, 0.01), 2)
MAX_TRAIL_FLAGGED = 0.03


def separation(image: np.ndarray) -> float:
    """Largest Lab-channel separation of the forest road from the ground beside it."""
    res = understand_forest(image)
    d = res.details
    h, w = d['work_shape']
    road = d['colour_road'] if d['colour_road'] is not None else d['geometric_road']
    below = np.zeros((h, w), bool)
    below[int(np.ceil(d['horizon_y'])):] = True
    rest = below & ~road
    if not road.any() or not rest.any():
        return 0.0
    lab = cv2.cvtColor(cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA),
                       cv2.COLOR_BGR2Lab).astype(np.float32)
    a, b = lab[road], lab[rest]
    gap = np.abs(np.median(a, axis=0) - np.median(b, axis=0))
    return float(np.max(gap / (a.std(axis=0) + b.std(axis=0) + 1e-3)))


def _cue(frame) -> tuple[float, bool]:
    return separation(frame.load_image()), not bool(frame.load_truth().path.any())


def choose(values: np.ndarray, no_trail: np.ndarray) -> float:
    """T of the grid flagging most no-trail frames with <= 3 % of the trail frames."""
    best = (GRID[0], -1, 1.0)
    for t in GRID:
        rate = float(np.mean(values[~no_trail] < t)) if (~no_trail).any() else 0.0
        recall = int(np.sum(values[no_trail] < t))
        if rate <= MAX_TRAIL_FLAGGED and (recall, -rate) > (best[1], -best[2]):
            best = (t, recall, rate)
    return float(best[0])


def _line(name: str, values: np.ndarray, no_trail: np.ndarray, t: float) -> str:
    f = values < t
    return (f'{name}: T = {t:.2f}: no-trail frames flagged {int((f & no_trail).sum())} / '
            f'{int(no_trail.sum())}, trail frames flagged {int((f & ~no_trail).sum())} / '
            f'{int((~no_trail).sum())}')


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('data')
    ap.add_argument('--held-out', action='store_true',
                    help='apply the development T to the held-out sequences (run once)')
    ap.add_argument('--threshold', type=float, help='report this T (no tuning)')
    ap.add_argument('--jobs', type=int, default=2)
    ap.add_argument('--json', help='write the per-frame cues')
    args = ap.parse_args(argv)
    frames = open_frames(args.data)
    with multiprocessing.get_context('fork').Pool(args.jobs) as pool:
        cues = pool.map(_cue, frames, chunksize=4)
    values = np.array([c[0] for c in cues])
    no_trail = np.array([c[1] for c in cues])
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump({'ids': [f.id for f in frames], 'separation': values.tolist(),
                       'no_trail': no_trail.tolist()}, fh)
    if args.threshold is not None:
        print(_line('all frames', values, no_trail, args.threshold))
        return 0
    seq = sequences_of([f.id for f in frames])
    held = fixed_split(seq)
    dev = ~held
    t = choose(values[dev], no_trail[dev])
    print(_line('development sequences', values[dev], no_trail[dev], t))
    flagged = np.zeros(len(frames), bool)
    for s in sorted(set(seq[dev].tolist())):
        test = dev & (seq == s)
        train = dev & (seq != s)
        flagged[test] = values[test] < choose(values[train], no_trail[train])
    print(f'leave-one-sequence-out in the development sequences: no-trail frames flagged '
          f'{int((flagged & dev & no_trail).sum())} / {int((dev & no_trail).sum())}, trail '
          f'frames flagged {int((flagged & dev & ~no_trail).sum())} / '
          f'{int((dev & ~no_trail).sum())}')
    if args.held_out:
        print(_line('held-out sequences', values[held], no_trail[held], t))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
