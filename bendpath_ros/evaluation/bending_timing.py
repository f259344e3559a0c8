"""Per-stage time of the bending method at 640x480 on generated scenes (median, p95).

Run ``python -m bendpath_ros.evaluation.bending_timing [--frames N] [--seed S]``.  The
scenes come from :func:`bendpath_ros.core.synthetic.random_spec`; every frame is
understood ``--repeat`` times single-threaded (``cv2.setNumThreads(1)``) and the stage
times of :attr:`SceneUnderstanding.timings_ms` are summarised, with the geometry core
(lines, vanishing points, angle projections) beside the bending stages and the whole call
measured from outside, wall and CPU time of the thread (``time.thread_time``, not
inflated when other processes share the cores).
"""

from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np


def main(argv=None) -> int:
    """Print a table of per-stage milliseconds; optionally write JSON."""
    from bendpath_ros.core.pipeline import understand
    from bendpath_ros.core.synthetic import random_spec, render_scene

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--frames', type=int, default=40)
    p.add_argument('--seed', type=int, default=9000)
    p.add_argument('--repeat', type=int, default=2)
    p.add_argument('--json', metavar='FILE')
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    images = [render_scene(random_spec(args.seed + i, width=640, height=480)).image
              for i in range(args.frames)]
    understand(images[0], 'bending')                      # warm-up (imports, caches)
    stages: dict[str, list[float]] = {}
    total: list[float] = []
    cpu: list[float] = []
    for _ in range(args.repeat):
        for img in images:
            t0, c0 = time.perf_counter(), time.thread_time()
            r = understand(img, 'bending')
            total.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.thread_time() - c0) * 1e3)
            for k, v in r.timings_ms.items():
                stages.setdefault(k, []).append(float(v))
    geometry = ('lines', 'vanishing', 'angle_projections')
    n = len(total)
    stages['geometry core (sum)'] = list(np.sum([stages[k] for k in geometry if k in stages],
                                                axis=0))
    stages['bending stages (sum)'] = list(np.sum([v for k, v in stages.items()
                                                  if k not in geometry and 'sum' not in k],
                                                 axis=0))
    stages['understand() total'] = total
    stages['understand() CPU time'] = cpu
    rows = {k: (float(np.median(v)), float(np.percentile(v, 95))) for k, v in stages.items()}
    print(f'640x480, {args.frames} generated frames x {args.repeat}, single thread, '
          f'n={n}')
    print(f'{"stage":28s} {"median ms":>10s} {"p95 ms":>10s}')
    for k, (med, p95) in rows.items():
        print(f'{k:28s} {med:10.2f} {p95:10.2f}')
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump({k: {'median_ms': m, 'p95_ms': q} for k, (m, q) in rows.items()}, fh,
                      indent=1)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
