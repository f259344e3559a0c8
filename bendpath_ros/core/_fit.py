"""Robust least squares over a grid of design matrices (the hinge fits of the slope stages).

Both width-like slope cues fit a hinge -- a line, or a constant, that bends at an unknown
break -- by trying every break of a grid at once: :func:`robust_grid_lsq` solves the
least squares of each grid entry's design matrix in one batched call, takes the entry
with the smallest residual, drops the samples whose residual there exceeds ``k`` scaled
MADs (plus a floor) and repeats.  Used by :mod:`~bendpath_ros.core.path_outline` (path
widths per row) and :mod:`~bendpath_ros.core.fence_posts` (post height ratios).
"""

from __future__ import annotations

import numpy as np


def robust_grid_lsq(basis: np.ndarray, target: np.ndarray, min_keep: int, iters: int,
                    mad_floor: float, k: float = 2.5
                    ) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    """Fit ``target ~ basis[g] @ coef[g]`` for every grid entry ``g``, robustly.

    Parameters
    ----------
    basis : (G, N, P) design matrices, one per grid entry.
    target : (N,) samples.
    min_keep : a refit needs at least this many samples kept.
    iters : at most this many fits.
    mad_floor : added to ``1.4826 * median |residual|`` before the ``k`` cut (the noise
        floor of the samples, their units).

    Returns
    -------
    coef : (G, P) and rss : (G,) of the last fit, on its kept samples.
    best : int, the grid entry with the smallest ``rss``.
    keep : (N,) bool, the samples that last fit used.
    """
    keep = np.ones(target.size, bool)
    if iters < 1:
        raise ValueError(f'robust_grid_lsq needs iters >= 1, got {iters}')
    for _ in range(iters):
        xk = basis[:, keep]
        p = basis.shape[2]
        xtx = np.einsum('gni,gnj->gij', xk, xk) + np.eye(p) * 1e-9
        coef = np.linalg.solve(xtx, np.einsum('gni,n->gi', xk, target[keep])[..., None])[..., 0]
        res = np.einsum('gni,gi->gn', basis, coef) - target[None, :]
        rss = (res[:, keep] ** 2).sum(axis=1)
        best = int(np.argmin(rss))
        used = keep
        r = res[best]
        mad = 1.4826 * float(np.median(np.abs(r[keep]))) + mad_floor
        keep = np.abs(r) < k * mad
        if keep.sum() < min_keep or np.array_equal(keep, used):
            break
    return coef, rss, best, used
