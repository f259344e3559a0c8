"""Slope ground truth in three layouts, one scorer: motion right, false alarms, reliability.

Layouts (:func:`open_slope_set` detects them):

``gen:SEED[:N[:WxH]]``
    ``N`` (default 200) frames of our generator, ``random_spec(SEED + i)``, rendered on
    the fly; truth = the scene's slope.  Split = ``SEED``.  ``WxH`` renders them at that
    size (default 640x480) with the focal length scaled by ``W / 640`` (the same
    horizontal field of view, a camera of another resolution or aspect).
slope-dev style folder
    ``truth.json`` ``{stem: {"slope_deg", "camera": {...}, ...}}`` and ``<stem>.jpg`` /
    ``.png`` (an independent renderer).  Split = the stem's second field (its seed).
kitti-level-dev style folder
    ``truth.json`` ``{stem: {"slope_deg" or null, "motion"}}`` and ``<stem>.png`` (real
    level roads); frames whose truth is null are read but not scored.  Split = first or
    second half of the sorted stems (``a`` / ``b``).

Truth motion (:func:`truth_motion`): ``accelerate`` above +3 deg, ``brake`` below -3,
``maintain`` within 1.5 deg; slopes between 1.5 and 3 deg are not scored (Table 3's dead
band lies between, so either answer is defensible).  :func:`score` gives, over scored
frames: motion right on ``|G| > 3`` deg (an abstention counts as not right), flat kept
flat (``maintain``), answered (not null), confident false alarms (a brake / accelerate
with confidence at or above the threshold where the truth is another motion), dangerous
errors (accelerate where the truth is brake), the median absolute error by range and the
reliability table of the confidence.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ['SlopeFrame', 'open_slope_set', 'rendered_frames', 'truth_motion',
           'evaluate_frames', 'score', 'reliability_table', 'format_reliability',
           'RANGES_DEG', 'format_score']

#: Ranges of the true |slope| (deg) for the median error table.
RANGES_DEG = ((3.0, 6.0), (6.0, 9.0), (9.0, 90.0))


@dataclass(frozen=True)
class SlopeFrame:
    """One frame of a slope set: where its image comes from and its true slope (deg)."""

    set_name: str
    key: str
    truth_deg: float | None
    split: str
    image_path: str = ''
    gen_seed: int = -1
    gen_size: tuple[int, int] | None = None

    def load(self) -> np.ndarray:
        """Return the BGR image (rendered for generator frames, at ``gen_size`` (W, H))."""
        import cv2
        if self.gen_seed >= 0:
            from bendpath_ros.core.synthetic import random_spec, render_scene
            spec = random_spec(self.gen_seed)
            if self.gen_size is not None:
                w, h = self.gen_size
                spec = dataclasses.replace(spec, width=w, height=h,
                                           focal_px=spec.focal_px * w / spec.width)
            return render_scene(spec).image
        img = cv2.imread(self.image_path, cv2.IMREAD_UNCHANGED)  # grey stays grey, as a camera
        if img is None:
            raise ValueError(f'{self.image_path}: cannot read the image')
        return img


def truth_motion(slope_deg: float | None) -> str | None:
    """Return the scored Table 3 motion of a true slope, None when it is not scored.

    >>> truth_motion(5.0), truth_motion(-4.0), truth_motion(0.5), truth_motion(2.0)
    ('accelerate', 'brake', 'maintain', None)
    """
    if slope_deg is None or not math.isfinite(slope_deg):
        return None
    if slope_deg > 3.0:
        return 'accelerate'
    if slope_deg < -3.0:
        return 'brake'
    return 'maintain' if abs(slope_deg) <= 1.5 else None


def _generated(spec: str) -> list[SlopeFrame]:
    parts = spec.split(':')
    size = None
    try:
        if len(parts) not in (2, 3, 4):
            raise ValueError
        seed, n = int(parts[1]), int(parts[2]) if len(parts) >= 3 else 200
        if len(parts) == 4:
            w, h = (int(v) for v in parts[3].lower().split('x'))
            if not (16 <= w <= 8192 and 16 <= h <= 8192):
                raise ValueError
            size = (w, h)
    except ValueError:
        raise ValueError(f'{spec!r}: expected gen:SEED, gen:SEED:N or gen:SEED:N:WxH '
                         '(16-8192 px)') from None
    from bendpath_ros.core.synthetic import random_spec
    frames = []
    for i in range(n):
        s = random_spec(seed + i)
        frames.append(SlopeFrame(spec, str(seed + i), math.degrees(s.slope_rad), str(seed),
                                 gen_seed=seed + i, gen_size=size))
    return frames


def rendered_frames(frames: Sequence[SlopeFrame], folder: Path) -> list[SlopeFrame]:
    """Write generator frames rendered at another size to ``folder`` (PNG); read them there.

    A baseline checkout renders a generator frame by its seed at its own default size, so
    frames of ``gen:SEED:N:WxH`` reach it as files; other frames are returned as they are.
    """
    import cv2
    folder = Path(folder)
    out = []
    for f in frames:
        if f.gen_seed < 0 or f.gen_size is None:
            out.append(f)
            continue
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f'gen_{f.gen_seed}_{f.gen_size[0]}x{f.gen_size[1]}.png'
        if not cv2.imwrite(str(path), f.load()):
            raise OSError(f'cannot write {path}')
        out.append(dataclasses.replace(f, image_path=str(path), gen_seed=-1, gen_size=None))
    return out


def _folder(root: Path) -> list[SlopeFrame]:
    truth_file = root / 'truth.json'
    if not truth_file.is_file():
        raise ValueError(f'{root}: no truth.json (not a slope set)')
    truth = json.loads(truth_file.read_text())
    stems = sorted(truth)
    frames = []
    for i, stem in enumerate(stems):
        entry = truth[stem]
        image = next((root / f'{stem}{ext}' for ext in ('.jpg', '.png')
                      if (root / f'{stem}{ext}').is_file()), None)
        if image is None:
            raise ValueError(f'{root}: no image for {stem}')
        if 'camera' in entry:
            parts = stem.split('_')
            split = parts[1] if len(parts) > 2 else 'all'
        else:
            split = 'a' if i < (len(stems) + 1) // 2 else 'b'
        g = entry.get('slope_deg')
        frames.append(SlopeFrame(root.name, stem, None if g is None else float(g), split,
                                 image_path=str(image)))
    return frames


def open_slope_set(spec: str) -> list[SlopeFrame]:
    """Return the frames of a slope set: ``gen:SEED[:N[:WxH]]`` or a folder with ``truth.json``."""
    if spec.startswith('gen:'):
        return _generated(spec)
    root = Path(spec)
    if not root.is_dir():
        raise ValueError(f'{spec}: not a folder and not gen:SEED[:N[:WxH]]')
    return _folder(root)


def evaluate_frame(frame: SlopeFrame, method: str = 'auto', config=None) -> dict:
    """Understand one frame; return its record (estimate, confidence, decision, features)."""
    import cv2

    from bendpath_ros.core.pipeline import slope_source, understand

    cv2.setNumThreads(1)
    r = understand(frame.load(), method, config)
    d = r.slope_decision
    rec = {'set': frame.set_name, 'key': frame.key, 'split': frame.split,
           'truth_deg': frame.truth_deg,
           'slope_deg': None if r.slope_rad is None else math.degrees(r.slope_rad),
           'motion': r.motion, 'confidence': float(r.slope_confidence),
           'source': slope_source(r), 'candidate_motion': None, 'candidate_deg': None,
           'features': None}
    if d is not None and d.verdict.speaks:
        rec['candidate_motion'] = d.candidate_motion
        rec['candidate_deg'] = math.degrees(d.verdict.slope_rad)
        rec['features'] = d.features.tolist()
        rec['candidate_source'] = d.source
    return rec


def _worker(args: tuple) -> dict:
    frame, method, config = args
    return evaluate_frame(frame, method, config)


def evaluate_frames(frames: Sequence[SlopeFrame], method: str = 'auto', jobs: int = 1,
                    config=None) -> list[dict]:
    """Return the records of ``frames`` (in order), in ``jobs`` processes."""
    tasks = [(f, method, config) for f in frames]
    if jobs <= 1:
        return [_worker(t) for t in tasks]
    import multiprocessing
    with multiprocessing.get_context('spawn').Pool(jobs) as pool:
        return pool.map(_worker, tasks, chunksize=4)


def reliability_table(conf: np.ndarray, right: np.ndarray,
                      edges: Sequence[float] = (0.0, 0.3, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0001)
                      ) -> list[tuple[float, float, int, float]]:
    """Return ``(lo, hi, count, fraction right)`` per confidence bin (NaN when empty)."""
    conf, right = np.asarray(conf, float), np.asarray(right, bool)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (conf >= lo) & (conf < hi)
        n = int(sel.sum())
        rows.append((float(lo), float(min(hi, 1.0)), n,
                     float(right[sel].mean()) if n else float('nan')))
    return rows


def format_reliability(table: Sequence[tuple[float, float, int, float]]) -> str:
    """``lo-hi: fraction right (count)`` per bin of :func:`reliability_table`, one line."""
    return ', '.join(f"{lo:.1f}-{hi:.1f}: {'n/a' if math.isnan(frac) else f'{frac:.2f}'} ({n})"
                     for lo, hi, n, frac in table)


def score(records: Sequence[dict], min_confidence: float = 0.3) -> dict:
    """Return the figures of the module docstring over ``records``.

    ``min_confidence``: the advisor's threshold for a confident false alarm.  The
    reliability table is over frames with a candidate motion (published or abstained),
    right = that motion equals the truth's.
    """
    rows = [r for r in records if truth_motion(r['truth_deg']) is not None]
    sloped = [r for r in rows if truth_motion(r['truth_deg']) != 'maintain']
    flat = [r for r in rows if truth_motion(r['truth_deg']) == 'maintain']
    right = sum(r['motion'] == truth_motion(r['truth_deg']) for r in sloped)
    kept = sum(r['motion'] == 'maintain' for r in flat)
    false_alarms = sum(r['motion'] in ('brake', 'accelerate') and r['confidence'] >= min_confidence
                       and r['motion'] != truth_motion(r['truth_deg']) for r in rows)
    dangerous = sum(r['motion'] == 'accelerate' and truth_motion(r['truth_deg']) == 'brake'
                    for r in rows)
    errors = {}
    for lo, hi in RANGES_DEG:
        e = [abs(r['slope_deg'] - r['truth_deg']) for r in sloped
             if r['slope_deg'] is not None and lo <= abs(r['truth_deg']) < hi]
        errors[(lo, hi)] = (float(np.median(e)) if e else float('nan'), len(e))
    # a release without abstention (no candidate_motion) is scored on its published motion
    cand = [(r.get('candidate_motion', r['motion']), r) for r in rows]
    cand = [(m, r) for m, r in cand if m is not None]
    table = reliability_table([r['confidence'] for _, r in cand],
                              [m == truth_motion(r['truth_deg']) for m, r in cand])
    return {'frames': len(records), 'scored': len(rows), 'sloped': len(sloped),
            'flat': len(flat), 'motion_right': right / len(sloped) if sloped else float('nan'),
            'flat_kept': kept / len(flat) if flat else float('nan'),
            'answered': sum(r['motion'] is not None for r in rows),
            'false_alarms': int(false_alarms), 'dangerous': int(dangerous),
            'median_error': errors, 'reliability': table}


def format_score(name: str, s: dict) -> str:
    """Return one Markdown row of the main figures of :func:`score`."""
    err = ' / '.join('n/a' if math.isnan(m) else f'{m:.1f}' for m, _ in s['median_error'].values())
    return (f"| {name} | {s['scored']} | {s['motion_right']:.3f} ({s['sloped']}) | "
            f"{s['flat_kept']:.3f} ({s['flat']}) | {s['answered']} | {s['false_alarms']} | "
            f"{s['dangerous']} | {err} |")
