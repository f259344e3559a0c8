"""``bendpath segment``: label masks (and overlays, slopes) of images (design.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from bendpath_ros.cli import _intrinsics
from bendpath_ros.cli._args import positive_int
from bendpath_ros.cli._json import write_json
from bendpath_ros.cli.vp import list_images, output_names, read_image
from bendpath_ros.core.mask_calibration import surface_probability

DESCRIPTION = """\
Understand each image and write DIR/<stem>.png, the label mask
(same size as the input; 0 unclassified, 1 path floor, 2 bending path surface, 3 left
side, 4 right side, 5 overhead).  With --overlay also DIR/<stem>_overlay.png (surfaces,
lines, vanishing points, slope and motion) and DIR/<stem>_3d.png (the reconstruction seen
from a second viewpoint).  With --json FILE also {"<stem>": {"slope": G in radians or
null, "motion": "brake" | "accelerate" | "maintain" | null, "confidence": 0..1,
"surfaces": [...], "slope_source": ...}}: the dominant sloping gradient (positive =
uphill ahead), the Table 3 motion of that single image and the stage that decided it,
"mask_confidence", the measured probability that the path mask is right (path IoU >= 0.5,
or empty where no path is seen; "mask_score" the method's own score it is read from),
each surface's "confidence", for the path surfaces (kinds floor, bending, road) the
measured probability that at least half of its polygon lies on the path (null for side
and overhead surfaces; "score" the method's own), "work_scale", [sx, sy] the scale the
frame was processed at ([0.5, 0.5] for a soft frame of 1280 px or more read at half its
size, else [1, 1]), and "focal_px", the focal length used (null: uncalibrated).  Without
--focal or
--camera-info everything runs without camera intrinsics; with them the slope stages use
the camera's focal length (a --camera-info fx is scaled to each image's width).
Inputs sharing a stem (one image per folder, such as <id>/rgb.jpg) are named by their
folders and stem instead (<id>_rgb), so none is overwritten.  A bad input is reported by
name on stderr, the others are still processed, and the exit status is then 1.
"""


def register(subparsers, name: str = 'segment', summary: str = '') -> None:
    """Add the ``segment`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(name, help=summary, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('inputs', nargs='+', metavar='INPUT', help='image files or folders')
    p.add_argument('--out', required=True, metavar='DIR', help='output folder (created)')
    p.add_argument('--method', choices=('bending', 'forest', 'auto'), default='auto',
                   help='understanding method (default %(default)s)')
    p.add_argument('--overlay', action='store_true',
                   help='also write <stem>_overlay.png and <stem>_3d.png')
    p.add_argument('--json', metavar='FILE', help='write slopes, motions and surfaces')
    p.add_argument('--jobs', type=positive_int, default=1, metavar='N',
                   help='processes running the pipeline (default 1); the same outputs, '
                   'faster on a machine with N cores')
    add_pipeline_config_argument(p)
    _intrinsics.add_arguments(p)
    p.set_defaults(func=run)


def add_pipeline_config_argument(p: argparse.ArgumentParser) -> None:
    """Add ``--pipeline-config YAML`` (perceive's pipeline file) to a subcommand's parser."""
    p.add_argument('--pipeline-config', type=pipeline_file, default=None, metavar='YAML',
                   help="the pipeline's internals (as config/pipeline.yaml, perceive's "
                   'pipeline_config file); default the built-in values')


def pipeline_file(text: str):
    """Return the PipelineConfig of a pipeline file (an argparse type: errors are usage errors)."""
    from bendpath_ros.nodes.pipeline_file import PipelineFileError, load_pipeline_config
    try:
        return load_pipeline_config(text)
    except PipelineFileError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _num(v) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


def surface_json(s, method: str = 'auto') -> dict:
    """Return the JSON form of a :class:`~bendpath_ros.core.types.Surface`.

    ``confidence``: the measured probability that a path surface lies on the path
    (:func:`~bendpath_ros.core.mask_calibration.surface_probability`), null for side and
    overhead surfaces; ``score``: the method's own confidence; ``method``: the pipeline
    method that found it.
    """
    return {'kind': s.kind, 'label': int(s.label),
            'polygon': np.round(np.asarray(s.polygon, float), 2).tolist(),
            'slope': _num(s.slope_rad),
            'quad_3d': None if s.quad_3d is None
            else np.round(np.asarray(s.quad_3d, float), 4).tolist(),
            'support': float(s.support),
            'confidence': _num(surface_probability(method, s.kind, s.confidence)),
            'score': float(s.confidence)}


def verdicts_json(decision) -> dict:
    """Return every slope cue's verdict of a :class:`~bendpath_ros.core.slope_cues.SlopeDecision`.

    ``{cue: {"kind": "slope" | "crest" | "level" | "none", "slope": G rad or null,
    "source": ..., "reason": ...}}``; an empty dict without a decision.
    """
    if decision is None:
        return {}
    return {c: {'kind': v.kind, 'slope': _num(v.slope_rad), 'source': v.source,
                'reason': v.reason} for c, v in decision.verdicts.items()}


def result_json(r) -> dict:
    """Return the per-image JSON entry of design.md (plus method, slope source, timings).

    ``slope_source`` names the cue that decided the slope
    (:func:`~bendpath_ros.core.pipeline.slope_source`, as in perceive's diagnostics),
    ``verdicts`` what every cue said (:func:`verdicts_json`), ``mask_confidence`` the
    measured probability that the path mask is right
    (:func:`~bendpath_ros.core.mask_calibration.mask_probability`; ``confidence`` is the
    slope's), ``mask_score`` the method's own mask confidence it is read from and
    ``work_scale`` the scale the frame was processed at (:mod:`~bendpath_ros.core.working_size`).
    """
    from bendpath_ros.core.mask_calibration import mask_probability
    from bendpath_ros.core.pipeline import slope_source

    return {'slope': _num(r.slope_rad), 'motion': r.motion,
            'confidence': float(r.slope_confidence),
            'mask_confidence': _num(mask_probability(r.method, r.confidence)),
            'mask_score': float(r.confidence),
            'surfaces': [surface_json(s, r.method) for s in r.surfaces],
            'method': r.method, 'slope_source': slope_source(r),
            'verdicts': verdicts_json(r.slope_decision),
            'work_scale': [float(v) for v in r.details.get('work_scale', (1.0, 1.0))],
            'timings_ms': {k: round(float(v), 3) for k, v in r.timings_ms.items()}}


def _understood(args, paths):
    """Yield ``(path, image, focal, result or ValueError)`` per input, in input order.

    With ``--jobs`` N the pipeline calls run in N worker processes
    (:class:`bendpath_ros.workers.FramePool`), at most 2 N images ahead of the one being
    written.
    """
    from collections import deque

    from bendpath_ros.messages.camera_info import with_focal
    from bendpath_ros.workers import FramePool

    pool = FramePool(args.jobs)
    pending: deque = deque()

    def done(item):
        path, img, focal, job = item
        if not isinstance(job, ValueError):
            try:
                job = job.result()[0]
            except ValueError as exc:
                job = exc
        return path, img, focal, job

    try:
        for path in paths:
            try:
                img = read_image(path)
                focal = _intrinsics.focal_for(args, img.shape[1])
                config = args.pipeline_config if focal is None \
                    else with_focal(args.pipeline_config, focal)
                job = pool.submit(img, args.method, config, None)
            except ValueError as exc:
                img, focal, job = None, None, exc
            pending.append((path, img, focal, job))
            while len(pending) > pool.ahead:
                yield done(pending.popleft())
        while pending:
            yield done(pending.popleft())
    finally:
        pool.close()


def run(args) -> int:
    """Run ``bendpath segment``; return 0 when every input was processed."""
    from bendpath_ros.workers import BrokenProcessPool

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f'bendpath segment: cannot create {out}: {exc}', file=sys.stderr)
        return 1
    result: dict[str, dict] = {}
    paths = list_images(args.inputs)
    if not paths:
        print('bendpath segment: no input images', file=sys.stderr)
        return 1
    try:
        status = _write_outputs(args, paths, out, result)
    except BrokenProcessPool as exc:
        print(f'bendpath segment: a worker process died ({exc}); the outputs before it '
              'are written', file=sys.stderr)
        status = 1
    if args.json and not write_json(args.json, result, 'segment'):
        return 1
    return status


def _write_outputs(args, paths, out: Path, result: dict) -> int:
    """Write every input's mask (and overlays) and fill ``result``; return the status."""
    from bendpath_ros.core.render import overlay, reconstruction_view

    status = 0
    for (path, img, focal, r), name in zip(_understood(args, paths), output_names(paths),
                                           strict=True):
        if isinstance(r, ValueError):
            print(f'bendpath segment: {path}: {r}' if str(path) not in str(r)
                  else f'bendpath segment: {r}', file=sys.stderr)
            status = 1
            continue
        if name in result:
            print(f'bendpath segment: {path}: {name!r} seen before, overwritten',
                  file=sys.stderr)
        ok = cv2.imwrite(str(out / f'{name}.png'), r.mask)
        if args.overlay:
            ok &= cv2.imwrite(str(out / f'{name}_overlay.png'), overlay(img, r))
            ok &= cv2.imwrite(str(out / f'{name}_3d.png'), reconstruction_view(r))
        if not ok:
            print(f'bendpath segment: {path}: cannot write to {out}', file=sys.stderr)
            status = 1
        result[name] = {**result_json(r), 'focal_px': focal}
    return status
