"""Vanishing-point accuracy on the York Urban Database (yud-dev), ROS-free.

Scoring convention of ``shared/data/README.md``: a predicted homogeneous image point
``[x, y, w]`` becomes the direction ``d = ((x - w cx) / f, -(y - w cy) / f, w)`` with the
ground-truth focal length and principal point; the error of a ground-truth vanishing
point is the smallest angle between its direction and any predicted direction, as
undirected lines (0 to 90 degrees).  AA@k is the area under the curve "fraction of
ground-truth points with error <= t" for t in [0, k] degrees, divided by k.

The predicted points scored are the three Manhattan ones (MVP, VP2, VP3) only, never the
extra non-Manhattan points, so that the comparison with three-point methods is fair.
"VP3 alone" scores, for every image, the ground-truth point closest to the image vertical.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ['YudFrame', 'load_yud', 'vp_errors_deg', 'angular_accuracy', 'VpScores',
           'score_errors', 'evaluate_method']


@dataclass(frozen=True)
class YudFrame:
    """One ground-truth frame: image path, focal, principal point, (3, 3) unit directions.

    ``dirs`` are the ground-truth vanishing directions in the camera frame with y up (as
    stored in the data set); ``vertical`` is the index of the one closest to the y axis.
    """

    name: str
    image_path: Path
    focal: float
    principal_point: tuple[float, float]
    dirs: np.ndarray
    vertical: int


def load_yud(data_dir: str | Path) -> list[YudFrame]:
    """Read ``<name>.json`` + ``<name>.jpg`` pairs of a yud-dev folder (sorted by name).

    Raises
    ------
    ValueError
        If the folder holds no ground-truth file.
    """
    root = Path(data_dir)
    frames = []
    for js in sorted(root.glob('*.json')):
        meta = json.loads(js.read_text())
        if 'vp_dirs_camera' not in meta:
            continue
        dirs = np.asarray(meta['vp_dirs_camera'], dtype=np.float64)
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        img = root / meta.get('image', js.stem + '.jpg')
        frames.append(YudFrame(name=js.stem, image_path=img, focal=float(meta['focal_px']),
                               principal_point=tuple(map(float, meta['principal_point'])),
                               dirs=dirs, vertical=int(np.argmax(np.abs(dirs[:, 1])))))
    if not frames:
        raise ValueError(f'{root}: no YUD ground-truth .json files found')
    return frames


def vp_errors_deg(pred: np.ndarray, frame: YudFrame) -> np.ndarray:
    """Error (degrees) of each ground-truth point of ``frame`` against ``pred`` (K, 3).

    Returns a (3,) array; 90 for every point when ``pred`` is empty.
    """
    p = np.asarray(pred, dtype=np.float64).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1) & (np.linalg.norm(p, axis=1) > 0)]
    if p.shape[0] == 0:
        return np.full(3, 90.0)
    cx, cy = frame.principal_point
    f = frame.focal
    d = np.stack([(p[:, 0] - p[:, 2] * cx) / f, -(p[:, 1] - p[:, 2] * cy) / f, p[:, 2]], 1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    cos = np.clip(np.abs(frame.dirs @ d.T), 0.0, 1.0)
    return np.degrees(np.arccos(cos.max(axis=1)))


def angular_accuracy(errors: Sequence[float], k: float, samples: int = 2001) -> float:
    """AA@k: area under the cumulative error curve on [0, k] degrees, divided by k."""
    e = np.sort(np.asarray(errors, dtype=np.float64))
    if e.size == 0:
        return 0.0
    t = np.linspace(0.0, k, samples)
    frac = np.searchsorted(e, t, side='right') / e.size
    return float(np.trapezoid(frac, t) / k)


@dataclass(frozen=True)
class VpScores:
    """AA@3/5/10 and median error (degrees) for all points and for VP3 alone."""

    aa3: float
    aa5: float
    aa10: float
    median: float
    vp3_aa3: float
    vp3_aa5: float
    vp3_aa10: float
    vp3_median: float
    n_images: int
    ms_per_image: float = float('nan')
    cpu_ms_per_image: float = float('nan')

    def as_dict(self) -> dict[str, float]:
        """Return the scores as a plain dict (JSON friendly)."""
        return {k: float(v) for k, v in self.__dict__.items()}


def score_errors(errors: np.ndarray, vertical_errors: np.ndarray,
                 ms_per_image: float = float('nan'),
                 cpu_ms_per_image: float = float('nan')) -> VpScores:
    """Summarise per-point errors (M,) and VP3-alone errors (images,) into VpScores."""
    e = np.asarray(errors, float).ravel()
    v = np.asarray(vertical_errors, float).ravel()
    return VpScores(aa3=angular_accuracy(e, 3), aa5=angular_accuracy(e, 5),
                    aa10=angular_accuracy(e, 10), median=float(np.median(e)),
                    vp3_aa3=angular_accuracy(v, 3), vp3_aa5=angular_accuracy(v, 5),
                    vp3_aa10=angular_accuracy(v, 10), vp3_median=float(np.median(v)),
                    n_images=int(v.size), ms_per_image=ms_per_image,
                    cpu_ms_per_image=cpu_ms_per_image)


def evaluate_method(frames: Sequence[YudFrame],
                    predict: Callable[[np.ndarray], np.ndarray],
                    read: Callable[[Path], np.ndarray] | None = None) -> tuple[VpScores, dict]:
    """Run ``predict(image) -> (3, 3) homogeneous points`` on every frame and score it.

    Time is the wall time and the thread CPU time of ``predict`` only (image decoding
    excluded), median per image; CPU time is not inflated by other processes.

    Returns
    -------
    (VpScores, per-image dict name -> list of the three errors)
    """
    if read is None:
        import cv2

        def read(path: Path) -> np.ndarray:
            img = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if img is None:
                raise ValueError(f'{path}: not a readable image')
            return img
    errs, verts, times, cpus, per = [], [], [], [], {}
    for fr in frames:
        img = read(fr.image_path)
        c0, t0 = time.thread_time(), time.perf_counter()
        pred = predict(img)
        times.append(1000.0 * (time.perf_counter() - t0))
        cpus.append(1000.0 * (time.thread_time() - c0))
        e = vp_errors_deg(pred, fr)
        errs.append(e)
        verts.append(e[fr.vertical])
        per[fr.name] = [float(x) for x in e]
    return score_errors(np.concatenate(errs), np.array(verts), float(np.median(times)),
                        float(np.median(cpus))), per
