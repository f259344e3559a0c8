"""The pipeline call of one frame, in this process or in worker processes.

``bendpath segment --jobs N``, ``bendpath bag process --jobs N`` and the ``perceive``
node's ``workers`` parameter run :func:`understand_frame` in a :class:`FramePool` while
the main process reads the frames in order, folds each into the session's static region
before it goes out (that region depends on the images only) and folds the results back
into the session (:meth:`~bendpath_ros.core.session.PerceptionSession.finish`) in the same
order (:func:`bendpath_ros.bags.process.process_bag`, :class:`bendpath_ros.nodes.perceive.
PerceiveNode`).  The workers import only the ROS-free core.

A worker that dies (a crash inside a native library, the out-of-memory killer) breaks the
pool: every frame it had not finished raises
:class:`~concurrent.futures.process.BrokenProcessPool` instead of waiting forever, and
:meth:`FramePool.restart` starts fresh workers.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

__all__ = ['BrokenProcessPool', 'FramePool', 'understand_frame']


def _end_with_parent() -> None:
    """Ask Linux to send this process SIGTERM when its parent dies (PR_SET_PDEATHSIG).

    A node killed with SIGKILL cannot stop its workers; without this they would stay.
    Elsewhere (or if the call fails) nothing happens.
    """
    import ctypes
    import signal
    import sys
    if not sys.platform.startswith('linux'):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _init_worker() -> None:
    """One OpenCV thread per worker (the workers share the cores); import the pipeline."""
    _end_with_parent()
    import cv2
    cv2.setNumThreads(1)
    import bendpath_ros.core.pipeline  # noqa: F401 - loaded as the worker starts


def _ready() -> None:
    """Nothing: submitted once per worker so that all of them start with the pool."""


def understand_frame(image, method: str, config, exclude) -> tuple:
    """Return ``(SceneUnderstanding, wall ms)`` of ``understand(image, ...)``."""
    from bendpath_ros.core.pipeline import understand
    start = time.perf_counter()
    kwargs = {} if exclude is None else {'exclude': exclude}
    scene = understand(image, method=method, config=config, **kwargs)
    return scene, (time.perf_counter() - start) * 1e3


class FramePool:
    """``jobs`` spawned worker processes running ``target`` (:func:`understand_frame`).

    ``submit(*args)`` returns a :class:`~concurrent.futures.Future`; ``close()`` stops the
    workers (frames not started are dropped, a running one is waited for).  With
    ``jobs`` 1 there is no worker: ``submit`` runs ``target`` in the calling thread and
    returns its result (or exception) as a finished future, so that callers have one
    code path.  :attr:`ahead` is how many frames a caller keeps in flight before it
    waits for the oldest (0 in the calling thread).  ``generation`` counts the
    restarts: a future of an earlier generation belongs to workers that are gone.
    """

    def __init__(self, jobs: int, target: Callable = understand_frame) -> None:
        if jobs < 1:
            raise ValueError(f'jobs must be >= 1, got {jobs}')
        self.jobs, self.target = int(jobs), target
        self.generation = 0
        self.ahead = 2 * self.jobs if self.jobs > 1 else 0
        self._executor = self._start() if self.jobs > 1 else None

    def _start(self) -> ProcessPoolExecutor:
        import multiprocessing
        executor = ProcessPoolExecutor(self.jobs,
                                       mp_context=multiprocessing.get_context('spawn'),
                                       initializer=_init_worker)
        for _ in range(self.jobs):      # start every worker now, not at the first frames
            executor.submit(_ready)
        return executor

    def submit(self, *args) -> Future:
        """Run ``target(*args)`` in a worker (``jobs`` 1: here, now)."""
        if self._executor is not None:
            return self._executor.submit(self.target, *args)
        done: Future = Future()
        try:
            done.set_result(self.target(*args))
        except Exception as exc:  # noqa: BLE001 - re-raised by done.result(), as a pool does
            done.set_exception(exc)
        return done

    def restart(self) -> None:
        """Replace a broken pool by fresh workers."""
        if self._executor is None:
            return
        self._executor.shutdown(wait=False, cancel_futures=True)
        self._executor = self._start()
        self.generation += 1

    def close(self) -> None:
        """Stop the workers."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
