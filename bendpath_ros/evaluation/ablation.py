"""Ablation of the forest-road pipeline and the ``auto`` fusion: what each stage adds.

Every row is one configuration of :func:`~bendpath_ros.core.forest.understand_forest` (or
of ``auto``), scored by :func:`~bendpath_ros.evaluation.runner.evaluate` in ONE run, so the
fixed average-mask baselines and the bottom trapezoid of the same run sit in the same
table.  Cumulative rows build the method stage by stage (each row adds one thing to the
row above it); variant rows change one thing of the full forest method.

Rows
----
cumulative:
  1. ``forest: paper only`` -- Eq. 3-16 with the Manhattan MVP of the shared core as P1,
     road = union of the S^j;
  2. ``+ road VP (texture vote)`` -- P1 = the road's vanishing point (:mod:`.road_vp`),
     which also sets the horizon;
  3. ``+ contour wedge`` -- the wedge eta1-eta2-P1 joins the S^j;
  4. ``+ colour (log-chromaticity)`` -- colour road from a fixed bottom-centre seed;
  5. ``+ greenness gate`` -- road pixels no greener than the seed;
  6. ``+ seed search (= forest)`` -- least green seed box;
  7. ``+ fusion with bending (= auto)``;
  8. ``+ temporal smoother`` -- :class:`~bendpath_ros.core.forest.temporal.RoadSmoother`
     over the frames in id order (meaningful where frames are a sequence).
variants of ``forest`` (one change each): ``contour extreme = inner`` (Eq. 9-11 read
  the other way), ``geometric corridor cut`` (colour road cut to the dilated geometric
  road), ``Manhattan P1 instead of road VP``; and ``bending`` alone.
"""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Callable, Mapping

import numpy as np

from bendpath_ros.core.forest import ForestConfig, understand_forest
from bendpath_ros.core.forest.temporal import RoadSmoother, TemporalConfig
from bendpath_ros.core.fusion import FusionConfig, fuse
from bendpath_ros.core.types import PATH_LABELS, Label
from bendpath_ros.evaluation.runner import BASELINE_ROWS, EvalResult

__all__ = ['ablation_configs', 'ablation_methods', 'ablation_markdown', 'CUMULATIVE']

#: Names of the cumulative rows, in order (each adds one stage to the previous one).
CUMULATIVE = ('forest: paper only (Manhattan P1, S^j)', '+ road VP (texture vote)',
              '+ contour wedge', '+ colour (log-chromaticity, fixed seed)',
              '+ greenness gate', '+ seed search (= forest)',
              '+ fusion with bending (= auto)', '+ temporal smoother')


def ablation_configs(base: ForestConfig | None = None) -> dict[str, ForestConfig]:
    """Return the forest configurations of the ablation rows, name -> config."""
    f = base or ForestConfig()
    col = f.colour
    paper = dc.replace(f, vp_source='manhattan', use_colour=False, use_geometry=False,
                       road=dc.replace(f.road, fill_wedge=False))
    road_vp = dc.replace(paper, vp_source='road')
    wedge = dc.replace(road_vp, road=dc.replace(f.road, fill_wedge=True))
    colour = dc.replace(wedge, use_colour=True,
                        colour=dc.replace(col, seed_search=1, max_green_excess=1.0))
    green = dc.replace(colour, colour=dc.replace(col, seed_search=1))
    return {
        CUMULATIVE[0]: paper, CUMULATIVE[1]: road_vp, CUMULATIVE[2]: wedge,
        CUMULATIVE[3]: colour, CUMULATIVE[4]: green, CUMULATIVE[5]: f,
        'variant: contour extreme = inner': dc.replace(
            f, contour=dc.replace(f.contour, extreme='inner')),
        'variant: geometric corridor cut': dc.replace(f, use_geometry=True),
        'variant: Manhattan P1 instead of road VP': dc.replace(f, vp_source='manhattan'),
    }


def _path(mask: np.ndarray) -> np.ndarray:
    return np.isin(mask, np.array([int(v) for v in PATH_LABELS], np.uint8))


def ablation_methods(base: ForestConfig | None = None, fusion: FusionConfig | None = None,
                     temporal: TemporalConfig | None = None
                     ) -> dict[str, Callable[[np.ndarray], object]]:
    """Return ``{row name: image -> result}`` of every ablation row, in table order.

    The temporal row keeps state between calls: run it over frames in sequence order
    (``evaluate(..., jobs=1)``).
    """
    from bendpath_ros.core.pipeline import understand

    cfgs = ablation_configs(base)
    fcfg = fusion or FusionConfig()
    full = cfgs[CUMULATIVE[5]]
    methods: dict[str, Callable[[np.ndarray], object]] = {}
    for name in CUMULATIVE[:6]:
        methods[name] = lambda im, c=cfgs[name]: understand_forest(im, c)

    def auto(image: np.ndarray):
        forest = understand_forest(image, full)
        bending = None
        if fcfg.bending_gate >= 1.0 or forest.confidence < fcfg.bending_gate:
            bending = understand(image, 'bending')
        return fuse(forest, bending, fcfg)

    smoother = RoadSmoother(temporal)

    def auto_temporal(image: np.ndarray):
        r = auto(image)
        path = smoother.update(_path(r.mask), r.confidence)
        mask = r.mask.copy()
        mask[_path(mask) & ~path] = Label.UNCLASSIFIED
        mask[path & ~_path(mask)] = Label.PATH_FLOOR
        return dc.replace(r, mask=mask)

    methods[CUMULATIVE[6]] = auto
    methods[CUMULATIVE[7]] = auto_temporal
    for name, c in cfgs.items():
        if name not in CUMULATIVE:
            methods[name] = lambda im, c=c: understand_forest(im, c)
    methods['bending (seed 000 alone)'] = lambda im: understand(im, 'bending')
    return methods


def ablation_markdown(result: EvalResult, command: str | None = None,
                      notes: Mapping[str, str] | None = None) -> str:
    """Markdown table of an ablation run: scores, gain over the row above, baselines."""
    ds = result.dataset
    strict = 'path_strict' in result.class_sets
    lines = [f'# bendpath ablation: {ds.root.name} ({ds.layout}, {len(result.frames)} frames)',
             '']
    if command:
        lines += [f'Command: `{command}`', '']
    lines += ['Path = predicted labels {1, 2}; IoU = TP/(TP+FP+FN); error = 1 - IoU; '
              'dataset = counts summed over frames, mean = per-image mean. '
              '"gain" = dataset IoU minus the row above (cumulative rows) or minus the full '
              'forest row (variants). Baselines from the same run.', '',
              '| row | dataset IoU | gain | mean IoU | dataset error | dataset F1 | '
              + ('strict IoU | ' if strict else '') + 'ms/frame (median) |',
              '|---|---|---|---|---|---|' + ('---|' if strict else '') + '---|']
    prev = None
    full = result.summaries[(CUMULATIVE[5], 'path')].dataset_iou if (
        CUMULATIVE[5], 'path') in result.summaries else float('nan')
    for row in result.rows:
        s = result.summaries[(row, 'path')]
        if row in CUMULATIVE:
            gain = s.dataset_iou - prev if prev is not None else float('nan')
            prev = s.dataset_iou
        elif row.startswith('variant'):
            gain = s.dataset_iou - full
        else:
            gain = float('nan')
        ms = [f['ms'][row] for f in result.frames if row in f['ms']]
        name = row
        if row in BASELINE_ROWS[:2]:
            name = f'{row}, t={result.baselines["path"].threshold:.2f}'
        cells = [name, f'{s.dataset_iou:.3f}', '-' if gain != gain else f'{gain:+.3f}',
                 f'{s.mean_iou:.3f}', f'{s.dataset_error:.3f}', f'{s.dataset_f1:.3f}']
        if strict:
            cells.append(f'{result.summaries[(row, "path_strict")].dataset_iou:.3f}')
        cells.append(f'{float(np.median(ms)):.1f}' if ms else '-')
        lines.append('| ' + ' | '.join(cells) + ' |')
    lines += ['', f'Wall time {result.seconds:.1f} s.']
    if notes:
        lines += [''] + [f'- {k}: {v}' for k, v in notes.items()]
    return '\n'.join(lines) + '\n'
