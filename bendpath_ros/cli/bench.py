"""``bendpath bench``: per-stage timing of the geometry core (and the pipeline if present).

Single-threaded by design (``OMP_NUM_THREADS=1`` and friends are set before numpy is
imported, and ``cv2.setNumThreads(1)``), so that the figures describe one core.  Stages:
``lines`` (:func:`~bendpath_ros.core.lines.detect_segments`), ``vanishing``
(:func:`~bendpath_ros.core.vanishing.estimate_vanishing_points`), ``angle_projections``
(:func:`~bendpath_ros.core.angle_projections.find_angle_projections`) and their sum
``geometry``.  When :mod:`bendpath_ros.core.pipeline` exists, ``understand`` is timed too
and its ``SceneUnderstanding.timings_ms`` are reported per stage (``pipeline.*`` rows).

``--stream`` times the frames of one sequence in order through a
:class:`~bendpath_ros.core.session.PerceptionSession` (as ``perceive`` and ``bag process``
run them), so that whatever a session carries from frame to frame counts.  ``--baseline
DIR`` runs the same frames through another checkout of the package (e.g. the previous
release) in the same run, alternating passes with this one, and prints its figures beside
this release's.  Both releases run in worker processes of the same kind (one thread, the
frames read from one shared array), so their figures are comparable.
"""

from __future__ import annotations

import os

for _var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

import argparse  # noqa: E402
import importlib  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from bendpath_ros.cli._checkout import python_in_checkout  # noqa: E402
from bendpath_ros.cli._json import write_json  # noqa: E402
from bendpath_ros.core.angle_projections import (  # noqa: E402
    AngleProjectionConfig,
    find_angle_projections,
)
from bendpath_ros.core.lines import LineConfig, detect_segments  # noqa: E402
from bendpath_ros.core.vanishing import VanishingConfig, estimate_vanishing_points  # noqa: E402

DESCRIPTION = """\
Time the geometry stages (line segments, vanishing points, angle projections) per frame,
single-threaded: median and p95 milliseconds, segments and corner pairs per frame, at the
input size and at 640x480.  Default input: generated Manhattan scenes; --images DIR for
real ones.  --scaling adds the growth with image size (320x240 to 1920x1080) and with the
number of segments (100 to 5000).  If bendpath_ros.core.pipeline exists, understand() is
timed as well (disable with --geometry-only).  Wall time is what a camera loop sees;
CPU time of the thread (time.thread_time) is reported beside it because it is much less
inflated when other processes share the cores; the --scaling tables use CPU time.  The
"best-of-repeat" column is the median over frames of each frame's fastest repeat (wall),
the usual estimate of the uncontended cost.

--stream: the frames of one sequence in order (the --images folder's frames sorted by
name, or ycor-style <id>/rgb.jpg folders sorted by id; default a generated drive of
--count frames), resized to 640x480, through a PerceptionSession (method auto) with
stamps at --fps, as the perceive node runs them: median and p95 per stage (wall ms,
SceneUnderstanding.timings_ms) and of the whole frame (CPU and wall ms).
--baseline DIR adds the same figures of another checkout (e.g. the previous release:
git worktree add /tmp/prev <ref>) measured in the same run, passes alternating, in
the cold per-image mode (the 640x480 set, method auto) and in --stream.
"""

SCALING_SIZES = ((320, 240), (640, 480), (1024, 576), (1280, 720), (1920, 1080))
SCALING_SEGMENTS = (100, 300, 1000, 3000, 5000)


def register(subparsers, name: str = 'bench', summary: str = '') -> None:
    """Add the ``bench`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(name, help=summary, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--images', metavar='DIR',
                   help='folder of real images, or of <id>/rgb.jpg folders (default: '
                        'generated)')
    p.add_argument('--count', type=int, default=24,
                   help='generated images / at most this many real ones (default %(default)s)')
    p.add_argument('--repeat', type=int, default=3,
                   help='passes over the image set (default %(default)s)')
    p.add_argument('--scaling', action='store_true',
                   help='also time image sizes 320x240..1920x1080 and 100..5000 segments')
    p.add_argument('--geometry-only', action='store_true',
                   help='do not time bendpath_ros.core.pipeline.understand')
    p.add_argument('--stream', action='store_true',
                   help='time the frames of one sequence in order through a '
                        'PerceptionSession (method auto) instead of the cold per-image mode')
    p.add_argument('--fps', type=float, default=30.0,
                   help='frame rate of the --stream stamps (default %(default)s)')
    p.add_argument('--baseline', metavar='DIR',
                   help='a checkout of another release, timed on the same frames in the '
                        'same run (cold: the 640x480 set, method auto; and --stream)')
    p.add_argument('--json', metavar='FILE', help='also write the figures as JSON')
    p.set_defaults(func=run)


# --------------------------------------------------------------------------- inputs

def generated_images(count: int, width: int = 640, height: int = 480) -> list[np.ndarray]:
    """Synthetic Manhattan scenes (corridor, boxes, plane; varied camera), seeded."""
    from bendpath_ros.evaluation.vp_scenes import render_scene, rotation

    kinds = ('corridor', 'boxes', 'plane')
    rng = np.random.default_rng(0)
    out = []
    for i in range(count):
        rot = rotation(rng.uniform(-25, 25), rng.uniform(-8, 8), rng.uniform(-4, 4))
        f = rng.uniform(0.7, 1.3) * max(width, height)
        out.append(render_scene(kinds[i % 3], width, height, f, rot, seed=i).image)
    return out


def real_images(folder: str, count: int) -> list[np.ndarray]:
    """Up to ``count`` images of ``folder`` (sorted), or of its ``<id>/rgb.jpg`` (ycor-dev).

    Raises ValueError if there are none.
    """
    from bendpath_ros.cli.vp import list_images, read_image

    paths = (list_images([folder]) or sorted(Path(folder).glob('*/rgb.jpg')))[:count]
    if not paths:
        raise ValueError(f'{folder}: no images')
    return [read_image(p) for p in paths]


# --------------------------------------------------------------------------- timing

def _stats(values: Sequence[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return {'median': float('nan'), 'p95': float('nan')}
    return {'median': float(np.median(v)), 'p95': float(np.percentile(v, 95))}


def time_geometry(images: Sequence[np.ndarray], repeat: int,
                  line_cfg: LineConfig | None = None, vp_cfg: VanishingConfig | None = None,
                  ap_cfg: AngleProjectionConfig | None = None) -> dict:
    """Per-stage milliseconds (median, p95) and per-frame counts over ``images``."""
    names = ('lines', 'vanishing', 'angle_projections', 'geometry')
    ms: dict[str, list[float]] = {k: [] for k in names}
    cpu: dict[str, list[float]] = {k: [] for k in names}
    n_seg, n_pairs, n_manh = [], [], []
    clock = time.perf_counter
    tclock = time.thread_time
    for _ in range(max(1, repeat)):
        for img in images:
            c0, t0 = tclock(), clock()
            seg = detect_segments(img, line_cfg)
            c1, t1 = tclock(), clock()
            vp = estimate_vanishing_points(seg, img.shape, vp_cfg)
            c2, t2 = tclock(), clock()
            ap = find_angle_projections(seg, vp, ap_cfg)
            c3, t3 = tclock(), clock()
            for k, (a, b, ca, cb) in zip(names, ((t0, t1, c0, c1), (t1, t2, c1, c2),
                                                 (t2, t3, c2, c3), (t0, t3, c0, c3)),
                                         strict=True):
                ms[k].append(1e3 * (b - a))
                cpu[k].append(1e3 * (cb - ca))
            n_seg.append(len(seg))
            n_pairs.append(len(ap))
            n_manh.append(int(np.sum(ap.manhattan)))
    reps = max(1, repeat)

    def best(v):  # per-frame minimum over the repeats, median over frames (timeit style)
        return float(np.median(np.asarray(v).reshape(reps, -1).min(axis=0)))

    return {'stages_ms': {k: _stats(v) for k, v in ms.items()},
            'stages_cpu_ms': {k: _stats(v) for k, v in cpu.items()},
            'stages_best_ms': {k: best(v) for k, v in ms.items()},
            'segments_per_frame': float(np.median(n_seg)),
            'corner_pairs_per_frame': float(np.median(n_pairs)),
            'manhattan_pairs_per_frame': float(np.median(n_manh)),
            'frames': len(images), 'repeat': max(1, repeat),
            'size': [int(images[0].shape[1]), int(images[0].shape[0])] if images else None}


def pipeline_understand() -> Callable | None:
    """``bendpath_ros.core.pipeline.understand`` if that module exists, else None."""
    if importlib.util.find_spec('bendpath_ros.core.pipeline') is None:
        return None
    module = importlib.import_module('bendpath_ros.core.pipeline')
    return getattr(module, 'understand', None)


def time_pipeline(understand: Callable, images: Sequence[np.ndarray], repeat: int) -> dict:
    """Wall time of ``understand(image)`` and its per-stage ``timings_ms``."""
    total: list[float] = []
    stages: dict[str, list[float]] = {}
    for _ in range(max(1, repeat)):
        for img in images:
            t0 = time.perf_counter()
            result = understand(img)
            total.append(1e3 * (time.perf_counter() - t0))
            for k, v in dict(getattr(result, 'timings_ms', {}) or {}).items():
                stages.setdefault(str(k), []).append(float(v))
    out = {f'pipeline.{k}': _stats(v) for k, v in stages.items()}
    out['pipeline.total'] = _stats(total)
    return out


def _manhattan_segments(n: int, width: int, height: int, seed: int = 0) -> np.ndarray:
    """``n`` segments: 70% towards three Manhattan vanishing points, 30% random."""
    rng = np.random.default_rng(seed)
    vps = np.array([[width * 0.55, height * 0.45], [-3 * width, height * 0.5],
                    [width * 0.5, 8 * height]])
    m = int(0.7 * n)
    p0 = rng.uniform([0, 0], [width, height], (m, 2))
    target = vps[rng.integers(0, 3, m)]
    d = target - p0
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ln = rng.uniform(10, 80, (m, 1))
    man = np.c_[p0, p0 + ln * d] + rng.normal(0, 0.3, (m, 4))
    r0 = rng.uniform([0, 0], [width, height], (n - m, 2))
    ang = rng.uniform(0, np.pi, n - m)
    rnd = np.c_[r0, r0 + rng.uniform(10, 80, (n - m, 1)) * np.c_[np.cos(ang), np.sin(ang)]]
    seg = np.concatenate([man, rnd])
    return seg[rng.permutation(n)]


def time_segment_scaling(repeat: int) -> list[dict]:
    """Vanishing points and angle projections vs the number of segments (640x480), CPU ms.

    Reported twice: with the default caps (time must saturate) and with the caps lifted
    (time must grow linearly, never quadratically).
    """
    rows = []
    uncapped = VanishingConfig(max_segments=5000)
    ap_uncapped = AngleProjectionConfig(max_segments=100000, max_candidates=10000000,
                                        max_pairs=100000)
    for n in SCALING_SEGMENTS:
        seg = _manhattan_segments(n, 640, 480, seed=n)
        row = {'segments': n}
        for label, cfg in (('vanishing', None), ('vanishing_uncapped', uncapped)):
            times = []
            for _ in range(max(3, repeat)):
                t0 = time.thread_time()
                vp = estimate_vanishing_points(seg, (480, 640), cfg)
                times.append(1e3 * (time.thread_time() - t0))
            row[label] = _stats(times)
        for label, cfg in (('angle_projections', None),
                           ('angle_projections_uncapped', ap_uncapped)):
            times, pairs = [], 0
            for _ in range(max(3, repeat)):
                t0 = time.thread_time()
                ap = find_angle_projections(seg, vp, cfg)
                times.append(1e3 * (time.thread_time() - t0))
                pairs = len(ap)
            row[label] = _stats(times)
            row['corner_pairs' if cfg is None else 'corner_pairs_uncapped'] = pairs
        rows.append(row)
    return rows


def time_size_scaling(repeat: int, count: int) -> list[dict]:
    """Geometry stages vs image size, same generated scenes rendered at each size."""
    rows = []
    for w, h in SCALING_SIZES:
        imgs = generated_images(count, w, h)
        res = time_geometry(imgs, repeat)
        rows.append({'size': [w, h], **res})
        # the full-resolution line detector, to show the cost the working resolution saves
        full = LineConfig(max_side=max(w, h), lsd_scale=0.8, lsd_quant=2.0)
        times = []
        for img in imgs[:max(1, count // 2)]:
            t0 = time.thread_time()
            detect_segments(img, full)
            times.append(1e3 * (time.thread_time() - t0))
        rows[-1]['lines_full_resolution_ms'] = _stats(times)
    return rows


# --------------------------------------------------------------------------- releases

# Runs in a worker process with one checkout first on sys.path; uses only API that every
# release has (understand, PerceptionSession.process, timings_ms).  argv: frames.npy,
# 'cold' | 'stream', fps.  Prints one JSON list: per frame CPU ms, wall ms, stage ms.
_WORKER = r"""
import json, sys, time
import cv2
import numpy as np
cv2.setNumThreads(1)
from bendpath_ros.core.pipeline import understand
from bendpath_ros.core.session import PerceptionSession, SessionConfig
frames = np.load(sys.argv[1], mmap_mode="r")
stream, fps = sys.argv[2] == "stream", float(sys.argv[3])
understand(np.ascontiguousarray(frames[0]), "auto")            # imports, caches
session = PerceptionSession(config=SessionConfig(method="auto"))
out = []
for i in range(frames.shape[0]):
    img = np.ascontiguousarray(frames[i])
    c0, t0 = time.thread_time(), time.perf_counter()
    scene = session.process(img, i / fps).scene if stream else understand(img, "auto")
    cpu, wall = 1e3 * (time.thread_time() - c0), 1e3 * (time.perf_counter() - t0)
    out.append({"cpu_ms": cpu, "wall_ms": wall,
                "stages": {str(k): float(v) for k, v in (scene.timings_ms or {}).items()}})
print(json.dumps(out))
"""


def _package_root() -> Path:
    """Return the folder that holds this process's ``bendpath_ros`` package."""
    import bendpath_ros
    return Path(bendpath_ros.__file__).resolve().parent.parent


def _worker_pass(root: Path, frames_file: Path, mode: str, fps: float) -> list[dict]:
    """One pass over the frames in a worker process with ``root`` first on sys.path."""
    argv, env = python_in_checkout(root, _WORKER, str(frames_file), mode, str(fps))
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f'worker in {root} failed (exit {proc.returncode}): '
                           f'{proc.stderr.strip().splitlines()[-1:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compare_releases(frames: Sequence[np.ndarray], mode: str, repeat: int,
                     baseline: str | Path | None, fps: float = 30.0) -> dict:
    """Per-stage and whole-frame figures of this release (and of ``baseline``), same run.

    ``mode`` is ``'cold'`` (each frame on its own, ``understand(image, 'auto')``) or
    ``'stream'`` (the frames in order through one ``PerceptionSession``).  The passes of
    the two releases alternate (this, baseline, this, ...), so a change of the machine's
    load touches both.  Returns ``{'this': stats, 'baseline': stats or None}``, stats as
    :func:`_release_stats`.
    """
    roots = {'this': _package_root()}
    if baseline:
        roots['baseline'] = Path(baseline).resolve()
        if not (roots['baseline'] / 'bendpath_ros').is_dir():
            raise ValueError(f'{baseline}: no bendpath_ros package there')
    runs: dict[str, list[dict]] = {k: [] for k in roots}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'frames.npy'
        np.save(path, np.stack([np.asarray(f, np.uint8) for f in frames]))
        for _ in range(max(1, repeat)):
            for name, root in roots.items():
                runs[name].extend(_worker_pass(root, path, mode, fps))
    n = len(frames)
    return {'this': _release_stats(runs['this'], n),
            'baseline': _release_stats(runs['baseline'], n) if 'baseline' in runs else None,
            'mode': mode, 'frames': len(frames), 'repeat': max(1, repeat),
            'baseline_dir': str(roots.get('baseline', ''))}


def _release_stats(records: list[dict], n_frames: int) -> dict:
    """Median / p95 of CPU and wall ms per frame and of each stage's wall ms.

    ``records`` are the passes one after the other (``n_frames`` each); ``best_cpu_ms`` is
    the median / p95 over the frames of each frame's smallest CPU time over the passes,
    the figure least touched by other processes' load (a frame's own cost is the same in
    every pass; in a stream, the same frame at the same place of the sequence).
    """
    stages: dict[str, list[float]] = {}
    for r in records:
        for k, v in r['stages'].items():
            stages.setdefault(k, []).append(v)
    cpu = np.array([r['cpu_ms'] for r in records], np.float64)
    best = cpu.reshape(-1, n_frames).min(axis=0) if n_frames else cpu
    return {'total_cpu_ms': _stats(cpu),
            'best_cpu_ms': _stats(best),
            'total_wall_ms': _stats([r['wall_ms'] for r in records]),
            'stages_ms': {k: _stats(v) for k, v in stages.items()}}


def sequence_frames(folder: str | None, count: int, seed: int = 0,
                    size: tuple[int, int] = (640, 480)) -> list[np.ndarray]:
    """Frames of one sequence in order, resized to ``size``.

    ``folder``: its images sorted by name, or (ycor-dev layout) its ``<id>/rgb.jpg``
    sorted by id; the first ``count``.  None: a generated drive of ``count`` frames
    (:func:`~bendpath_ros.core.synthetic.generate_sequence`, seed ``seed``).
    """
    if folder is None:
        from bendpath_ros.core.synthetic import generate_sequence
        imgs = [s.image for s in generate_sequence(max(1, count), seed)]
    else:
        imgs = real_images(folder, count)
    return [im if im.shape[1::-1] == size else
            cv2.resize(im, size, interpolation=cv2.INTER_AREA) for im in imgs]


def _fmt_releases(title: str, res: dict) -> str:
    """Table of :func:`compare_releases`: this release, and the baseline beside it."""
    this, base = res['this'], res['baseline']
    head = '| stage | median ms | p95 ms |'
    rule = '|---|---:|---:|'
    if base is not None:
        head += ' baseline median ms | baseline p95 ms |'
        rule += '---:|---:|'
    lines = [f'### {title}  ({res["frames"]} frames x {res["repeat"]}, 640x480, method '
             f'auto, load average {os.getloadavg()[0]:.1f})', '']
    if base is not None:
        lines += [f'baseline: {res["baseline_dir"]} (same frames, passes alternating)', '']
    lines += [head, rule]
    names = list(this['stages_ms'])
    if base is not None:
        names += [k for k in base['stages_ms'] if k not in this['stages_ms']]
    rows = [(f'stage {k} (wall)', this['stages_ms'].get(k),
             None if base is None else base['stages_ms'].get(k)) for k in names]
    rows += [('total (CPU)', this['total_cpu_ms'], base and base['total_cpu_ms']),
             ('total (CPU, best of the passes per frame)', this['best_cpu_ms'],
              base and base['best_cpu_ms']),
             ('total (wall)', this['total_wall_ms'], base and base['total_wall_ms'])]

    def cell(v):
        return ' | ' if v is None else f' {v["median"]:.2f} | {v["p95"]:.2f} |'
    for label, a, b in rows:
        line = f'| {label} |' + cell(a)
        if base is not None:
            line += cell(b)
        lines.append(line)
    return '\n'.join(lines)


# --------------------------------------------------------------------------- output

def _fmt_table(title: str, res: dict) -> str:
    lines = [f'### {title}  ({res["frames"]} frames x {res["repeat"]}, '
             f'{res["size"][0]}x{res["size"][1]}, load average {os.getloadavg()[0]:.1f})', '',
             '| stage | median ms | p95 ms | median CPU ms | p95 CPU ms | best-of-repeat ms |',
             '|---|---:|---:|---:|---:|---:|']
    for k, v in res['stages_ms'].items():
        c = res['stages_cpu_ms'][k]
        lines.append(f'| {k} | {v["median"]:.2f} | {v["p95"]:.2f} | {c["median"]:.2f} | '
                     f'{c["p95"]:.2f} | {res["stages_best_ms"][k]:.2f} |')
    for k, v in res.get('pipeline', {}).items():
        lines.append(f'| {k} | {v["median"]:.2f} | {v["p95"]:.2f} | | | |')
    lines.append('')
    lines.append(f'segments/frame {res["segments_per_frame"]:.0f}, corner pairs/frame '
                 f'{res["corner_pairs_per_frame"]:.0f} (Manhattan '
                 f'{res["manhattan_pairs_per_frame"]:.0f})')
    return '\n'.join(lines)


def run(args) -> int:
    """Run ``bendpath bench``; return 0 on success."""
    cv2.setNumThreads(1)
    threads_note = {k: os.environ.get(k) for k in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS')}
    if args.stream:
        return _run_stream(args, threads_note)
    try:
        images = (real_images(args.images, args.count) if args.images
                  else generated_images(args.count))
    except ValueError as exc:
        print(f'bendpath bench: {exc}', file=sys.stderr)
        return 2
    understand = None if args.geometry_only else pipeline_understand()
    report: dict = {'threads': threads_note, 'cv2_threads': cv2.getNumThreads(),
                    'opencv': cv2.__version__,
                    'source': args.images or 'generated Manhattan scenes'}
    std = [cv2.resize(im, (640, 480), interpolation=cv2.INTER_AREA) for im in images]
    sets = [('input size', images), ('640x480', std)]
    out_text = [f'# bendpath bench ({report["source"]}; OpenCV {cv2.__version__}; '
                f'1 thread)']
    for label, imgs in sets:
        res = time_geometry(imgs, args.repeat)
        if understand is not None:
            try:
                res['pipeline'] = time_pipeline(understand, imgs, args.repeat)
            except Exception as exc:  # a stage under construction must not hide the rest
                res['pipeline_error'] = f'{type(exc).__name__}: {exc}'
        report[label] = res
        out_text.append(_fmt_table(label, res))
        if 'pipeline_error' in res:
            out_text.append(f'pipeline not timed: {res["pipeline_error"]}')
    if args.baseline and understand is not None:
        try:
            cmp = compare_releases(std, 'cold', args.repeat, args.baseline)
        except (ValueError, RuntimeError) as exc:
            print(f'bendpath bench: {exc}', file=sys.stderr)
            return 2
        report['releases_cold'] = cmp
        out_text.append(_fmt_releases('cold per image, this release and the baseline', cmp))
    if args.scaling:
        sizes = time_size_scaling(args.repeat, max(3, min(args.count, 9)))
        report['size_scaling'] = sizes
        rows = ['### growth with image size (generated scenes, median CPU ms)', '',
                '| size | lines | vanishing | angle proj. | geometry | LSD full-res '
                '| segments |', '|---|---:|---:|---:|---:|---:|---:|']
        for r in sizes:
            s = r['stages_cpu_ms']
            rows.append(
                f'| {r["size"][0]}x{r["size"][1]} | {s["lines"]["median"]:.2f} | '
                f'{s["vanishing"]["median"]:.2f} | {s["angle_projections"]["median"]:.2f} | '
                f'{s["geometry"]["median"]:.2f} | '
                f'{r["lines_full_resolution_ms"]["median"]:.2f} | '
                f'{r["segments_per_frame"]:.0f} |')
        segs = time_segment_scaling(args.repeat)
        report['segment_scaling'] = segs
        out_text.append('\n'.join(rows))
        cap = VanishingConfig().max_segments
        acap = AngleProjectionConfig().max_segments
        rows = ['### growth with segment count (640x480, median CPU ms)', '',
                f'| segments | vanishing (cap {cap}) | vanishing (no cap) | '
                f'angle proj. (cap {acap}) | angle proj. (no cap) | corner pairs (no cap) |',
                '|---:|---:|---:|---:|---:|---:|']
        for r in segs:
            rows.append(
                f'| {r["segments"]} | {r["vanishing"]["median"]:.2f} | '
                f'{r["vanishing_uncapped"]["median"]:.2f} | '
                f'{r["angle_projections"]["median"]:.2f} | '
                f'{r["angle_projections_uncapped"]["median"]:.2f} | '
                f'{r["corner_pairs_uncapped"]} |')
        out_text.append('\n'.join(rows))
    print('\n\n'.join(out_text))
    if args.json and not write_json(args.json, report, 'bench'):
        return 1
    return 0


def _run_stream(args, threads_note: dict) -> int:
    """``bendpath bench --stream``: one sequence in order through a PerceptionSession."""
    try:
        frames = sequence_frames(args.images, args.count)
        res = compare_releases(frames, 'stream', args.repeat, args.baseline, args.fps)
    except (ValueError, RuntimeError) as exc:
        print(f'bendpath bench: {exc}', file=sys.stderr)
        return 2
    source = args.images or f'generated drive of {args.count} frames'
    print(f'# bendpath bench --stream ({source}; OpenCV {cv2.__version__}; 1 thread)\n')
    print(_fmt_releases(f'stream at {args.fps:g} Hz', res))
    report = {'threads': threads_note, 'opencv': cv2.__version__, 'source': source,
              'stream': res}
    if args.json and not write_json(args.json, report, 'bench'):
        return 1
    return 0
