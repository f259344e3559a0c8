"""Pixel confusion counts and the scores of the seed papers.

The bending paper (000, Tables 4-5) scores ``error = (FP + FN) / (TP + FP + FN)`` for the
pathway and the side structures; the forest-road paper (001, Table 2) scores
``IoU = TP / (TP + FP + FN)``.  Note that ``error == 1 - IoU`` exactly: both are reported
because each paper uses one.  F1 = 2 TP / (2 TP + FP + FN).

Two aggregations over a data set:

- *dataset-level*: the counts of all frames are summed, then the score is taken;
- *per-image mean*: the score of every frame, then the mean.  A frame with
  ``TP + FP + FN == 0`` (no path in the truth and none predicted) has no defined IoU; it is
  left out of the per-image mean (and counted in ``n_undefined``) rather than scored 1.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ['Confusion', 'confusion', 'label_confusion', 'Summary', 'summarise']


@dataclass(frozen=True)
class Confusion:
    """Pixel counts of one class set in one frame (or summed over frames).

    Attributes
    ----------
    tp, fp, fn, tn : int
        True / false positives, false negatives, true negatives among the scored
        (non-ignored) pixels.
    """

    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0

    def __add__(self, other: Confusion) -> Confusion:
        return Confusion(self.tp + other.tp, self.fp + other.fp, self.fn + other.fn,
                         self.tn + other.tn)

    @property
    def union(self) -> int:
        """``TP + FP + FN``."""
        return self.tp + self.fp + self.fn

    @property
    def iou(self) -> float:
        """``TP / (TP + FP + FN)``; nan when the union is empty."""
        return self.tp / self.union if self.union else float('nan')

    @property
    def error(self) -> float:
        """The bending paper's ``(FP + FN) / (TP + FP + FN)``; nan when undefined."""
        return (self.fp + self.fn) / self.union if self.union else float('nan')

    @property
    def f1(self) -> float:
        """``2 TP / (2 TP + FP + FN)``; nan when undefined."""
        d = 2 * self.tp + self.fp + self.fn
        return 2 * self.tp / d if d else float('nan')

    @property
    def precision(self) -> float:
        """``TP / (TP + FP)``; nan when nothing was predicted."""
        d = self.tp + self.fp
        return self.tp / d if d else float('nan')

    @property
    def recall(self) -> float:
        """``TP / (TP + FN)``; nan when the truth is empty."""
        d = self.tp + self.fn
        return self.tp / d if d else float('nan')

    def as_dict(self) -> dict:
        """Return counts and scores as plain JSON-serialisable values (nan -> None)."""
        def clean(v):
            return None if v != v else float(v)
        return {'tp': self.tp, 'fp': self.fp, 'fn': self.fn, 'tn': self.tn,
                'iou': clean(self.iou), 'error': clean(self.error), 'f1': clean(self.f1)}


def confusion(pred: np.ndarray, truth: np.ndarray, ignore: np.ndarray | None = None
              ) -> Confusion:
    """Count TP / FP / FN / TN of a boolean prediction against a boolean truth.

    Parameters
    ----------
    pred, truth : (H, W) bool arrays
        Pixels predicted / truly in the class set.
    ignore : (H, W) bool array, optional
        Pixels left out of every count (e.g. void / ego-vehicle, label 0 of ycor).

    Returns
    -------
    Confusion

    Examples
    --------
    >>> import numpy as np
    >>> confusion(np.array([[1, 1, 0]], bool), np.array([[1, 0, 1]], bool))
    Confusion(tp=1, fp=1, fn=1, tn=0)
    """
    pred = np.asarray(pred, bool)
    truth = np.asarray(truth, bool)
    if pred.shape != truth.shape:
        raise ValueError(f'prediction shape {pred.shape} != truth shape {truth.shape}')
    if ignore is not None:
        ignore = np.asarray(ignore, bool)
        if ignore.shape != truth.shape:
            raise ValueError(f'ignore shape {ignore.shape} != truth shape {truth.shape}')
        keep = ~ignore
        pred = pred & keep
        truth_k = truth & keep
        n = int(np.count_nonzero(keep))
    else:
        truth_k = truth
        n = truth.size
    tp = int(np.count_nonzero(pred & truth_k))
    p = int(np.count_nonzero(pred))
    t = int(np.count_nonzero(truth_k))
    return Confusion(tp=tp, fp=p - tp, fn=t - tp, tn=n - p - t + tp)


def label_confusion(pred_labels: np.ndarray, truth_labels: np.ndarray,
                    class_ids: Iterable[int], ignore_ids: Iterable[int] = ()) -> Confusion:
    """Confusion of a class set between two label masks (e.g. path = ``{1, 2}``).

    Parameters
    ----------
    pred_labels, truth_labels : (H, W) integer arrays
    class_ids : iterable of int
        Labels that form the class set, in both masks.
    ignore_ids : iterable of int
        Truth labels whose pixels are not scored.
    """
    ids = list(class_ids)
    ign = list(ignore_ids)
    ignore = np.isin(truth_labels, ign) if ign else None
    return confusion(np.isin(pred_labels, ids), np.isin(truth_labels, ids), ignore)


@dataclass(frozen=True)
class Summary:
    """Scores of one method over a data set (see the module docstring).

    Attributes
    ----------
    n_frames : int
    n_undefined : int
        Frames with an empty union, left out of the per-image means.
    total : Confusion
        Summed counts.
    dataset_iou, dataset_error, dataset_f1 : float
    mean_iou, mean_error, mean_f1 : float
        Per-image means over the frames with a defined score.
    median_iou : float
    """

    n_frames: int
    n_undefined: int
    total: Confusion
    dataset_iou: float
    dataset_error: float
    dataset_f1: float
    mean_iou: float
    mean_error: float
    mean_f1: float
    median_iou: float

    def as_dict(self) -> dict:
        """Return a JSON-serialisable view (nan -> None)."""
        out = {}
        for k, v in self.__dict__.items():
            if isinstance(v, Confusion):
                out[k] = v.as_dict()
            elif isinstance(v, float):
                out[k] = None if v != v else v
            else:
                out[k] = v
        return out


def _nanmean(a: np.ndarray) -> float:
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float('nan')


def summarise(per_frame: Sequence[Confusion]) -> Summary:
    """Dataset-level and per-image-mean scores of per-frame confusions.

    Examples
    --------
    >>> s = summarise([Confusion(tp=3, fp=1), Confusion(tp=1, fn=3)])
    >>> s.dataset_iou, s.mean_iou
    (0.5, 0.5)
    """
    counts = np.array([[c.tp, c.fp, c.fn, c.tn] for c in per_frame], np.int64).reshape(-1, 4)
    tp, fp, fn, tn = counts.sum(axis=0) if len(counts) else (0, 0, 0, 0)
    total = Confusion(int(tp), int(fp), int(fn), int(tn))
    union = counts[:, 0] + counts[:, 1] + counts[:, 2]
    defined = union > 0
    with np.errstate(divide='ignore', invalid='ignore'):
        iou = np.where(defined, counts[:, 0] / union, np.nan)
        f1 = np.where(defined, 2 * counts[:, 0] / (union + counts[:, 0]), np.nan)
    fin = iou[np.isfinite(iou)]
    return Summary(
        n_frames=len(counts), n_undefined=int((~defined).sum()), total=total,
        dataset_iou=total.iou, dataset_error=total.error, dataset_f1=total.f1,
        mean_iou=_nanmean(iou), mean_error=_nanmean(1.0 - iou), mean_f1=_nanmean(f1),
        median_iou=float(np.median(fin)) if fin.size else float('nan'))
