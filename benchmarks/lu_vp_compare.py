#!/usr/bin/env python3
"""Compare our uncalibrated vanishing points with Xiaohu Lu's 2-line method on yud-dev.

Lu et al., "2-Line Exhaustive Searching for Real-Time Vanishing Point Estimation in
Manhattan World", WACV 2017, in the Python port ``lu-vp-detect`` (PyPI).  It needs
OpenCV 4 (it indexes the ``(N, 1, 4)`` LSD output of 4.x), so it runs in a venv of its
own under /tmp, created on first use with ``lu-vp-detect`` (installed ``--no-deps``, its
``opencv-contrib-python`` requirement would pull OpenCV 5), ``numpy`` and
``opencv-python-headless<5`` from PyPI.  Nothing of it is copied into this repository.

Both methods see the same decoded images in the same run, interleaved image by image
(a persistent worker process for Lu, which waits while ours runs), single-threaded
(OMP_NUM_THREADS=1, cv2.setNumThreads(1)); time is the call from decoded image to
vanishing points, LSD included, median per image.  Lu is run with its default focal
length (1500 px), with the common guess 1.2 x max(W, H), with the true focal length
(principal point at the image centre, its default) and with the true focal length and
principal point.  Scoring is the
data README's convention (bendpath_ros.evaluation.vp_accuracy), the three Manhattan points
of each method.

Usage::

    .venv/bin/python benchmarks/lu_vp_compare.py [/work/shared/data/yud-dev] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from bendpath_ros.core.lines import detect_segments  # noqa: E402
from bendpath_ros.core.vanishing import estimate_vanishing_points  # noqa: E402
from bendpath_ros.evaluation.vp_accuracy import (  # noqa: E402
    load_yud,
    score_errors,
    vp_errors_deg,
)

VENV = Path('/tmp/bendpath_lu_vp_venv')

WORKER = r"""
import json, os, sys, time
import cv2, numpy as np
from lu_vp_detect import VPDetection
cv2.setNumThreads(1)
for line in sys.stdin:
    job = json.loads(line)
    img = cv2.imread(job['path'], cv2.IMREAD_COLOR)
    out = {}
    for name, f, pp in job['configs']:
        vpd = VPDetection(length_thresh=30, principal_point=pp, focal_length=f, seed=0)
        c0, t0 = time.thread_time(), time.perf_counter()
        vpd.find_vps(img)
        ms = 1000.0 * (time.perf_counter() - t0)
        cpu = 1000.0 * (time.thread_time() - c0)
        d = np.asarray(vpd.vps, float)            # unit 3D directions, their camera frame
        c = vpd.principal_point
        hom = np.stack([f * d[:, 0] + c[0] * d[:, 2], f * d[:, 1] + c[1] * d[:, 2],
                        d[:, 2]], 1)
        out[name] = {'vps': hom.tolist(), 'ms': ms, 'cpu': cpu}
    sys.stdout.write(json.dumps(out) + '\n')
    sys.stdout.flush()
"""


def ensure_venv() -> Path:
    """Create the comparison venv once; return its python."""
    py = VENV / 'bin' / 'python'
    ok = py.exists() and subprocess.run(
        [str(py), '-c', 'import lu_vp_detect, cv2; assert cv2.__version__[0] == "4"'],
        capture_output=True).returncode == 0
    if not ok:
        subprocess.run([sys.executable, '-m', 'venv', '--clear', str(VENV)], check=True)
        pip = [str(py), '-m', 'pip', 'install', '-q']
        subprocess.run(pip + ['numpy', 'opencv-python-headless<5'], check=True)
        subprocess.run(pip + ['--no-deps', 'lu-vp-detect'], check=True)
    return py


def main(argv=None) -> int:
    """Run the comparison; print a markdown table."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('data', nargs='?', default='/work/shared/data/yud-dev')
    ap.add_argument('--json', help='write the figures as JSON')
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    frames = load_yud(args.data)
    py = ensure_venv()
    worker_path = Path('/tmp/bendpath_lu_worker.py')
    worker_path.write_text(WORKER)
    env = dict(os.environ, OMP_NUM_THREADS='1', OPENBLAS_NUM_THREADS='1')
    proc = subprocess.Popen([str(py), str(worker_path)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)
    methods = ['ours (uncalibrated)', 'lu default f=1500', 'lu f=1.2*max(W,H)',
               'lu true f', 'lu true f + pp']
    errs = {m: [] for m in methods}
    verts = {m: [] for m in methods}
    times = {m: [] for m in methods}
    cpus = {m: [] for m in methods}
    try:
        for fr in frames:
            img = cv2.imread(str(fr.image_path), cv2.IMREAD_COLOR)
            h, w = img.shape[:2]
            configs = [['lu default f=1500', 1500.0, None],
                       ['lu f=1.2*max(W,H)', 1.2 * max(w, h), None],
                       ['lu true f', fr.focal, None],
                       ['lu true f + pp', fr.focal, list(fr.principal_point)]]
            c0, t0 = time.thread_time(), time.perf_counter()
            seg = detect_segments(img)
            vp = estimate_vanishing_points(seg, img.shape)
            ours_ms = 1000.0 * (time.perf_counter() - t0)
            ours_cpu = 1000.0 * (time.thread_time() - c0)
            # then Lu, strictly after ours (never concurrently, 2 cores are shared)
            proc.stdin.write(json.dumps({'path': str(fr.image_path), 'configs': configs})
                             + '\n')
            proc.stdin.flush()
            lu = json.loads(proc.stdout.readline())
            preds = {'ours (uncalibrated)': (vp.vps[:3], ours_ms, ours_cpu)}
            preds.update({k: (np.asarray(v['vps']), v['ms'], v['cpu']) for k, v in lu.items()})
            for m, (p, ms, cpu) in preds.items():
                e = vp_errors_deg(p, fr)
                errs[m].append(e)
                verts[m].append(e[fr.vertical])
                times[m].append(ms)
                cpus[m].append(cpu)
    finally:
        proc.stdin.close()
        proc.wait(timeout=30)
    print(f'yud-dev: {len(frames)} images, {args.data}; OpenCV {cv2.__version__} (ours), '
          f'1 thread; lu-vp-detect in {VENV}; interleaved per image\n')
    print('| method | AA@3 | AA@5 | AA@10 | median deg | VP3 AA@3 | VP3 AA@5 | VP3 AA@10 | '
          'VP3 median | ms/image | CPU ms/image |')
    print('|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    report = {}
    for m in methods:
        s = score_errors(np.concatenate(errs[m]), np.array(verts[m]),
                         float(np.median(times[m])))
        report[m] = s.as_dict()
        report[m]['cpu_ms_per_image'] = float(np.median(cpus[m]))
        print(f'| {m} | {s.aa3:.3f} | {s.aa5:.3f} | {s.aa10:.3f} | {s.median:.2f} | '
              f'{s.vp3_aa3:.3f} | {s.vp3_aa5:.3f} | {s.vp3_aa10:.3f} | {s.vp3_median:.2f} | '
              f'{s.ms_per_image:.1f} | {report[m]["cpu_ms_per_image"]:.1f} |')
    lu_ms = report['lu true f']['ms_per_image']
    ours_ms = report['ours (uncalibrated)']['ms_per_image']
    lu_cpu = report['lu true f']['cpu_ms_per_image']
    ours_cpu = report['ours (uncalibrated)']['cpu_ms_per_image']
    print(f'\nspeed-up vs lu (true f): {lu_ms / ours_ms:.1f}x wall, '
          f'{lu_cpu / ours_cpu:.1f}x CPU; load average {os.getloadavg()[0]:.1f}')
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
