"""Per-frame time of ``understand(image, method)`` at 640x480 on one core.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/auto_timing.py DATA_DIR [--method auto]
        [--count 60] [--repeat 3]

DATA_DIR is searched recursively for ``*.jpg`` / ``*.png`` images other than label
masks; every image is decoded once, resized to 640x480 (INTER_AREA), then timed from the
decoded image to the label mask (the whole pipeline, including the internal
downscaling).  Prints the median and p95 milliseconds per frame, the median of every
stage reported in ``timings_ms`` and, for ``auto``, how often the bending method ran.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault('OMP_NUM_THREADS', '1')

import cv2  # noqa: E402
import numpy as np  # noqa: E402

SKIP = ('labels', 'trail_mask', 'mask')


def main() -> int:
    """Run the timing; return the exit status."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('data_dir')
    ap.add_argument('--method', default='auto')
    ap.add_argument('--count', type=int, default=60)
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    from bendpath_ros.core.pipeline import understand

    paths = sorted(p for p in Path(args.data_dir).rglob('*')
                   if p.suffix.lower() in ('.jpg', '.png') and p.stem not in SKIP)
    step = max(1, len(paths) // max(args.count, 1))
    images = [cv2.resize(cv2.imread(str(p)), (640, 480), interpolation=cv2.INTER_AREA)
              for p in paths[::step][:args.count]]
    if not images:
        print(f'no images under {args.data_dir}')
        return 2
    understand(images[0], args.method)  # warm-up (detector construction, imports)
    total, stages, bending_ran = [], {}, 0
    for _ in range(args.repeat):
        for im in images:
            t0 = time.perf_counter()
            r = understand(im, args.method)
            total.append((time.perf_counter() - t0) * 1e3)
            for k, v in r.timings_ms.items():
                stages.setdefault(k, []).append(v)
            bending_ran += r.details.get('bending') is not None if args.method == 'auto' else 0
    print(f'{args.method} at 640x480, {len(images)} images x {args.repeat}, one core: '
          f'median {np.median(total):.1f} ms, p95 {np.percentile(total, 95):.1f} ms, '
          f'max {np.max(total):.1f} ms')
    print('stages (median ms): ' + ', '.join(f'{k} {np.median(v):.2f}'
                                             for k, v in stages.items()))
    if args.method == 'auto':
        print(f'bending ran on {bending_ran} of {len(total)} frames')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
