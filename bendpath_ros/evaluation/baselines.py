"""Training-free reference masks every score is reported beside.

- **Fixed average mask** (``shared/data/README.md``): the per-pixel fraction of frames in
  which the pixel is path (ignored pixels not counted), thresholded.  It knows where paths
  usually are in *this* data set, so it is a strong baseline, not a straw man:

  * the threshold is the one that maximises the baseline's own in-sample dataset IoU,
    found exactly from the accumulated sums over a grid of thresholds
    (:func:`best_threshold`);
  * *in-sample* uses the average of all frames, the scored frame included;
  * *leave-one-out* (LOO) scores every frame with the average of the **other** frames,
    thresholded at the threshold best for those other frames, which is what a fixed mask
    achieves on a frame it has not seen.

- **Bottom trapezoid**: a fixed, untuned geometric prior -- the path is the trapezoid from
  the bottom corners region (x in [0.1, 0.9] W at the bottom row) narrowing to
  x in [0.4, 0.6] W at half the image height.

Masks of another resolution than the first frame's are resized (nearest) onto its grid to
be averaged, and the average is resized back (linear, then thresholded) to score them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ['AverageMask', 'AverageAccumulator', 'average_mask', 'best_threshold', 'trapezoid_mask',
           'THRESHOLD_GRID']

#: Thresholds tried for the average mask (fractions of frames).
THRESHOLD_GRID = np.round(np.arange(0.02, 0.99, 0.02), 2)


def _to_grid(a: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    if a.shape == shape:
        return a
    return cv2.resize(a.astype(np.uint8), (shape[1], shape[0]),
                      interpolation=cv2.INTER_NEAREST).astype(bool)


def _fit(avg: np.ndarray, shape: tuple[int, int], tau: float) -> np.ndarray:
    """Threshold an average mask (resized linearly to ``shape`` first when needed)."""
    if avg.shape != tuple(shape):
        avg = cv2.resize(avg.astype(np.float32), (shape[1], shape[0]),
                         interpolation=cv2.INTER_LINEAR)
    return avg >= tau - 1e-12


def best_threshold(pos: np.ndarray, count: np.ndarray, grid=THRESHOLD_GRID
                   ) -> tuple[float, float]:
    """Threshold of the average mask with the best in-sample dataset IoU.

    For a threshold ``tau`` the fixed mask is ``A >= tau`` with ``A = pos / count``; summed
    over the frames, ``TP = sum(pos[A >= tau])``, ``FP = sum((count - pos)[A >= tau])`` and
    ``FN = sum(pos[A < tau])`` -- exact, without another pass over the frames.

    Parameters
    ----------
    pos : (H, W) float
        Number of frames in which the pixel is positive (and not ignored).
    count : (H, W) float
        Number of frames in which the pixel is not ignored.
    grid : (K,) float
        Thresholds tried.

    Returns
    -------
    (tau, iou) : the best threshold (the smallest among ties) and its dataset IoU.

    Notes
    -----
    Computed with one ``searchsorted`` and two weighted ``bincount`` over the pixels, so it
    is cheap enough to run again for every leave-one-out frame.
    """
    grid = np.asarray(grid, float)
    with np.errstate(divide='ignore', invalid='ignore'):
        avg = np.where(count > 0, pos / count, 0.0).ravel()
    # k = number of thresholds a pixel passes (avg >= tau - 1e-12, as in AverageMask._fit);
    # it is positive for the thresholds tau_j with j < k
    k = np.searchsorted(grid - 1e-12, avg, side='right')
    bins = grid.size + 1
    bpos = np.bincount(k, weights=pos.ravel(), minlength=bins)
    bneg = np.bincount(k, weights=(count - pos).ravel(), minlength=bins)
    above_pos = np.cumsum(bpos[::-1])[::-1]  # sum over k' >= k
    above_neg = np.cumsum(bneg[::-1])[::-1]
    tp = above_pos[1:]
    fp = above_neg[1:]
    fn = above_pos[0] - tp
    with np.errstate(divide='ignore', invalid='ignore'):
        iou = np.where(tp + fp + fn > 0, tp / (tp + fp + fn), 0.0)
    j = int(np.argmax(iou))
    return float(grid[j]), float(iou[j])


@dataclass(frozen=True)
class AverageMask:
    """The accumulated fixed-average-mask baseline of one class set.

    Attributes
    ----------
    pos, count : (H, W) float64
        See :func:`best_threshold`.
    n_frames : int
    threshold : float
        Chosen by :func:`best_threshold`.
    in_sample_iou : float
        Its in-sample dataset IoU (equals the scored one when all frames are scored).
    """

    pos: np.ndarray
    count: np.ndarray
    n_frames: int
    threshold: float
    in_sample_iou: float

    @property
    def shape(self) -> tuple[int, int]:
        """The grid ``(H, W)`` of the average."""
        return self.pos.shape

    def average(self) -> np.ndarray:
        """Return the per-pixel average ``(H, W)`` in [0, 1] (0 where never scored)."""
        with np.errstate(divide='ignore', invalid='ignore'):
            return np.where(self.count > 0, self.pos / self.count, 0.0)

    def mask(self, shape: tuple[int, int]) -> np.ndarray:
        """Return the in-sample fixed mask at ``shape`` (bool)."""
        return _fit(self.average(), shape, self.threshold)

    def leave_one_out(self, truth: np.ndarray, ignore: np.ndarray | None,
                      grid=THRESHOLD_GRID) -> tuple[np.ndarray, float]:
        """Return the fixed mask of all frames but this one, and its threshold.

        The frame (its truth and ignore mask given) is taken out of the sums, and the
        threshold is chosen again on the remaining frames (:func:`best_threshold`), so
        nothing of the scored frame enters its mask.  With a single frame there is nothing
        left: the mask is empty.
        """
        shape = truth.shape
        t = _to_grid(truth, self.shape)
        valid = np.ones(self.shape, bool) if ignore is None else ~_to_grid(ignore, self.shape)
        pos = self.pos - (t & valid)
        count = self.count - valid
        if self.n_frames <= 1:
            return np.zeros(shape, bool), float('nan')
        tau, _ = best_threshold(pos, count, grid)
        with np.errstate(divide='ignore', invalid='ignore'):
            avg = np.where(count > 0, pos / count, 0.0)
        return _fit(avg, shape, tau), tau


class AverageAccumulator:
    """Streaming sums of an average mask: ``add`` frames one by one, then ``finish``."""

    def __init__(self):
        self.pos: np.ndarray | None = None
        self.count: np.ndarray | None = None
        self.n = 0

    def add(self, truth: np.ndarray, ignore: np.ndarray | None = None) -> None:
        """Add one frame's positives ``(H, W)`` bool and ignored pixels (or None)."""
        truth = np.asarray(truth, bool)
        if self.pos is None:
            self.pos = np.zeros(truth.shape, np.float64)
            self.count = np.zeros(truth.shape, np.float64)
        t = _to_grid(truth, self.pos.shape)
        valid = np.ones(self.pos.shape, bool) if ignore is None else ~_to_grid(
            np.asarray(ignore, bool), self.pos.shape)
        self.pos += t & valid
        self.count += valid
        self.n += 1

    def finish(self, grid=THRESHOLD_GRID) -> AverageMask:
        """Choose the threshold (:func:`best_threshold`) and return the baseline."""
        if self.pos is None:
            raise ValueError('average_mask needs at least one frame')
        tau, iou = best_threshold(self.pos, self.count, grid)
        return AverageMask(pos=self.pos, count=self.count, n_frames=self.n, threshold=tau,
                           in_sample_iou=iou)


def average_mask(truths: Iterable[tuple[np.ndarray, np.ndarray | None]],
                 grid=THRESHOLD_GRID) -> AverageMask:
    """Accumulate the average mask of ``(truth, ignore)`` pairs and choose its threshold.

    Parameters
    ----------
    truths : iterable of ((H, W) bool, (H, W) bool or None)
        Per frame the positive pixels and the ignored ones (or None).

    Raises
    ------
    ValueError
        When ``truths`` is empty.
    """
    acc = AverageAccumulator()
    for truth, ignore in truths:
        acc.add(truth, ignore)
    return acc.finish(grid)


def trapezoid_mask(shape: tuple[int, int], bottom=(0.1, 0.9), top=(0.4, 0.6),
                   top_y: float = 0.5) -> np.ndarray:
    """Return the fixed bottom trapezoid ``(H, W)`` bool (fractions of the width / height).

    Examples
    --------
    >>> m = trapezoid_mask((4, 10))
    >>> bool(m[0].any()), bool(m[-1, 5]), bool(m[-1, 0])
    (False, True, False)
    """
    h, w = shape
    yy = (np.arange(h) + 0.5)[:, None] / h
    xx = (np.arange(w) + 0.5)[None, :] / w
    u = np.clip((yy - top_y) / max(1.0 - top_y, 1e-9), 0.0, 1.0)  # 0 at the top edge
    left = top[0] + (bottom[0] - top[0]) * u
    right = top[1] + (bottom[1] - top[1]) * u
    return (yy >= top_y) & (xx >= left) & (xx <= right)
