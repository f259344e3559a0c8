"""Per-frame time of ``understand(image, method)`` at 640x480 on one core.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/auto_timing.py DATA_DIR [--method auto]
        [--count 60] [--repeat 3] [--bending-gate 0.3 ...]

DATA_DIR is searched recursively for ``*.jpg`` / ``*.png`` images other than label
masks; every image is decoded once, resized to 640x480 (INTER_AREA), then timed from the
decoded image to the label mask (the whole pipeline, including the internal
downscaling).  Prints the median and p95 milliseconds per frame, the median of every
stage reported in ``timings_ms`` and on how many frames a slope came out.
With ``--bending-gate G1 G2 ...`` ``auto`` is timed once per value of
``FusionConfig.bending_gate`` (1 = the default, bending on every frame for the slope; 0.3 =
the mask-only mode), interleaved image by image so all of them see the same machine load.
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
    ap.add_argument('--bending-gate', type=float, nargs='+', default=None, metavar='G',
                    help='auto only: time each of these FusionConfig.bending_gate values')
    args = ap.parse_args()
    cv2.setNumThreads(1)
    from dataclasses import replace

    from bendpath_ros.core.fusion import FusionConfig
    from bendpath_ros.core.pipeline import PipelineConfig, understand

    paths = sorted(p for p in Path(args.data_dir).rglob('*')
                   if p.suffix.lower() in ('.jpg', '.png') and p.stem not in SKIP)
    step = max(1, len(paths) // max(args.count, 1))
    images = [cv2.resize(cv2.imread(str(p)), (640, 480), interpolation=cv2.INTER_AREA)
              for p in paths[::step][:args.count]]
    if not images:
        print(f'no images under {args.data_dir}')
        return 2
    gates = args.bending_gate if args.method == 'auto' and args.bending_gate else [None]
    configs = {g: None if g is None else replace(PipelineConfig(),
                                                  fusion=FusionConfig(bending_gate=g))
               for g in gates}
    for config in configs.values():
        understand(images[0], args.method, config)  # warm-up (detector set-up, imports)
    total = {g: [] for g in gates}
    stages = {g: {} for g in gates}
    slopes = dict.fromkeys(gates, 0)
    for _ in range(args.repeat):
        for im in images:
            for g, config in configs.items():
                t0 = time.perf_counter()
                r = understand(im, args.method, config)
                total[g].append((time.perf_counter() - t0) * 1e3)
                for k, v in r.timings_ms.items():
                    stages[g].setdefault(k, []).append(v)
                slopes[g] += r.slope_rad is not None
    for g in gates:
        label = args.method if g is None else f'{args.method} (bending_gate {g:g})'
        t = total[g]
        print(f'{label} at 640x480, {len(images)} images x {args.repeat}, one core: '
              f'median {np.median(t):.1f} ms, p95 {np.percentile(t, 95):.1f} ms, '
              f'max {np.max(t):.1f} ms; a slope on {slopes[g]} of {len(t)} frames')
        print('  stages (median ms): ' + ', '.join(f'{k} {np.median(v):.2f}'
                                                 for k, v in stages[g].items()))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
