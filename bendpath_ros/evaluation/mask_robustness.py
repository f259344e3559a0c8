r"""Path masks on held-out sequences, on changed cameras and on frames without a path.

Three measurements of the path mask (issue 19), each with the leave-one-out fixed average
mask (:mod:`bendpath_ros.evaluation.baselines`) of the same run beside it:

(a) **Honest splits.**  Frame ids end in a number; frames whose numbers follow each other
    with a gap of at most :data:`MAX_GAP` form one *sequence* (ycor-dev keeps every second
    frame, so a gap of 2 is the next frame, up to 8 is a few dropped frames of the same
    drive; the larger gaps of ycor-dev are 12 to 220).  ycor-dev has 13 sequences.  The
    fixed split: the sequences with index 0, 3, 6, ... in id order are *held-out*, the
    others *development* (ycor-dev: 237 held-out frames in 5 sequences, first ids 0, 86,
    474, 757, 1053; 229 development frames; 5 no-trail frames in each), chosen before any
    rule of issue 19 was tuned, for balance.  Rules are tuned on the development
    sequences only.  The random-half split (frames shuffled with seed 0, halves A and B)
    is reported too: neighbouring frames of one drive fall on both sides, so it flatters.
    Per split: dataset path IoU and strict IoU (ycor label 1 only).
(b) **Camera variations** (:data:`VARIANTS`): a 4:3 centre crop, resizes to 640x480 and
    1280x720, a roll of +-5 degrees (image and truth rotated about the centre; pixels
    rotated in from outside are ignored), the bottom 15 % (the hood) cut away, the frame
    under-exposed (``dark``: 0.35 of the light plus noise, as
    :mod:`bendpath_ros.evaluation.degrade` darkens the slope sets) and a soft camera
    (``soft 2x``: upsampled by 2, as ``degrade``'s ``soft``).  The
    method runs on the changed image; the truth and the method's mask of the *unmodified*
    frame are carried into the changed frame by the same transformation (nearest
    neighbour), and both are scored on the pixels common to the two frames: the changed
    figure next to the unmodified one.  The fixed mask of a changed camera is the fixed
    mask of the data set placed on the changed image (resized to its size): a fixed mask
    does not know the camera changed.
(c) **The no-path decision**: a frame is flagged "no path" when the method's mask has no
    path pixel (labels 1, 2).  Positives are the frames whose truth has no path pixel.
    Precision and recall of the flag; the fixed mask never flags.

Usage::

    python -m bendpath_ros.evaluation.mask_robustness ../shared/data/ycor-dev \\
        --method all --jobs 1 [--frames dev|held-out|all] [--variants none|all|NAME,...]
        [--json OUT.json] [--stream] [--pipeline-config YAML]

``--stream`` plays every sequence (id order) as a stream: the static region of
:class:`~bendpath_ros.core.session.PerceptionSession` (a hood seen over the frames) is
excluded, as in a live stream; without it every frame runs as a single image.

DATA may be any layout of :func:`~bendpath_ros.evaluation.datasets.open_dataset` or a flat
folder of ``<stem>.jpg`` + ``<stem>_mask.png`` (slope-dev: path = labels 1 and 2).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from bendpath_ros.evaluation.baselines import AverageAccumulator
from bendpath_ros.evaluation.datasets import Frame, Truth, open_dataset, read_label_png
from bendpath_ros.evaluation.degrade import DEGRADATIONS
from bendpath_ros.evaluation.metrics import confusion

__all__ = ['MAX_GAP', 'VARIANTS', 'BASELINE', 'sequences_of', 'fixed_split',
           'random_split', 'camera_variant', 'evaluate_masks', 'summary_tables', 'main']

#: Largest id step inside one sequence.
MAX_GAP = 8
#: Camera variations, in table order.
VARIANTS = ('crop 4:3', 'resize 640x480', 'resize 1280x720', 'roll +5', 'roll -5',
            'hood cut 15%', 'dark', 'soft 2x')
#: Name of the fixed-average-mask row.
BASELINE = 'fixed mask (LOO)'
#: Methods the command knows.
METHODS = ('bending', 'forest', 'auto')
CLASS_SETS = ('path', 'strict')


# -- data ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class FlatFrame:
    """A frame of a flat folder: ``<stem>.jpg`` and ``<stem>_mask.png`` (labels 1, 2 = path)."""

    id: str
    image_path: Path
    truth_path: Path

    load_image = Frame.load_image

    def load_truth(self) -> Truth:
        """Read the label PNG: path = labels 1 and 2, nothing ignored."""
        labels = read_label_png(self.truth_path)
        return Truth(path=(labels == 1) | (labels == 2))


def open_frames(root: Path | str) -> list:
    """Frames of ``root``: a data set of :func:`open_dataset` or a flat ``*_mask.png`` folder."""
    root = Path(root)
    flat = sorted(root.glob('*_mask.png')) if root.is_dir() else []
    if flat:
        frames = []
        for m in flat:
            stem = m.name[:-len('_mask.png')]
            img = next((p for p in (root / f'{stem}.jpg', root / f'{stem}.png')
                        if p.is_file()), None)
            if img is not None:
                frames.append(FlatFrame(stem, img, m))
        if frames:
            return frames
    return list(open_dataset(root).frames)


def _number(frame_id: str) -> int | None:
    m = re.search(r'(\d+)$', frame_id)
    return int(m.group(1)) if m else None


def sequences_of(ids: Sequence[str], max_gap: int = MAX_GAP) -> np.ndarray:
    """Sequence index of every id: a new sequence starts where the id number jumps.

    Ids are taken in sorted order of their trailing number; a step above ``max_gap``
    (or an id without a number) starts a new sequence.

    Examples
    --------
    >>> sequences_of(['a000', 'a002', 'a004', 'a030', 'a032']).tolist()
    [0, 0, 0, 1, 1]
    """
    nums = [_number(i) for i in ids]
    order = sorted(range(len(ids)), key=lambda k: (nums[k] is None, nums[k] or 0, ids[k]))
    seq = np.zeros(len(ids), int)
    s, prev = 0, None
    for k in order:
        n = nums[k]
        if prev is not None and (n is None or prev is None or n - prev > max_gap):
            s += 1
        seq[k] = s
        prev = n
    return seq


def fixed_split(seq: np.ndarray) -> np.ndarray:
    """Return True for held-out frames: sequences with index 0, 3, 6, ... (``seq % 3 == 0``)."""
    return np.asarray(seq) % 3 == 0


def random_split(n: int, seed: int = 0) -> np.ndarray:
    """Return True for half A of a random halving of ``n`` frames (shuffled with ``seed``)."""
    a = np.zeros(n, bool)
    a[np.random.default_rng(seed).permutation(n)[:n // 2]] = True
    return a


# -- camera variations ----------------------------------------------------------------------

def camera_variant(name: str, shape: tuple[int, int]
                   ) -> tuple[Callable[[np.ndarray], np.ndarray],
                              Callable[[np.ndarray], np.ndarray]]:
    """Return the image and label transformations of camera variation ``name`` for ``shape``.

    Returns ``(image_fn, label_fn)``: ``image_fn`` turns an (H, W[, 3]) image of ``shape``
    into the changed camera's image (area / linear interpolation), ``label_fn`` carries a
    label or bool array of ``shape`` into the same frame by nearest neighbour; pixels that
    come from outside the original image are 0 (carry a ones array to find them).

    Raises
    ------
    ValueError
        For an unknown name.
    """
    h, w = shape
    if name == 'crop 4:3':
        cw, ch = min(w, int(round(h * 4 / 3))), min(h, int(round(w * 3 / 4)))
        x0, y0 = (w - cw) // 2, (h - ch) // 2
        def crop(a):  # noqa: E306
            return np.ascontiguousarray(a[y0:y0 + ch, x0:x0 + cw])
        return crop, crop
    if name.startswith('resize '):
        tw, th = (int(v) for v in name.split()[1].split('x'))
        interp = cv2.INTER_AREA if tw * th < w * h else cv2.INTER_LINEAR
        return (lambda a: cv2.resize(a, (tw, th), interpolation=interp),
                lambda a: cv2.resize(a.astype(np.uint8), (tw, th),
                                     interpolation=cv2.INTER_NEAREST))
    if name.startswith('roll '):
        m = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), float(name.split()[1]), 1.0)
        return (lambda a: cv2.warpAffine(a, m, (w, h), flags=cv2.INTER_LINEAR),
                lambda a: cv2.warpAffine(a.astype(np.uint8), m, (w, h),
                                         flags=cv2.INTER_NEAREST))
    if name.startswith('hood cut '):
        keep = h - int(round(h * float(name.split()[2].rstrip('%')) / 100.0))
        def cut(a):  # noqa: E306
            return np.ascontiguousarray(a[:keep])
        return cut, cut
    if name == 'dark':
        # the slope scorer's under-exposure (evaluation.degrade): the same pixels, 0.35 of
        # the light plus sensor noise; the noise's seed is fixed, so every run sees the same
        def dark(a):  # noqa: E306
            return DEGRADATIONS['dark'](a, np.random.default_rng(0)) if a.ndim == 3 else a
        return dark, lambda a: a
    if name == 'soft 2x':
        return (lambda a: DEGRADATIONS['soft'](a, np.random.default_rng(0)),
                lambda a: cv2.resize(a.astype(np.uint8), (2 * w, 2 * h),
                                     interpolation=cv2.INTER_NEAREST))
    raise ValueError(f'unknown camera variation {name!r}; known: {VARIANTS}')


# -- methods --------------------------------------------------------------------------------

def run_methods(image: np.ndarray, names: Sequence[str], config=None,
                exclude: np.ndarray | None = None) -> tuple[dict, dict]:
    """Run the pipeline methods ``names`` on ``image``: ``({name: result}, {name: ms})``.

    Each is ``understand(image, name, config)``; ``auto`` is run as such, not re-fused
    from the other two (with ``FusionConfig.share_lines`` its forest half reads the
    bending detection, so it is not the ``forest`` method's own result).  ``config`` is a
    :class:`~bendpath_ros.core.pipeline.PipelineConfig` (default: the defaults).
    ``exclude``: the static region of a stream, as ``understand(..., exclude=)`` takes it.
    """
    from bendpath_ros.core.pipeline import understand

    out, ms = {}, {}
    for n in names:
        t0 = time.perf_counter()
        out[n] = understand(image, method=n, config=config, exclude=exclude)
        ms[n] = (time.perf_counter() - t0) * 1e3
    return out, ms


def _path(labels: np.ndarray) -> np.ndarray:
    return (labels == 1) | (labels == 2)


def _cues(result) -> dict:
    """Return what a method's mask rests on (for calibrating the fusion weights)."""
    van = getattr(result, 'vanishing', None)
    d = result.details
    return {'vp': None if van is None else float(van.confidence),
            'boards': bool(d.get('board_planes')), 'no_path': bool(d.get('no_path')),
            'weights': list(d['weights']) if 'weights' in d else None}


def _c(pred, truth, ignore) -> list[int]:
    c = confusion(pred, truth, ignore)
    return [c.tp, c.fp, c.fn, c.tn]


def surface_counts(result, path: np.ndarray, ignore: np.ndarray | None) -> list[list]:
    """``[kind, confidence, on_path, scored]`` per path surface of ``result``.

    The path surfaces are those of :data:`~bendpath_ros.core.mask_calibration.PATH_KINDS`
    (the walkable ones; the truth of every data set labels the path).  ``scored``: the
    pixels of the surface's image polygon inside the image and not ignored; ``on_path``:
    those of them on the true path (the event of ``core.mask_calibration``'s surface
    probability is ``on_path >= SURFACE_EVENT_PRECISION * scored``).
    """
    from bendpath_ros.core.mask_calibration import PATH_KINDS

    out = []
    keep = np.ones(path.shape, bool) if ignore is None else ~ignore
    for s in result.surfaces:
        poly = np.asarray(s.polygon, dtype=np.float64)
        if s.kind not in PATH_KINDS or len(poly) < 3 or not np.all(np.isfinite(poly)):
            continue
        inside = np.zeros(path.shape, np.uint8)
        cv2.fillPoly(inside, [np.round(poly).astype(np.int32)], 1)
        inside = (inside > 0) & keep
        out.append([s.kind, float(s.confidence), int((inside & path).sum()), int(inside.sum())])
    return out


# -- the per-frame pass ---------------------------------------------------------------------

_STATE: dict = {}


def _streams() -> dict:
    """One static-region stream per camera variation (``''`` = the unmodified frames)."""
    from bendpath_ros.core.session import PerceptionSession, SessionConfig
    return {v: PerceptionSession(config=SessionConfig(method='forest'), understand=_no_call)
            for v in ('',) + tuple(_STATE['variants'])}


def _no_call(*args, **kwargs):
    raise AssertionError('the evaluation runs the methods itself')


def _record_sequence(indices: Sequence[int]) -> list[dict]:
    """Return the records of the frames ``indices`` (one sequence, id order) as a stream."""
    streams = _streams()
    return [{'index': i, **_record(i, streams, 0.1 * k)} for k, i in enumerate(indices)]


def _record(i: int, streams: dict | None = None, stamp: float = 0.0) -> dict:
    st = _STATE
    frame = st['frames'][i]
    image, truth = frame.load_image(), frame.load_truth()
    truths = {'path': truth.path, 'strict': truth.path_variant(True)}
    shape = truth.shape
    if image.shape[:2] != shape:
        image = cv2.resize(image, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)
    fixed = {cs: st['baselines'][cs].leave_one_out(truths[cs], truth.ignore)[0]
             for cs in CLASS_SETS}
    exclude = None if streams is None else streams[''].static_mask(image, stamp)
    results, ms = run_methods(image, st['methods'], st['config'], exclude)
    preds = {n: _path(np.asarray(r.mask)) for n, r in results.items()}
    rec = {'id': frame.id, 'no_trail': not bool(truth.path.any()), 'ms': ms,
           'static': 0.0 if exclude is None else float(exclude.mean()),
           'confidence': {n: float(r.confidence) for n, r in results.items()},
           'flagged': {n: not bool(p.any()) for n, p in preds.items()},
           'cues': {n: _cues(r) for n, r in results.items()},
           'surfaces': {n: surface_counts(r, truth.path, truth.ignore)
                        for n, r in results.items()},
           'orig': {}, 'variants': {}}
    for n, p in preds.items():
        rec['orig'][n] = {cs: _c(p, truths[cs], truth.ignore) for cs in CLASS_SETS}
    rec['orig'][BASELINE] = {cs: _c(fixed[cs], truths[cs], truth.ignore) for cs in CLASS_SETS}
    for v in st['variants']:
        image_fn, label_fn = camera_variant(v, shape)
        img_v = image_fn(image)
        outside = label_fn(np.ones(shape, np.uint8)) == 0
        ign = outside if truth.ignore is None else (outside | (label_fn(truth.ignore) > 0))
        tv = {cs: label_fn(t) > 0 for cs, t in truths.items()}
        ex_v = None if streams is None else streams[v].static_mask(img_v, stamp)
        res_v, ms_v = run_methods(img_v, st['methods'], st['config'], ex_v)
        rv = {}
        for n, r in res_v.items():
            p_v = _path(np.asarray(r.mask))
            p_ref = label_fn(preds[n]) > 0
            rv[n] = {'flagged': not bool(p_v.any()), 'ms': ms_v[n],
                     'confidence': float(r.confidence),
                     **{cs: [_c(p_v, tv[cs], ign), _c(p_ref, tv[cs], ign)]
                        for cs in CLASS_SETS}}
        vshape = img_v.shape[:2]
        rv[BASELINE] = {cs: [_c(cv2.resize(fixed[cs].astype(np.uint8), vshape[::-1],
                                           interpolation=cv2.INTER_NEAREST) > 0,
                                tv[cs], ign),
                             _c(label_fn(fixed[cs]) > 0, tv[cs], ign)] for cs in CLASS_SETS}
        rec['variants'][v] = rv
    return rec


def evaluate_masks(frames: Sequence, methods: Sequence[str], variants: Sequence[str] = VARIANTS,
                   jobs: int = 1, select: np.ndarray | None = None,
                   progress: Callable[[int, int], None] | None = None, config=None,
                   stream: bool = False) -> dict:
    """Run every measurement on ``frames``; returns the JSON-serialisable per-frame records.

    Parameters
    ----------
    frames : sequence of frames (``id``, ``load_image()``, ``load_truth()``)
    methods : names among :data:`METHODS`
    variants : names among :data:`VARIANTS`
    jobs : worker processes (fork); 1 runs here
    select : (N,) bool, optional
        Frames to run (the others are only used for the fixed mask and the sequences).
    config : PipelineConfig, optional
        The configuration every method runs with (default: the defaults).
    stream : bool
        Play every sequence (its selected frames in id order, 0.1 s apart) as a stream of
        a :class:`~bendpath_ros.core.session.PerceptionSession`: its static region (a hood
        seen over the frames) is excluded as in a live stream; every camera variation is a
        stream of its own.  False: every frame on its own (a single image).

    Returns
    -------
    dict
        ``{'methods', 'variants', 'ids', 'sequence', 'held_out', 'random_a', 'records'}``;
        ``records`` holds the selected frames only (``index`` into ``ids``).
    """
    for m in methods:
        if m not in METHODS:
            raise ValueError(f'unknown method {m!r}; known: {METHODS}')
    for v in variants:
        camera_variant(v, (16, 16))
    ids = [f.id for f in frames]
    seq = sequences_of(ids)
    accs = {cs: AverageAccumulator() for cs in CLASS_SETS}
    for f in frames:
        t = f.load_truth()
        accs['path'].add(t.path, t.ignore)
        accs['strict'].add(t.path_variant(True), t.ignore)
    _STATE.clear()
    _STATE.update(frames=list(frames), methods=tuple(methods), variants=tuple(variants),
                  config=config,
                  baselines={cs: a.finish() for cs, a in accs.items()})
    todo = [i for i in range(len(frames)) if select is None or select[i]]
    records = []
    try:
        if stream:
            groups = [[i for i in sorted(todo, key=lambda k: (_number(ids[k]) or 0, ids[k]))
                       if seq[i] == s] for s in sorted(set(seq[todo].tolist()))]
            groups.sort(key=len, reverse=True)          # the longest first: balanced jobs
            pool = multiprocessing.get_context('fork').Pool(jobs) if jobs > 1 else None
            try:
                mapped = pool.imap_unordered(_record_sequence, groups) if pool else \
                    map(_record_sequence, groups)
                for recs in mapped:
                    records.extend(recs)
                    if progress:
                        progress(len(records), len(todo))
            finally:
                if pool:
                    pool.close()
                    pool.join()
            records.sort(key=lambda r: r['index'])
        elif jobs <= 1:
            for i in todo:
                records.append({'index': i, **_record(i)})
                if progress:
                    progress(len(records), len(todo))
        else:
            with multiprocessing.get_context('fork').Pool(jobs) as pool:
                for i, r in zip(todo, pool.imap(_record, todo, chunksize=2), strict=True):
                    records.append({'index': i, **r})
                    if progress:
                        progress(len(records), len(todo))
    finally:
        _STATE.clear()
    return {'methods': list(methods), 'variants': list(variants), 'ids': ids,
            'sequence': seq.tolist(), 'held_out': fixed_split(seq).tolist(),
            'random_a': random_split(len(ids)).tolist(), 'records': records}


# -- tables ---------------------------------------------------------------------------------

def _iou(counts: list[list[int]]) -> float:
    if not counts:
        return float('nan')
    tp, fp, fn = np.asarray(counts, np.int64).reshape(-1, 4)[:, :3].sum(axis=0)
    return float(tp / (tp + fp + fn)) if tp + fp + fn else float('nan')


def split_rows(data: dict) -> dict:
    """Score every split.

    Returns ``{split: {row: {'path', 'strict', 'n'}}}`` dataset IoUs for every split.
    """
    recs = data['records']
    held = np.array(data['held_out'], bool)
    ra = np.array(data['random_a'], bool)
    splits = {'all': lambda i: True}
    if len(set(data['sequence'])) >= 3:
        splits['development seq.'] = lambda i: not held[i]
        splits['held-out seq.'] = lambda i: bool(held[i])
    splits['random half A'] = lambda i: bool(ra[i])
    splits['random half B'] = lambda i: not ra[i]
    rows = list(data['methods']) + [BASELINE]
    out = {}
    for s, sel in splits.items():
        rs = [r for r in recs if sel(r['index'])]
        out[s] = {row: {'n': len(rs), **{cs: _iou([r['orig'][row][cs] for r in rs])
                                          for cs in CLASS_SETS}} for row in rows}
    return out


def variant_rows(data: dict) -> dict:
    """Score every variation.

    Returns ``{variant: {row: {cs: (changed IoU, unmodified IoU)}}}`` over all records.
    """
    out = {}
    rows = list(data['methods']) + [BASELINE]
    for v in data['variants']:
        out[v] = {row: {cs: (_iou([r['variants'][v][row][cs][0] for r in data['records']]),
                             _iou([r['variants'][v][row][cs][1] for r in data['records']]))
                        for cs in CLASS_SETS} for row in rows}
    return out


def no_path_rows(data: dict) -> dict:
    """Score the no-path flag.

    Returns ``{method: {'tp', 'fp', 'fn', 'tn', 'precision', 'recall', 'flag_rate_trail'}}``.
    """
    out = {}
    for m in data['methods']:
        pos = np.array([r['no_trail'] for r in data['records']], bool)
        flag = np.array([r['flagged'][m] for r in data['records']], bool)
        tp, fp = int((pos & flag).sum()), int((~pos & flag).sum())
        fn, tn = int((pos & ~flag).sum()), int((~pos & ~flag).sum())
        out[m] = {'tp': tp, 'fp': fp, 'fn': fn, 'tn': tn,
                  'precision': tp / (tp + fp) if tp + fp else float('nan'),
                  'recall': tp / (tp + fn) if tp + fn else float('nan'),
                  'flag_rate_trail': fp / (fp + tn) if fp + tn else float('nan')}
    return out


def _f(x: float) -> str:
    return '  -  ' if x != x else f'{x:.3f}'


def summary_tables(data: dict) -> str:
    """Format the three measurements as markdown tables."""
    lines = ['## (a) splits: dataset IoU, path / strict (label 1)', '',
             '| split | n | ' + ' | '.join(list(data['methods']) + [BASELINE]) + ' |',
             '|---|---|' + '---|' * (len(data['methods']) + 1)]
    for s, rows in split_rows(data).items():
        n = next(iter(rows.values()))['n']
        lines.append(f'| {s} | {n} | ' + ' | '.join(
            f"{_f(v['path'])} / {_f(v['strict'])}" for v in rows.values()) + ' |')
    if data['variants']:
        lines += ['', '## (b) camera variations: path IoU changed / unmodified on the common '
                  'pixels (strict in brackets)', '',
                  '| variation | ' + ' | '.join(list(data['methods']) + [BASELINE]) + ' |',
                  '|---|' + '---|' * (len(data['methods']) + 1)]
        for v, rows in variant_rows(data).items():
            lines.append(f'| {v} | ' + ' | '.join(
                f"{_f(x['path'][0])} / {_f(x['path'][1])} ({_f(x['strict'][0])} / "
                f"{_f(x['strict'][1])})" for x in rows.values()) + ' |')
    lines += ['', '## (c) no-path decision (positives: frames without a path pixel in the '
              'truth)', '', '| method | flagged no-path / no-path frames (recall) | '
              'precision | trail frames flagged |', '|---|---|---|---|']
    for m, r in no_path_rows(data).items():
        lines.append(f"| {m} | {r['tp']} / {r['tp'] + r['fn']} ({_f(r['recall'])}) | "
                     f"{_f(r['precision'])} | {r['fp']} / {r['fp'] + r['tn']} "
                     f"({_f(r['flag_rate_trail'])}) |")
    n_pos = sum(r['no_trail'] for r in data['records'])
    lines.append(f'| {BASELINE} | 0 / {n_pos} (0.000) |   -   | 0 |')
    ms = {m: float(np.median([r['ms'][m] for r in data['records']])) for m in data['methods']}
    lines += ['', 'median ms per unmodified frame: ' + ', '.join(
        f'{m} {v:.1f}' for m, v in ms.items())]
    static = [r.get('static', 0.0) for r in data['records']]
    if any(static):
        lines.append(f'frames with a static region excluded: {sum(x > 0 for x in static)} / '
                     f'{len(static)} (mean share of the frame {np.mean(static):.3f})')
    return '\n'.join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('data', help='data set folder')
    ap.add_argument('--method', default='all', choices=METHODS + ('all',))
    ap.add_argument('--jobs', type=int, default=1)
    ap.add_argument('--frames', default='all', choices=('all', 'dev', 'held-out'),
                    help='run only the development or held-out sequences (default all)')
    ap.add_argument('--variants', default='all',
                    help=("'all', 'none' or comma-separated names of "
                          + ', '.join(VARIANTS)).replace('%', '%%'))  # argparse formats help
    ap.add_argument('--limit', type=int, help='every k-th frame so that about N frames run')
    ap.add_argument('--json', metavar='OUT', help='write the per-frame records')
    ap.add_argument('--stream', action='store_true',
                    help='play every sequence in id order as a stream (static region on)')
    from bendpath_ros.cli.segment import add_pipeline_config_argument
    add_pipeline_config_argument(ap)
    args = ap.parse_args(argv)
    try:
        frames = open_frames(args.data)
    except ValueError as exc:
        print(f'mask_robustness: {exc}', file=sys.stderr)
        return 2
    methods = METHODS if args.method == 'all' else (args.method,)
    variants = (VARIANTS if args.variants == 'all' else () if args.variants == 'none'
                else tuple(v.strip() for v in args.variants.split(',')))
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        print(f'mask_robustness: unknown camera variation(s) {unknown}; known: '
              f"{', '.join(VARIANTS)}", file=sys.stderr)
        return 2
    held = fixed_split(sequences_of([f.id for f in frames]))
    select = {'all': np.ones(len(frames), bool), 'dev': ~held, 'held-out': held}[args.frames]
    if args.limit:
        idx = np.flatnonzero(select)
        keep = idx[::max(1, int(np.ceil(len(idx) / args.limit)))]
        select = np.zeros(len(frames), bool)
        select[keep] = True

    def progress(done, total):
        if done == total or done % 50 == 0:
            print(f'  {done}/{total} frames', file=sys.stderr)

    t0 = time.perf_counter()
    data = evaluate_masks(frames, methods, variants, jobs=args.jobs, select=select,
                          progress=progress, stream=args.stream, config=args.pipeline_config)
    print(f'# mask robustness: {args.data} ({len(data["records"])} frames, '
          f'{time.perf_counter() - t0:.0f} s)\n')
    print(summary_tables(data))
    if args.json:
        Path(args.json).write_text(json.dumps(data))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
