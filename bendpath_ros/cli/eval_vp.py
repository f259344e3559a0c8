"""``bendpath eval-vp``: vanishing-point accuracy on York Urban (yud-dev) ground truth."""

from __future__ import annotations

import argparse
import sys

import cv2

from bendpath_ros.cli._json import write_json
from bendpath_ros.core.lines import LineConfig, detect_segments
from bendpath_ros.core.vanishing import VanishingConfig, estimate_vanishing_points
from bendpath_ros.evaluation.vp_accuracy import evaluate_method, load_yud

DESCRIPTION = """\
Score the uncalibrated layout vanishing points on a yud-dev style folder (<name>.jpg +
<name>.json with focal_px, principal_point, vp_dirs_camera): AA@3, AA@5, AA@10 and median
angular error (degrees) for all three ground-truth points and for the vertical one (VP3)
alone, plus median milliseconds per image (line detection included, decoding excluded,
one thread).  The intrinsics are used for scoring only, never by the method.
"""


def register(subparsers, name: str = 'eval-vp', summary: str = '') -> None:
    """Add the ``eval-vp`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(name, help=summary, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('data_dir', metavar='DATA_DIR', help='yud-dev folder')
    p.add_argument('--max-side', type=int, default=LineConfig.max_side,
                   help='working resolution of line detection (default %(default)s)')
    p.add_argument('--json', metavar='FILE', help='write scores and per-image errors')
    p.set_defaults(func=run)


def run(args) -> int:
    """Run ``bendpath eval-vp``; return 0 on success."""
    cv2.setNumThreads(1)
    try:
        frames = load_yud(args.data_dir)
        line_cfg = LineConfig(max_side=args.max_side)
    except ValueError as exc:
        print(f'bendpath eval-vp: {exc}', file=sys.stderr)
        return 2
    vp_cfg = VanishingConfig()

    def predict(img):
        seg = detect_segments(img, line_cfg)
        return estimate_vanishing_points(seg, img.shape, vp_cfg).vps[:3]

    try:
        scores, per_image = evaluate_method(frames, predict)
    except ValueError as exc:
        print(f'bendpath eval-vp: {exc}', file=sys.stderr)
        return 1
    s = scores
    print(f'{s.n_images} images, {args.data_dir}, max_side {args.max_side}\n')
    print('| points | AA@3 | AA@5 | AA@10 | median deg |')
    print('|---|---:|---:|---:|---:|')
    print(f'| all three | {s.aa3:.3f} | {s.aa5:.3f} | {s.aa10:.3f} | {s.median:.2f} |')
    print(f'| VP3 alone | {s.vp3_aa3:.3f} | {s.vp3_aa5:.3f} | {s.vp3_aa10:.3f} | '
          f'{s.vp3_median:.2f} |')
    print(f'\n{s.ms_per_image:.1f} ms per image (median wall), {s.cpu_ms_per_image:.1f} ms CPU')
    if args.json and not write_json(args.json, {'scores': s.as_dict(),
                                                'errors_deg': per_image}, 'eval-vp'):
        return 1
    return 0
