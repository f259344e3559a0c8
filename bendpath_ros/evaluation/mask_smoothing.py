"""Path IoU of the published mask with and without the session's mask smoothing.

Generated drives (:func:`~bendpath_ros.core.synthetic.generate_sequence`: flat, up, flat,
down, bend left, bend right; 0.4 m per frame) are run once through the pipeline; each
frame's mask is then fed, at ``--rate`` frames per second, to a
:class:`~bendpath_ros.core.session.PerceptionSession` per time constant
(``SessionConfig.mask_smoothing_tau``; 0 = the per-frame masks, the baseline of the same
run) and scored against the true mask (path = labels 1 and 2): mean and 10th percentile of
the per-frame IoU.

Usage::

    python -m bendpath_ros.evaluation.mask_smoothing --frames 60 --seeds 3,4,5 --method auto
"""

from __future__ import annotations

import argparse
import math

import cv2
import numpy as np

from bendpath_ros.core.pipeline import understand
from bendpath_ros.core.session import PerceptionSession, SessionConfig
from bendpath_ros.core.synthetic import generate_sequence
from bendpath_ros.core.types import PATH_LABELS
from bendpath_ros.evaluation.metrics import label_confusion


def path_iou(pred: np.ndarray, truth: np.ndarray) -> float:
    """IoU of the path labels of two label masks (1.0 when neither has path)."""
    c = label_confusion(pred, truth, PATH_LABELS)
    return float(c.iou) if c.tp + c.fp + c.fn else 1.0


def drive_ious(n_frames: int, seed: int, method: str, taus: list[float],
               rate_hz: float) -> dict[float, list[float]]:
    """Per-frame path IoU of one generated drive for every time constant in ``taus``."""
    sessions = {tau: PerceptionSession(config=SessionConfig(method=method,
                                                            mask_smoothing_tau=tau))
                for tau in taus}
    out: dict[float, list[float]] = {tau: [] for tau in taus}
    for i, scene in enumerate(generate_sequence(n_frames, seed=seed)):
        result = understand(scene.image, method)
        for tau, session in sessions.items():
            mask = result.mask if tau == 0 else session.smooth_mask(
                i / rate_hz, result.mask, result.confidence)
            out[tau].append(path_iou(mask, scene.mask))
    return out


def main(argv: list[str] | None = None) -> int:
    """Print mean / p10 path IoU per drive and over all drives, per time constant."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--frames', type=int, default=60)
    ap.add_argument('--seeds', default='3,4,5')
    ap.add_argument('--method', default='auto', choices=('bending', 'forest', 'auto'))
    ap.add_argument('--rate', type=float, default=10.0, help='frames per second')
    ap.add_argument('--taus', default='0,0.1,0.144,0.25',
                    help='time constants, s (0 = no smoothing, the baseline)')
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    taus = sorted({0.0, *(float(t) for t in args.taus.split(','))})
    seeds = [int(s) for s in args.seeds.split(',')]
    every: dict[float, list[float]] = {tau: [] for tau in taus}
    print(f'{args.method}, {args.frames} frames per drive at {args.rate:g} Hz '
          '(per-frame weight 1 - exp(-dt / tau))')
    print(f"{'drive':>8} " + ' '.join(f'{"tau " + format(t, "g"):>18}' for t in taus))
    for seed in seeds:
        ious = drive_ious(args.frames, seed, args.method, taus, args.rate)
        for tau in taus:
            every[tau].extend(ious[tau])
        print(f'{seed:>8} ' + ' '.join(_cell(ious[t]) for t in taus))
    print(f"{'all':>8} " + ' '.join(_cell(every[t]) for t in taus))
    print('cells: mean / 10th percentile of the per-frame path IoU; per-frame weight of '
          + ', '.join(f'tau {t:g}: {1 - math.exp(-1 / (args.rate * t)):.2f}'
                      for t in taus if t > 0))
    return 0


def _cell(values: list[float]) -> str:
    return f'{np.mean(values):.4f} / {np.percentile(values, 10):.4f}'.rjust(18)


if __name__ == '__main__':
    raise SystemExit(main())
