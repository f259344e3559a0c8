"""``FusionConfig.parallel_methods``: auto's two methods in two threads, the same results.

The forest method reads only the image (and the static region), the bending method too, so
running the forest method in a pool thread while the bending method runs in the caller's
must give exactly the outputs of the sequential order, on any frame.
"""

import multiprocessing
from dataclasses import replace

import numpy as np
import pytest

from bendpath_ros.core import fusion
from bendpath_ros.core.methods import METHODS
from bendpath_ros.core.pipeline import PipelineConfig, understand
from bendpath_ros.core.synthetic import random_spec, render_scene

SEQUENTIAL = PipelineConfig()
PARALLEL = replace(SEQUENTIAL, fusion=replace(SEQUENTIAL.fusion, parallel_methods=True))


def _frames():
    frames = [render_scene(random_spec(7000 + i)).image for i in range(3)]
    trail = np.full((240, 320, 3), (60, 140, 60), np.uint8)      # green verges
    rows = np.arange(120, 240)[:, None]
    half = (rows - 110) * 1.1                                     # a road widening downwards
    cols = np.arange(320)[None, :]
    trail[120:][np.abs(cols - 160) < half] = (90, 120, 150)       # brown road
    frames.append(trail)
    frames.append(np.random.default_rng(1).integers(0, 255, (200, 300, 3), dtype=np.uint8))
    return frames


def _same(a, b):
    assert np.array_equal(a.mask, b.mask)
    assert (a.slope_rad, a.motion, a.confidence, a.slope_confidence) == \
        (b.slope_rad, b.motion, b.confidence, b.slope_confidence)
    assert np.array_equal(a.segments, b.segments)
    assert len(a.surfaces) == len(b.surfaces)
    for sa, sb in zip(a.surfaces, b.surfaces, strict=True):
        assert sa.kind == sb.kind and np.array_equal(sa.polygon, sb.polygon)
    assert a.timings_ms.keys() == b.timings_ms.keys()


@pytest.mark.parametrize('index', range(5))
def test_parallel_methods_give_the_sequential_result(index):
    image = _frames()[index]
    exclude = np.zeros(image.shape[:2], bool)
    exclude[-10:] = True                                  # a static region reaches both
    for kwargs in ({}, {'exclude': exclude}):
        _same(understand(image, 'auto', PARALLEL, **kwargs),
              understand(image, 'auto', SEQUENTIAL, **kwargs))


def test_an_error_of_the_bending_method_reaches_the_caller_after_the_forest_finished(
        monkeypatch):
    finished = []
    real_forest = fusion.understand_forest

    def forest(*args, **kwargs):
        out = real_forest(*args, **kwargs)
        finished.append(True)
        return out

    def broken(image, config, **kwargs):
        raise RuntimeError('bending failed')

    monkeypatch.setattr(fusion, 'understand_forest', forest)
    monkeypatch.setitem(METHODS, 'bending', broken)
    with pytest.raises(RuntimeError, match='bending failed'):
        understand(_frames()[3], 'auto', PARALLEL)
    assert finished == [True]


def test_the_gate_still_skips_the_bending_method():
    gated = replace(PARALLEL, fusion=replace(PARALLEL.fusion, bending_gate=0.3))
    ref = replace(SEQUENTIAL, fusion=replace(SEQUENTIAL.fusion, bending_gate=0.3))
    for image in _frames()[3:]:
        _same(understand(image, 'auto', gated), understand(image, 'auto', ref))


def _child(image, queue):
    out = understand(image, 'auto', PARALLEL)
    queue.put(out.slope_rad if out.slope_rad is not None else 'none')


def test_a_forked_process_gets_threads_of_its_own():
    image = _frames()[0]
    parent = understand(image, 'auto', PARALLEL)      # the parent's pool exists now
    ctx = multiprocessing.get_context('fork')
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(image, queue))
    proc.start()
    try:
        got = queue.get(timeout=60)                   # the parent's threads are not in the child
    finally:
        proc.join(10)
        if proc.is_alive():
            proc.kill()
    assert got == (parent.slope_rad if parent.slope_rad is not None else 'none')
