"""``bendpath bench-nodes``: sustained rate, latency, drops and memory of the live nodes.

See :mod:`bendpath_ros.replay.bench` for what is measured and the baseline of each
figure.  Results are printed and written to ``OUT/bench_nodes.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from bendpath_ros.cli._args import positive_int

SIZES = {'640x480': (640, 480), '1280x720': (1280, 720)}


def register(subparsers, name: str, summary: str) -> None:
    """Add ``bendpath bench-nodes`` to ``subparsers``."""
    from bendpath_ros.replay import bench
    p = subparsers.add_parser(name, help=summary, description=bench.__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--out', type=Path, default=Path('out/bench-nodes'),
                   help='work folder and results JSON (default out/bench-nodes/)')
    p.add_argument('--sizes', nargs='+', choices=sorted(SIZES), default=list(SIZES),
                   help='image sizes to measure (default both)')
    p.add_argument('--trial-seconds', type=float, default=12.0,
                   help='duration of each rate trial, s (default 12)')
    p.add_argument('--probe-hz', type=float, default=60.0,
                   help='input rate of the capacity trial, above what the node can keep '
                   '(default 60)')
    p.add_argument('--memory-minutes', type=float, default=10.0,
                   help='duration of the 30 Hz memory run at 640x480, minutes '
                   '(default 10; 0 = skip)')
    p.add_argument('--frames', type=int, default=24,
                   help='distinct synthetic frames looped (default 24)')
    p.add_argument('--domain-id', type=int, default=58, help='ROS_DOMAIN_ID (default 58)')
    p.add_argument('--workers', type=positive_int, default=1, metavar='N',
                   help="perceive's workers parameter and bag process --jobs, on N CPUs "
                   '(default 1)')
    p.add_argument('--with-mask', action='store_true',
                   help='also subscribe bendpath/mask: perceive then runs its full method '
                   '(default: only the advice topics are subscribed, as a robot that takes '
                   'only the advice, and perceive runs what the slope needs, lazy_mask)')
    p.set_defaults(func=run)


def _ms(value: float) -> str:
    return f'{value:.1f}' if math.isfinite(value) else 'n/a'


def run(args) -> int:
    """Run the benchmark; print the figures and write the JSON."""
    from bendpath_ros.replay import bench

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    perceive_cpus, own_cpus = bench.cpu_plan(args.workers)
    results: dict = {'workers': args.workers, 'with_mask': bool(args.with_mask),
                     'perceive_cpus': sorted(perceive_cpus),
                     'own_cpus': sorted(own_cpus) if own_cpus else None, 'sizes': {}}
    started = time.monotonic()

    def say(text: str) -> None:
        print(f'[{time.monotonic() - started:6.1f} s] {text}', flush=True)

    for label in args.sizes:
        results['sizes'][label] = _measure_size(args, label, out, perceive_cpus, own_cpus,
                                                say)
    if args.memory_minutes > 0:
        label = '640x480'
        bag = out / f'frames_{label}'
        if not (bag / 'metadata.yaml').exists():
            bench.make_frames_bag(bag, 640, 480, args.frames)
        seconds = args.memory_minutes * 60.0
        say(f'memory: 30 Hz at 640x480 for {args.memory_minutes:g} min ...')
        long = bench.trial(bag, out / 'logs_memory', args.domain_id, (640, 480), 30.0,
                           seconds, perceive_cpus, own_cpus, workers=args.workers,
                           with_mask=args.with_mask)
        first, last = long.rss_samples[1] if len(long.rss_samples) > 1 else \
            long.rss_samples[0], long.rss_samples[-1]
        for name in ('perceive', 'advise'):
            say(f'memory: {name} VmRSS {first[1][name][0] / 1024:.1f} MiB at '
                f'{first[0]:.0f} s -> {last[1][name][0] / 1024:.1f} MiB at {last[0]:.0f} s '
                f'(peak VmHWM {last[1][name][1] / 1024:.1f} MiB)')
        say(f'memory: processed {long.processed_hz:.1f} Hz, dropped '
            f'{long.dropped}/{long.published}{_breakdown(long)}, latency median '
            f'{_ms(long.latency(50))} ms, '
            f'p95 {_ms(long.latency(95))} ms, lag growth {_ms(long.lag_growth_ms)} ms, '
            f'trend {long.lag_trend_ms_per_min:+.2f} ms/min')
        results['memory'] = {'minutes': args.memory_minutes, **_trial_json(long),
                             'rss_samples_kib': long.rss_samples}
    path = out / 'bench_nodes.json'
    path.write_text(json.dumps(results, indent=2))
    say(f'wrote {path}')
    return 0


def _measure_size(args, label, out, perceive_cpus, own_cpus, say) -> dict:
    """Measure one image size (see :mod:`bendpath_ros.replay.bench`); return its JSON."""
    import numpy as np

    from bendpath_ros.replay import bench

    width, height = SIZES[label]
    bag = out / f'frames_{label}'
    say(f'{label}: rendering {args.frames} synthetic frames')
    bench.make_frames_bag(bag, width, height, args.frames)
    base = bench.baseline_ms(bag, perceive_cpus, with_mask=args.with_mask)
    base_median = float(np.median(base))
    say(f'{label}: baseline understand() alone on CPU {sorted(perceive_cpus)}: '
        f'median {base_median:.1f} ms/frame (-> {1e3 / base_median:.1f} Hz)')
    def run_trial(name, hz, qos='reliable'):
        result = bench.trial(bag, out / f'logs_{label}_{name}', args.domain_id,
                             (width, height), hz, args.trial_seconds, perceive_cpus,
                             own_cpus, qos=qos, workers=args.workers,
                             with_mask=args.with_mask)
        say(f'{label}: {hz:g} Hz in, {qos} input QoS: processed '
            f'{result.processed_hz:.1f} Hz, dropped {result.dropped}/{result.published}'
            f'{_breakdown(result)}, latency median {_ms(result.latency(50))} ms, p95 '
            f'{_ms(result.latency(95))} ms, lag growth {_ms(result.lag_growth_ms)} ms')
        return result
    probe = run_trial('capacity', args.probe_hz)
    at30 = run_trial('30hz', 30.0)
    lossy = run_trial('30hz_best_effort', 30.0, qos='best_effort')
    kept_hz = max(0.5, round(0.9 * probe.processed_hz, 1))
    steady_trials = []
    for k in range(3):
        steady = run_trial(f'sustained{k}', kept_hz)
        steady_trials.append(steady)
        if steady.drop_fraction <= 0.01:
            break
        kept_hz = max(0.5, round(0.85 * kept_hz, 1))
    sustained = steady.input_hz if steady.drop_fraction <= 0.01 else None
    bound = 'at least ' if probe.processed_hz >= 0.97 * args.probe_hz else ''
    say(f'{label}: capacity {bound}{probe.processed_hz:.1f} Hz at {args.probe_hz:g} Hz in; '
        + (f'sustained {sustained:g} Hz with {steady.dropped} dropped and lag growth '
           f'{_ms(steady.lag_growth_ms)} ms' if sustained else
           'no rate tried kept the drops under 1 %'))
    cold, *_, offline = bench.bag_process_throughput(bag, out / f'processed_{label}',
                                                     perceive_cpus, jobs=args.workers)
    fps = offline.frames / offline.wall_s
    say(f'{label}: bag process {fps:.1f} frames/s = x{offline.realtime_factor:.2f} '
        f'real time of the 30 Hz bag, second pass (first pass, with the imports: '
        f'{cold.frames / cold.wall_s:.1f} frames/s; baseline understand() alone: '
        f'{1e3 / base_median:.1f} frames/s)')
    return {
        'baseline_understand_ms_median': base_median,
        'baseline_understand_hz': 1e3 / base_median,
        'capacity': _trial_json(probe),
        'capacity_is_lower_bound': bool(bound),
        'at_30hz': _trial_json(at30),
        'at_30hz_best_effort': _trial_json(lossy),
        'sustained_trials': [_trial_json(t) for t in steady_trials],
        'sustained_hz': sustained,
        'bag_process_fps': fps,
        'bag_process_realtime_factor': offline.realtime_factor,
        'bag_process_first_pass_fps': cold.frames / cold.wall_s,
    }


def _trial_json(trial) -> dict:
    return {'input_hz': trial.input_hz, 'duration_s': trial.duration_s,
            'published': trial.published, 'processed': trial.processed,
            'processed_hz': trial.processed_hz, 'dropped': trial.dropped,
            'latency_ms_median': trial.latency(50), 'latency_ms_p95': trial.latency(95),
            'lag_trend_ms_per_min': trial.lag_trend_ms_per_min,
            'lag_growth_ms': trial.lag_growth_ms,
            'rss_end_kib': {k: list(v) if v else None for k, v in trial.rss_end.items()},
            'perceive_counters': trial.counters}


def _breakdown(trial) -> str:
    c = trial.counters
    if 'frames_received' not in c:
        return ''
    return (f' (perceive: received {c["frames_received"]}, stale-dropped '
            f'{c.get("frames_dropped")}; lost in transport '
            f'{trial.published - c["frames_received"]})')
