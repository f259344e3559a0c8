"""Write an :class:`~bendpath_ros.evaluation.runner.EvalResult`: Markdown, JSON, contact sheet."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path

import cv2
import numpy as np

from bendpath_ros.evaluation.runner import BASELINE_ROWS, EvalResult, _labels_of

__all__ = ['markdown_report', 'json_report', 'contact_sheet', 'pick_frames', 'LABEL_COLOURS']

#: BGR colour of every label id of ``design.md`` in the contact sheet.
LABEL_COLOURS = np.array([[40, 40, 40], [0, 200, 0], [0, 200, 255], [255, 80, 0],
                          [0, 0, 255], [255, 255, 0]], np.uint8)

_VARIANT_TITLE = {'path': 'path', 'path_strict': 'path, strict variant',
                  'side': 'side (fence material: posts, rails, ropes)',
                  'side_surface': 'side (fence surfaces, see-through parts included)'}


def _fmt(v: float, digits: int = 3) -> str:
    return '-' if v is None or (isinstance(v, float) and math.isnan(v)) else f'{v:.{digits}f}'


def _row_name(result: EvalResult, row: str, cs: str) -> str:
    if row == BASELINE_ROWS[0]:
        return f'{row}, t={result.baselines[cs].threshold:.2f}'
    if row == BASELINE_ROWS[1]:
        taus = [f['loo_threshold'][cs] for f in result.frames
                if math.isfinite(f['loo_threshold'].get(cs, math.nan))]
        if taus:
            lo, hi = min(taus), max(taus)
            return f'{row}, t={lo:.2f}' if lo == hi else f'{row}, t={lo:.2f}..{hi:.2f}'
    return row


def markdown_report(result: EvalResult, command: str | None = None) -> str:
    """Markdown tables: one per class set, methods then baselines; slope table if any."""
    ds = result.dataset
    lines = [f'# bendpath eval: {ds.root.name} ({ds.layout}, {len(result.frames)} frames)', '']
    if command:
        lines += [f'Command: `{command}`', '']
    lines += ['Path = predicted labels {1, 2}; side = {3, 4}. error = (FP+FN)/(TP+FP+FN) '
              '(bending paper) = 1 - IoU; dataset = counts summed over frames, mean = '
              'per-image mean over frames with a defined score (n undef. = empty truth and '
              'prediction); vs LOO mask = dataset IoU minus that of the leave-one-out '
              'average mask. Baselines computed in this run: the fixed average mask (threshold '
              't chosen for its best in-sample dataset IoU; leave-one-out = average of the '
              'other frames at the threshold best for them) and the fixed bottom '
              'trapezoid.', '']
    for cs in result.class_sets:
        lines += [f'## {_VARIANT_TITLE[cs]}', '',
                  '| method | dataset IoU | vs LOO mask | mean IoU | median IoU | '
                  'dataset error | mean error | dataset F1 | mean F1 | n undef. | '
                  'ms/frame (median) |',
                  '|---|---|---|---|---|---|---|---|---|---|---|']
        loo_iou = result.summaries[(BASELINE_ROWS[1], cs)].dataset_iou
        for row in result.rows:
            if cs.startswith('side') and row == BASELINE_ROWS[2]:
                continue  # the trapezoid is a path prior only
            s = result.summaries[(row, cs)]
            ms = [f['ms'][row] for f in result.frames if row in f['ms']]
            delta = '-' if row in BASELINE_ROWS else f'{s.dataset_iou - loo_iou:+.3f}'
            lines.append(
                f'| {_row_name(result, row, cs)} | {_fmt(s.dataset_iou)} | {delta} | '
                f'{_fmt(s.mean_iou)} | {_fmt(s.median_iou)} | {_fmt(s.dataset_error)} | '
                f'{_fmt(s.mean_error)} | {_fmt(s.dataset_f1)} | {_fmt(s.mean_f1)} | '
                f'{s.n_undefined} | {_fmt(float(np.median(ms)), 1) if ms else "-"} |')
        lines.append('')
    if result.slope:
        lines += ['## slope (generated truth)', '',
                  '| method | abs. true slope (deg) | n | no estimate | sign right | '
                  'Table 3 motion right | median abs error (deg) |',
                  '|---|---|---|---|---|---|---|']
        for m, rep in result.slope.items():
            for b in rep['by_range']:
                lo, hi = b['range_deg']
                rng = f'{lo:g}-{hi:g}' if hi is not None else f'>= {lo:g}'
                lines.append(f"| {m} | {rng} | {b['n']} | {b['n_none']} | "
                             f"{_fmt(b['sign_acc'])} | {_fmt(b['motion_acc'])} | "
                             f"{_fmt(b['median_abs_err_deg'], 2)} |")
            lines.append(f"| {m} | all (> 3 for sign) | {rep['n']} | - | "
                         f"{_fmt(rep['sign_acc_over_3deg'])} | {_fmt(rep['motion_acc'])} | "
                         f"{_fmt(rep['median_abs_err_deg'], 2)} |")
        lines.append('')
    if result.n_errors:
        lines += [f'**{result.n_errors} method runs raised** (scored as empty masks); '
                  'see the JSON.', '']
    lines.append(f'Wall time {result.seconds:.1f} s.')
    return '\n'.join(lines) + '\n'


def json_report(result: EvalResult, command: str | None = None) -> dict:
    """Summaries, baselines, slope report and per-frame scores as a JSON-able dict."""
    frames = []
    for f in result.frames:
        frames.append({
            'id': f['id'], 'shape': f['shape'],
            'scores': {r: {cs: c.as_dict() for cs, c in d.items()}
                       for r, d in f['scores'].items()},
            'slope_true': f['slope_true'], 'slope_pred': f['slope_pred'],
            'motion_pred': f['motion_pred'], 'ms': f['ms'], 'errors': f['errors'],
            'loo_threshold': f['loo_threshold']})
    return {
        'command': command, 'dataset': str(result.dataset.root),
        'layout': result.dataset.layout, 'n_frames': len(result.frames),
        'methods': list(result.methods), 'class_sets': list(result.class_sets),
        'summaries': {f'{r}|{cs}': s.as_dict() for (r, cs), s in result.summaries.items()},
        'baselines': {cs: {'threshold': b.threshold, 'in_sample_dataset_iou': b.in_sample_iou,
                           'n_frames': b.n_frames} for cs, b in result.baselines.items()},
        'slope': result.slope, 'seconds': result.seconds, 'frames': frames}


def pick_frames(result: EvalResult, method: str, class_set: str = 'path'
                ) -> list[tuple[str, int, float]]:
    """Best, median and worst frames of ``method`` by per-image IoU: ``(tag, index, iou)``.

    Frames with an undefined IoU are not candidates; fewer than three distinct frames are
    returned when there are fewer.
    """
    iou = np.array([f['scores'][method][class_set].iou for f in result.frames], float)
    idx = np.flatnonzero(np.isfinite(iou))
    if idx.size == 0:
        return []
    order = idx[np.argsort(-iou[idx], kind='stable')]
    picks = [('best', order[0]), ('median', order[len(order) // 2]), ('worst', order[-1])]
    seen, out = set(), []
    for tag, i in picks:
        if int(i) not in seen:
            seen.add(int(i))
            out.append((tag, int(i), float(iou[i])))
    return out


def _tile(img: np.ndarray, height: int) -> np.ndarray:
    scale = height / img.shape[0]
    return cv2.resize(img, (max(1, round(img.shape[1] * scale)), height),
                      interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_NEAREST)


def contact_sheet(result: EvalResult, method: str, run: Callable[[np.ndarray], object],
                  path: Path | str, class_set: str = 'path', height: int = 200) -> Path | None:
    """Write a PNG: for the best, median and worst frames, image | truth | our mask.

    ``run`` is the method (re-run on the three frames; methods are deterministic).  The truth
    is drawn path green, side blue / red (left / right share one colour per side), ignored
    grey; our mask in :data:`LABEL_COLOURS`.  Returns None when no frame has a score.
    """
    picks = pick_frames(result, method, class_set)
    if not picks:
        return None
    rows = []
    for tag, i, iou in picks:
        frame = result.dataset.frames[i]
        image = frame.load_image()
        truth = frame.load_truth()
        gt = np.zeros(truth.shape + (3,), np.uint8)
        gt[:] = LABEL_COLOURS[0]
        if truth.ignore is not None:
            gt[truth.ignore] = (128, 128, 128)
        if truth.side is not None:
            gt[truth.side] = LABEL_COLOURS[3]
        gt[truth.path_variant(class_set == 'path_strict')] = LABEL_COLOURS[1]
        try:
            labels = _labels_of(run(image), truth.shape)
        except Exception:  # noqa: BLE001 - the sheet shows what the scores already recorded
            labels = np.zeros(truth.shape, np.uint8)
        ours = LABEL_COLOURS[np.clip(labels, 0, len(LABEL_COLOURS) - 1)]
        tiles = [_tile(image, height), _tile(gt, height), _tile(ours, height)]
        row = np.hstack(tiles)
        cv2.rectangle(row, (0, 0), (row.shape[1] - 1, 22), (0, 0, 0), -1)
        cv2.putText(row, f'{tag}: {frame.id}  {method} IoU={iou:.3f}   image | truth | ours',
                    (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        rows.append(row)
    width = max(r.shape[1] for r in rows)
    sheet = np.vstack([np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows])
    path = Path(path)
    if not cv2.imwrite(str(path), sheet):
        raise ValueError(f'{path}: cannot be written')
    return path


def write_reports(result: EvalResult, out_dir: Path | str,
                  runs: Mapping[str, Callable[[np.ndarray], object]], command=None
                  ) -> dict[str, Path]:
    """Write ``eval.md``, ``eval.json`` and the contact sheets into ``out_dir``.

    One ``contact_sheet_<method>.png`` per method in ``runs``; ``contact_sheet.png`` is the
    one of ``auto`` when it was scored (the product default), else of the first method.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = out / 'eval.md'
    md.write_text(markdown_report(result, command))
    js = out / 'eval.json'
    js.write_text(json.dumps(json_report(result, command), indent=1))
    paths = {'markdown': md, 'json': js}
    if not result.methods:
        return paths
    primary = 'auto' if 'auto' in result.methods else result.methods[0]
    for m in result.methods:
        if m not in runs:
            continue
        name = 'contact_sheet.png' if m == primary else f'contact_sheet_{m}.png'
        sheet = contact_sheet(result, m, runs[m], out / name, class_set=result.class_sets[0])
        if sheet is not None:
            paths[f'contact_sheet_{m}'] = sheet
    return paths
