"""Score segmentation methods on a ground-truth data set, baselines in the same run.

One pass accumulates the fixed-average-mask baselines from the truths
(:mod:`bendpath_ros.evaluation.baselines`); a second pass runs every method on every frame
and scores it, the in-sample and leave-one-out average masks and the bottom trapezoid
against the truth at the truth's resolution.  Methods are callables ``image -> result``
where the result is a :class:`~bendpath_ros.core.types.SceneUnderstanding` (or anything
with ``.mask`` and optionally ``.slope_rad`` / ``.motion``) or a bare ``(H, W)`` label
mask; the method resizes the image to its processing size itself.

Class sets (label ids of ``design.md`` in the prediction): ``path`` = {1, 2} against the
data set's path truth; ``path_strict`` = {1, 2} against the strict truth (ycor label 1);
``side`` = {3, 4} where the truth has sides (generated data: fence material);
``side_surface`` = {3, 4} against the fence surfaces (generated data: the vertical side
planes, see-through parts included).
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from bendpath_ros.core.slope import motion_for_slope
from bendpath_ros.evaluation.baselines import AverageAccumulator, AverageMask, trapezoid_mask
from bendpath_ros.evaluation.datasets import Dataset, Truth
from bendpath_ros.evaluation.metrics import Confusion, Summary, confusion, summarise

__all__ = ['evaluate', 'EvalResult', 'slope_report', 'BASELINE_ROWS', 'CLASS_IDS',
           'SLOPE_BINS_DEG']

#: Predicted label ids of each class set.
CLASS_IDS = {'path': (1, 2), 'path_strict': (1, 2), 'side': (3, 4), 'side_surface': (3, 4)}
#: Names of the baseline rows, in table order.
BASELINE_ROWS = ('average mask (in-sample)', 'average mask (leave-one-out)',
                 'bottom trapezoid')
#: Ranges of |true slope| (degrees) of the slope report.
SLOPE_BINS_DEG = (0.0, 1.0, 3.0, 6.0, 9.0, math.inf)

MethodFn = Callable[[np.ndarray], object]


@dataclass(frozen=True)
class EvalResult:
    """Everything one evaluation run measured.

    Attributes
    ----------
    dataset : Dataset
    methods : tuple of str
    class_sets : tuple of str
    rows : tuple of str
        Methods then :data:`BASELINE_ROWS`.
    frames : tuple of dict
        Per frame: ``id``, ``scores[row][class_set] -> Confusion``, ``slope_true``,
        ``slope_pred[method]``, ``motion_pred[method]``, ``ms[method]``, ``errors``.
    summaries : mapping (row, class_set) -> Summary
    baselines : mapping class_set -> AverageMask
    seconds : float
        Wall time of the run.
    """

    dataset: Dataset
    methods: tuple[str, ...]
    class_sets: tuple[str, ...]
    rows: tuple[str, ...]
    frames: tuple[dict, ...]
    summaries: Mapping[tuple[str, str], Summary]
    baselines: Mapping[str, AverageMask]
    seconds: float
    slope: Mapping[str, dict] = field(default_factory=dict)

    @property
    def n_errors(self) -> int:
        """Number of (frame, method) runs that raised."""
        return sum(len(f['errors']) for f in self.frames)


def _class_truth(truth: Truth, class_set: str) -> np.ndarray:
    if class_set == 'side':
        return truth.side
    if class_set == 'side_surface':
        return truth.side_surface
    return truth.path_variant(class_set == 'path_strict')


def _labels_of(result, shape: tuple[int, int]) -> np.ndarray:
    mask = result if isinstance(result, np.ndarray) else result.mask
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f'method returned a mask of shape {mask.shape}, expected (H, W)')
    if mask.shape != tuple(shape):
        mask = cv2.resize(mask.astype(np.uint8), (shape[1], shape[0]),
                          interpolation=cv2.INTER_NEAREST)
    return mask


# state shared with worker processes (set before the pool forks)
_STATE: dict = {}


def _score_frame(i: int) -> dict:
    st = _STATE
    frame = st['dataset'].frames[i]
    truth = frame.load_truth()
    image = frame.load_image()
    shape = truth.shape
    scores: dict[str, dict[str, Confusion]] = {}
    slope_pred, motion_pred, ms, errors = {}, {}, {}, {}
    for name, fn in st['methods'].items():
        t0 = time.perf_counter()
        try:
            result = fn(image)
            labels = _labels_of(result, shape)
        except Exception as exc:  # a failing method is scored as an empty mask, reported
            errors[name] = f'{type(exc).__name__}: {exc}'
            result, labels = None, np.zeros(shape, np.uint8)
        ms[name] = (time.perf_counter() - t0) * 1e3
        slope = getattr(result, 'slope_rad', None)
        slope_pred[name] = None if slope is None else float(slope)
        motion = getattr(result, 'motion', None)
        motion_pred[name] = motion if motion is not None else motion_for_slope(slope)
        scores[name] = {cs: confusion(np.isin(labels, CLASS_IDS[cs]), _class_truth(truth, cs),
                                      truth.ignore)
                        for cs in st['class_sets']}
    trap = trapezoid_mask(shape)
    rows = {r: {} for r in BASELINE_ROWS}
    loo_tau = {}
    for cs in st['class_sets']:
        t = _class_truth(truth, cs)
        base: AverageMask = st['baselines'][cs]
        key = (cs, shape)
        if key not in st['mask_cache']:
            st['mask_cache'][key] = base.mask(shape)
        rows[BASELINE_ROWS[0]][cs] = confusion(st['mask_cache'][key], t, truth.ignore)
        loo, loo_tau[cs] = base.leave_one_out(t, truth.ignore)
        rows[BASELINE_ROWS[1]][cs] = confusion(loo, t, truth.ignore)
        rows[BASELINE_ROWS[2]][cs] = confusion(trap if cs.startswith('path')
                                               else np.zeros_like(t), t, truth.ignore)
    scores.update(rows)
    return {'id': frame.id, 'shape': list(shape), 'scores': scores,
            'slope_true': truth.slope_rad, 'slope_pred': slope_pred,
            'motion_pred': motion_pred, 'ms': ms, 'errors': errors, 'loo_threshold': loo_tau}


def evaluate(dataset: Dataset, methods: Mapping[str, MethodFn], *, jobs: int = 1,
             variants: Sequence[str] = ('path', 'path_strict'),
             progress: Callable[[int, int], None] | None = None) -> EvalResult:
    """Run and score ``methods`` and the baselines on every frame of ``dataset``.

    Parameters
    ----------
    dataset : Dataset
    methods : mapping name -> callable(image (H, W, 3) uint8 BGR) -> result or mask
    jobs : int
        Worker processes (fork); 1 runs in this process.
    variants : sequence of ``'path'`` / ``'path_strict'``
        Path variants to score; ``path_strict`` only where the data set has it.  ``side``
        is added when the data set has side truth.
    progress : callable(done, total), optional

    Returns
    -------
    EvalResult

    Raises
    ------
    ValueError
        For an empty data set, bad arguments, or a frame whose image or truth cannot be
        read (the message names the file).

    Notes
    -----
    A method's mask of another size than the truth is resized (nearest) to the truth; a
    method that raises on a frame is scored as an all-0 mask there and the error recorded.
    """
    if not dataset.frames:
        raise ValueError(f'{dataset.root}: no frames to evaluate')
    if jobs < 1:
        raise ValueError(f'jobs must be >= 1, got {jobs}')
    clash = set(methods) & set(BASELINE_ROWS)
    if clash or not methods:
        raise ValueError(f'method names must be given and differ from the baseline rows '
                         f'{BASELINE_ROWS}; got {list(methods)}')
    t_start = time.perf_counter()
    class_sets = [v for v in variants if v == 'path' or (v == 'path_strict'
                                                          and dataset.has_strict)]
    if not class_sets:
        raise ValueError(f'no path variant to score among {list(variants)}')
    if dataset.has_side:
        class_sets.append('side')
    if dataset.has_side_surface:
        class_sets.append('side_surface')
    # pass 1: the average masks (truths only)
    accs = {cs: AverageAccumulator() for cs in class_sets}
    for f in dataset.frames:
        t = f.load_truth()
        for cs, acc in accs.items():
            acc.add(_class_truth(t, cs), t.ignore)
    baselines = {cs: acc.finish() for cs, acc in accs.items()}
    _STATE.clear()
    _STATE.update(dataset=dataset, methods=dict(methods), class_sets=tuple(class_sets),
                  baselines=baselines, mask_cache={})
    n = len(dataset.frames)
    frames: list[dict] = []
    try:
        if jobs == 1:
            for i in range(n):
                frames.append(_score_frame(i))
                if progress:
                    progress(i + 1, n)
        else:
            ctx = multiprocessing.get_context('fork')
            with ctx.Pool(jobs) as pool:
                for res in pool.imap(_score_frame, range(n), chunksize=4):
                    frames.append(res)
                    if progress:
                        progress(len(frames), n)
    finally:
        _STATE.clear()
    rows = tuple(methods) + BASELINE_ROWS
    summaries = {(r, cs): summarise([f['scores'][r][cs] for f in frames])
                 for r in rows for cs in class_sets}
    slope = slope_report(frames, tuple(methods)) if dataset.has_slope else {}
    return EvalResult(dataset=dataset, methods=tuple(methods), class_sets=tuple(class_sets),
                      rows=rows, frames=tuple(frames), summaries=summaries,
                      baselines=baselines, seconds=time.perf_counter() - t_start,
                      slope=slope)


def slope_report(frames: Sequence[dict], methods: Sequence[str],
                 bins_deg: Sequence[float] = SLOPE_BINS_DEG) -> dict:
    """Slope-sign / Table 3 motion accuracy and |slope error| by range of |true slope|.

    A frame without a predicted slope counts as wrong in the accuracies and is left out of
    the errors (``n_none`` counts it).  The true motion is ``motion_for_slope`` of the true
    slope (same dead band as the pipeline's default).

    Returns
    -------
    dict
        ``{method: {'sign_acc_over_3deg', 'motion_acc', 'median_abs_err_deg', 'n',
        'by_range': [{'range_deg', 'n', 'n_none', 'sign_acc', 'motion_acc',
        'median_abs_err_deg'}, ...]}}``; ``sign_acc`` is None in the range starting at 0
        (a flat truth has no sign).
    """
    true = np.array([np.nan if f['slope_true'] is None else f['slope_true'] for f in frames])
    keep = np.isfinite(true)
    out = {}
    for m in methods:
        pred = np.array([np.nan if f['slope_pred'].get(m) is None else f['slope_pred'][m]
                         for f in frames])
        mot_p = np.array([str(f['motion_pred'].get(m)) for f in frames])
        mot_t = np.array([str(motion_for_slope(t)) if np.isfinite(t) else 'None'
                          for t in true])
        err = np.degrees(np.abs(pred - true))
        sign_ok = np.sign(pred) == np.sign(true)
        abs_deg = np.degrees(np.abs(true))

        ctx = (pred, err, sign_ok, mot_p, mot_t)
        by_range = []
        for lo, hi in zip(bins_deg[:-1], bins_deg[1:], strict=True):
            sel = keep & (abs_deg >= lo) & (abs_deg < hi)
            by_range.append({'range_deg': [lo, None if math.isinf(hi) else hi],
                             **_slope_stats(ctx, sel, with_sign=lo > 0)})
        over3 = _slope_stats(ctx, keep & (abs_deg > 3.0))
        overall = _slope_stats(ctx, keep, with_sign=False)
        out[m] = {'n': overall['n'], 'sign_acc_over_3deg': over3['sign_acc'],
                  'n_over_3deg': over3['n'], 'motion_acc': overall['motion_acc'],
                  'median_abs_err_deg': overall['median_abs_err_deg'], 'by_range': by_range}
    return out


def _slope_stats(ctx, sel: np.ndarray, with_sign: bool = True) -> dict:
    pred, err, sign_ok, mot_p, mot_t = ctx
    n_sel = int(sel.sum())
    e = err[sel & np.isfinite(pred)]
    return {'n': n_sel, 'n_none': int((sel & ~np.isfinite(pred)).sum()),
            'sign_acc': float(sign_ok[sel].mean()) if n_sel and with_sign else None,
            'motion_acc': float((mot_p[sel] == mot_t[sel]).mean()) if n_sel else None,
            'median_abs_err_deg': float(np.median(e)) if e.size else None}
