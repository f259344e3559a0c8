r"""The static region of a stream on generated drives, with and without a bonnet.

Generated drives (:func:`~bendpath_ros.core.synthetic.generate_sequence`, 10 Hz) are
played through a :class:`~bendpath_ros.core.session.PerceptionSession` with its static
region on and off, as they are and with a bonnet painted over the bottom of every frame
(an ellipse from the bottom row up to ``1 - bonnet`` of the height, in the colour of the
near path of the drive's first frame plus sensor noise of 2 levels: a road-coloured
hood).  Scored: dataset path IoU against the rendered truth, the bonnet's pixels ignored
(as ycor-dev's hood is), and the share of the bonnet called path.

Usage::

    python -m bendpath_ros.evaluation.static_region --seeds 3,4,5 --frames 40 \\
        [--method forest|auto] [--bonnet 0.25]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from bendpath_ros.core.session import PerceptionSession, SessionConfig
from bendpath_ros.core.synthetic import generate_sequence
from bendpath_ros.core.types import PATH_LABELS

__all__ = ['bonnet_mask', 'measure', 'main']


def bonnet_mask(shape: tuple[int, int], height: float = 0.25) -> np.ndarray:
    """Return an (H, W) bool ellipse rising ``height`` of the frame from its bottom row."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    return ((xx - w / 2) / (0.6 * w)) ** 2 + ((yy - (1.0 + height) * h) / (2 * height * h)) \
        ** 2 < 1


def measure(seeds: Sequence[int], frames: int, method: str = 'forest',
            height: float = 0.25) -> dict:
    """Return ``{(bonnet, static_region): {'tp', 'fp', 'fn', 'bonnet_path'}}`` summed."""
    out = {}
    for seed in seeds:
        scenes = list(generate_sequence(frames, seed=seed))
        truth = [np.isin(s.mask, PATH_LABELS) for s in scenes]
        bonnet = bonnet_mask(scenes[0].image.shape[:2], height)
        colour = np.median(scenes[0].image[truth[0] & bonnet], axis=0) \
            if (truth[0] & bonnet).any() else np.array([90.0, 100.0, 110.0])
        rng = np.random.default_rng(seed)
        for painted in (False, True):
            for static in (False, True):
                session = PerceptionSession(config=SessionConfig(method=method,
                                                                 static_region=static))
                acc = out.setdefault((painted, static), {'tp': 0, 'fp': 0, 'fn': 0,
                                                         'bonnet_path': 0, 'bonnet': 0})
                for k, s in enumerate(scenes):
                    img = s.image
                    if painted:
                        img = img.copy()
                        img[bonnet] = np.clip(colour + rng.normal(0, 2, (int(bonnet.sum()), 3)),
                                              0, 255)
                    path = np.isin(session.process(img, 0.1 * k).scene.mask, PATH_LABELS)
                    keep = ~bonnet if painted else np.ones_like(bonnet)
                    acc['tp'] += int((path & truth[k] & keep).sum())
                    acc['fp'] += int((path & ~truth[k] & keep).sum())
                    acc['fn'] += int((~path & truth[k] & keep).sum())
                    if painted:
                        acc['bonnet_path'] += int((path & bonnet).sum())
                        acc['bonnet'] += int(bonnet.sum())
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seeds', default='3,4,5')
    ap.add_argument('--frames', type=int, default=40)
    ap.add_argument('--method', default='forest', choices=('forest', 'auto', 'bending'))
    ap.add_argument('--bonnet', type=float, default=0.25, help='bonnet height, share of H')
    args = ap.parse_args(argv)
    seeds = [int(x) for x in args.seeds.split(',')]
    res = measure(seeds, args.frames, args.method, args.bonnet)
    print(f'# static region, {args.method}, drives {args.seeds} x {args.frames} frames\n')
    print('| frames | static region | path IoU | bonnet called path |')
    print('|---|---|---|---|')
    for (painted, static), a in res.items():
        iou = a['tp'] / max(a['tp'] + a['fp'] + a['fn'], 1)
        share = f"{a['bonnet_path'] / a['bonnet']:.3f}" if a['bonnet'] else '-'
        print(f"| {'bonnet' if painted else 'as rendered'} | {'on' if static else 'off'} | "
              f'{iou:.3f} | {share} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
