"""Slope accuracy of the bending method on generated scenes, the G estimators side by side.

Run ``python -m bendpath_ros.evaluation.bending_slope [--frames N] [--seed S]``.  Scenes are
``random_spec(seed + i)`` (the frames of ``bendpath synth --seed S``); each is understood
with ``SlopeConfig.method = 'rays'`` (default, exact pinhole geometry), ``'eq33'`` (the
paper's Eq. 33) and, as the baseline of the same run, ``'rays'`` without the path-outline
estimator (``OutlineConfig.enabled = False``: the slope as it was before
``core.path_outline``).  The table gives, per range of the true |slope|: frames, Table 3
motion right (``motion_for_slope`` with the configured dead band), sign right (frames
with |true slope| > 3 deg; an estimate inside the dead band counts as no sign) and the
median absolute error in degrees.  A second table splits the sign accuracy by scene kind
(fence style, kerb boards, bend), a third by the verdict of the outline stage
(``details['outline_slope']``: a clear profile, a crest, a weak profile left to the
board-width stage, no outline) with the flat frames kept flat, a fourth by the stage that
decided the slope (``slope_source``: outline, board width, fence posts, ...).
``--misses`` lists every sloped frame whose sign is wrong and every flat frame not kept
flat (seed, truth, estimate, verdict, scene), the list to start from when working on the
estimator.  A fourth estimator, ``'rays'`` without the skyline stage
(``SkylineConfig.enabled = False``), is the same run's baseline of ``core.skyline``.
``--jobs N`` runs the frames in N processes (same numbers, each process
single-threaded).
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

RANGES = ((0.0, 1.0), (1.0, 3.0), (3.0, 6.0), (6.0, 9.0), (9.0, 90.0))


def _configs():
    from bendpath_ros.core.pipeline import PipelineConfig
    base = PipelineConfig()
    configs = {m: replace(base, slope=replace(base.slope, method=m)) for m in ('rays', 'eq33')}
    configs['rays, no outline'] = replace(base, outline=replace(base.outline, enabled=False))
    configs['rays, no skyline'] = replace(base, skyline=replace(base.skyline, enabled=False))
    return configs


def evaluate_frame(seed: int) -> tuple:
    """Understand ``random_spec(seed)`` with every estimator of :func:`_configs`.

    Returns ``(true slope, {estimator: G or None}, fence style, kerb?, bend?, outline
    verdict, seed, outline reason, slope source)`` (the last: the stage that decided the
    ``'rays'`` slope, :func:`~bendpath_ros.core.pipeline.slope_source`).
    """
    import cv2

    from bendpath_ros.core.path_outline import outline_decides
    from bendpath_ros.core.pipeline import slope_source, understand
    from bendpath_ros.core.synthetic import random_spec, render_scene

    cv2.setNumThreads(1)
    sc = render_scene(random_spec(seed))
    res = {m: understand(sc.image, 'bending', c) for m, c in _configs().items()}
    est = {m: r.slope_rad for m, r in res.items()}
    out = res['rays'].details.get('outline_slope')
    verdict = ('no board plane' if out is None else out.kind if outline_decides(out)
               else 'weak profile' if out.profile is not None else 'no outline')
    s = sc.spec
    return (sc.slope_rad, est, s.fence_style, s.kerb_width_m > 0, s.bend_curvature != 0.0,
            verdict, int(seed), '' if out is None else out.reason, slope_source(res['rays']))


def _frames(seeds: list[int], jobs: int) -> list[tuple]:
    if jobs <= 1:
        return [evaluate_frame(s) for s in seeds]
    import multiprocessing

    with multiprocessing.get_context('spawn').Pool(jobs) as pool:
        return pool.map(evaluate_frame, seeds, chunksize=4)


def _print_misses(rows: list[tuple], db: float) -> None:
    print('| seed | true slope (deg) | estimate (deg) | outline verdict | reason | scene |')
    print('|---|---|---|---|---|---|')
    for r in sorted(rows, key=lambda r: r[0]):
        t, g = np.rad2deg(r[0]), r[1]['rays']
        e = 0.0 if g is None or abs(g) <= db else float(np.rad2deg(g))
        wrong = (abs(t) > 3.0 and np.sign(e) != np.sign(t)) or (abs(t) < 1.0 and e != 0.0)
        if wrong:
            shown = '-' if g is None else f'{np.rad2deg(g):+.1f}'
            print(f'| {r[6]} | {t:+.1f} | {shown} | {r[5]} | {r[7] or "-"} | {r[2]}, '
                  f'{"kerb" if r[3] else "no kerb"}, {"bend" if r[4] else "straight"} |')


def _kind_table(title: str, kinds: np.ndarray, order, ok: tuple) -> None:
    """Print sign right (abs. true > 3 deg) and kept flat (< 1 deg) per kind of frame."""
    sign_ok, big, kept, flat = ok
    print()
    print(f'| {title} | n | n with abs. true > 3 deg | sign right | '
          'n flat (abs. true < 1 deg) | kept flat |')
    print('|---|---|---|---|---|---|')
    for kind in order:
        sel = kinds == kind
        if sel.any():
            sg = f'{sign_ok[sel & big].mean():.3f}' if (sel & big).any() else '-'
            kf = f'{kept[sel & flat].mean():.3f}' if (sel & flat).any() else '-'
            print(f'| {kind} | {sel.sum()} | {(sel & big).sum()} | {sg} | {(sel & flat).sum()} '
                  f'| {kf} |')


def main(argv=None) -> int:
    """Print the slope tables."""
    from bendpath_ros.core.slope import SlopeConfig, motion_for_slope

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--frames', type=int, default=200)
    p.add_argument('--seed', type=int, default=7000)
    p.add_argument('--jobs', type=int, default=1, help='processes (default 1)')
    p.add_argument('--misses', action='store_true',
                   help='also list the wrong sloped frames and the flat frames not kept flat')
    args = p.parse_args(argv)
    if args.frames < 1 or args.jobs < 1:
        p.error('--frames and --jobs must be >= 1')
    configs = _configs()
    db = SlopeConfig().dead_band_rad
    rows = _frames([args.seed + i for i in range(args.frames)], args.jobs)
    true = np.rad2deg([r[0] for r in rows])
    print(f'{args.frames} generated frames (random_spec({args.seed} + i)), dead band '
          f'{np.rad2deg(db):.1f} deg')
    print('| G estimator | abs. true slope (deg) | n | Table 3 motion right | sign right '
          '(|true| > 3) | median abs error (deg) |')
    print('|---|---|---|---|---|---|')
    for m in configs:
        est = np.array([np.nan if r[1][m] is None else r[1][m] for r in rows])
        e_deg = np.rad2deg(est)
        mot_ok = np.array([motion_for_slope(e, db) == motion_for_slope(t, db)
                           for e, t in zip(est, np.deg2rad(true), strict=True)])
        sign_ok = np.sign(np.where(np.abs(est) > db, est, 0.0)) == np.sign(true)
        for lo, hi in RANGES + ((3.0, 90.0),):
            sel = (np.abs(true) >= lo) & (np.abs(true) < hi)
            if not sel.any():
                continue
            sg = f'{sign_ok[sel].mean():.3f}' if lo >= 3.0 else '-'
            label = f'{lo:g}-{hi:g}' if hi < 90 else f'>= {lo:g}'
            if (lo, hi) == (3.0, 90.0):
                label = 'all > 3'
            print(f'| {m} | {label} | {sel.sum()} | {mot_ok[sel].mean():.3f} | {sg} | '
                  f'{np.nanmedian(np.abs(e_deg[sel] - true[sel])):.2f} |')
    print()
    print('| scene kind (rays) | n with abs. true > 3 deg | sign right |')
    print('|---|---|---|')
    est = np.array([np.nan if r[1]['rays'] is None else r[1]['rays'] for r in rows])
    sign_ok = np.sign(np.where(np.abs(est) > db, est, 0.0)) == np.sign(true)
    big = np.abs(true) > 3.0
    for fence in ('rails', 'rope'):
        for kerb in (True, False):
            for bend in (False, True):
                sel = big & np.array([r[2] == fence and r[3] == kerb and r[4] == bend
                                      for r in rows])
                if sel.any():
                    print(f'| {fence}, {"kerb" if kerb else "no kerb"}, '
                          f'{"bend" if bend else "straight"} | {sel.sum()} | '
                          f'{sign_ok[sel].mean():.3f} |')
    kept = np.abs(np.where(np.isfinite(est), est, 0.0)) <= db
    ok = (sign_ok, big, kept, np.abs(true) < 1.0)
    _kind_table('outline verdict (rays)', np.array([r[5] for r in rows]),
                ('profile', 'crest', 'weak profile', 'no outline', 'no board plane'), ok)
    sources = np.array([r[8] for r in rows])
    _kind_table('slope source (rays)', sources, sorted(set(sources.tolist())), ok)
    if args.misses:
        print()
        _print_misses(rows, db)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
