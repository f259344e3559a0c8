"""``bendpath synth``: write generated plank-path scenes with exact ground truth."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from bendpath_ros.core.synthetic import SceneSpec, random_spec, render_scene, sequence_specs
from bendpath_ros.evaluation.datasets import write_synthetic_frame, write_synthetic_manifest

DESCRIPTION = """\
Render N synthetic scenes (a camera looking along a plank path between fences, with a
bend and/or a slope ahead) and write them in the layout that 'bendpath eval' reads:

  DIR/synth.json               generator, seed, mode and the frame ids
  DIR/<id>/image.png           the image (8-bit BGR)
  DIR/<id>/labels.png          the true label mask, 8-bit grey, design.md ids: 1 near flat
                               planks, 2 sloped / bending planks, 3 left fence, 4 right
                               fence (posts, rails, ropes), 5 sky / canopy, 0 the rest
  DIR/<id>/side_surface.png    3 / 4 on the fence surfaces (ground to top rail), the
                               grass seen through the fence included
  DIR/<id>/truth.json          slope_rad (true gradient ahead relative to the robot's
                               surface, positive uphill), surface_slopes, focal_px,
                               principal_point, vp_path / vp_ahead (homogeneous pixels),
                               camera and the full scene spec

Frame ids are f000000, f000001, ...  Without --sequence every frame is an independent
random scene (random_spec(seed + i)); with --sequence the frames are one drive
(flat -> up -> flat -> down -> bend left -> bend right) with the appearance of --seed.
Deterministic: the same arguments give the same files.
"""


def register(subparsers, name: str = 'synth', summary: str = '') -> None:
    """Add the ``synth`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(name, help=summary, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--out', required=True, metavar='DIR', help='output folder (created)')
    p.add_argument('--frames', type=int, default=20, metavar='N',
                   help='number of frames (default %(default)s)')
    p.add_argument('--seed', type=int, default=0, metavar='S', help='seed (default 0)')
    p.add_argument('--sequence', action='store_true',
                   help='one drive through flat, up, flat, down and bends')
    p.add_argument('--width', type=int, default=640, help='image width (default 640)')
    p.add_argument('--height', type=int, default=480, help='image height (default 480)')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the frames; exit status 0, 2 on bad arguments."""
    if args.frames < 1:
        print('bendpath synth: --frames must be >= 1', file=sys.stderr)
        return 2
    if args.seed < 0:
        print('bendpath synth: --seed must be >= 0', file=sys.stderr)
        return 2
    size = dict(width=args.width, height=args.height)
    scale = args.width / 640.0  # keep the 640-px field of view at any width
    try:
        if args.sequence:
            base = SceneSpec(seed=args.seed, **size)
            base = replace(base, focal_px=base.focal_px * scale)
            specs = sequence_specs(args.frames, seed=args.seed, base=base)
        else:
            specs = [random_spec(args.seed + i, **size) for i in range(args.frames)]
            specs = [replace(s, focal_px=s.focal_px * scale) for s in specs]
    except ValueError as exc:
        print(f'bendpath synth: {exc}', file=sys.stderr)
        return 2
    out = Path(args.out)
    ids = []
    render_ms = []
    for i, spec in enumerate(specs):
        fid = f'f{i:06d}'
        t0, c0 = time.perf_counter(), time.process_time()
        scene = render_scene(spec)
        render_ms.append(((time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3))
        write_synthetic_frame(out, fid, scene)
        ids.append(fid)
    write_synthetic_manifest(out, ids, seed=args.seed,
                             mode='sequence' if args.sequence else 'random',
                             width=args.width, height=args.height)
    wall, cpu = np.array(render_ms).T
    print(f'wrote {len(ids)} frames to {out}; render time per {args.width}x{args.height} '
          f'frame: wall median {np.median(wall):.1f} ms, p95 {np.percentile(wall, 95):.1f} ms;'
          f' CPU median {np.median(cpu):.1f} ms (the first frames of a seed bank include the '
          'texture set-up)')
    return 0
