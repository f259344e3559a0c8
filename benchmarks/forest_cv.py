"""Two-fold cross-validation of the tuned forest colour parameters.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/forest_cv.py DATA_DIR

The frames (in id order) are split into two contiguous halves, so neighbouring frames of
one drive do not land in both folds.  For every combination of the three parameters that
were tuned on the development data (``ColourConfig.max_green_excess``, ``min_sigma`` and
``open_px``), the forest method is scored on each half; the combination best on one half
is then reported on the other (held-out) half, and vice versa.  Images are decoded once
and downscaled to the working width (256 px) to keep the grid fast, and scored at that
size (path = truth labels 1 and 3, label 0 ignored), so the absolute numbers differ
slightly from ``bendpath eval``.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import itertools
import os

os.environ.setdefault('OMP_NUM_THREADS', '1')

import cv2  # noqa: E402
import numpy as np  # noqa: E402

GRID = {'max_green_excess': (0.02, 0.03, 0.04), 'min_sigma': (0.045, 0.08, 0.11),
        'open_px': (3, 7)}


def main() -> int:
    """Run the cross-validation; return the exit status."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('data_dir')
    args = ap.parse_args()
    cv2.setNumThreads(1)
    from bendpath_ros.core.forest import ForestConfig, understand_forest
    from bendpath_ros.evaluation.datasets import open_dataset
    from bendpath_ros.evaluation.metrics import confusion

    base = ForestConfig()
    ds = open_dataset(args.data_dir)
    images, truths, ignores = [], [], []
    for f in ds.frames:
        im = f.load_image()
        t = f.load_truth()
        w = base.work_width
        h = int(round(im.shape[0] * w / im.shape[1]))
        images.append(cv2.resize(im, (w, h), interpolation=cv2.INTER_AREA))
        size = (w, h)
        truths.append(cv2.resize(t.path.astype(np.uint8), size,
                                 interpolation=cv2.INTER_NEAREST) > 0)
        ign = t.ignore if t.ignore is not None else np.zeros(t.shape, bool)
        ignores.append(cv2.resize(ign.astype(np.uint8), size,
                                  interpolation=cv2.INTER_NEAREST) > 0)
    n = len(images)
    folds = (np.arange(0, n // 2), np.arange(n // 2, n))

    def iou(cfg, idx) -> float:
        tp = fp = fn = 0
        for i in idx:
            c = confusion(understand_forest(images[i], cfg).mask == 1, truths[i], ignores[i])
            tp, fp, fn = tp + c.tp, fp + c.fp, fn + c.fn
        return tp / max(tp + fp + fn, 1)

    scores = {}
    keys = list(GRID)
    for values in itertools.product(*GRID.values()):
        params = dict(zip(keys, values, strict=True))
        cfg = dc.replace(base, colour=dc.replace(base.colour, **params))
        scores[values] = [iou(cfg, f) for f in folds]
        print(f'{params}: fold IoU {scores[values][0]:.3f} / {scores[values][1]:.3f}',
              flush=True)
    defaults = tuple(getattr(base.colour, k) for k in keys)
    for k in (0, 1):
        best = max(scores, key=lambda v: scores[v][k])
        print(f'tuned on half {k + 1}: {dict(zip(keys, best, strict=True))}, '
              f'IoU {scores[best][k]:.3f} there, {scores[best][1 - k]:.3f} on held-out half '
              f'{2 - k}')
    if defaults in scores:
        print(f'defaults {dict(zip(keys, defaults, strict=True))}: '
              f'{scores[defaults][0]:.3f} / {scores[defaults][1]:.3f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
