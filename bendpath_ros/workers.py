"""The pipeline call of one frame, in this process or in worker processes.

``bendpath bag process --jobs N`` and the ``perceive`` node's ``workers`` parameter run
:func:`understand_frame` in worker processes while the main process decodes the frames in
order, folds each into the session's static region before it goes out (that region
depends on the images only) and folds the results back into the session
(:meth:`~bendpath_ros.core.session.PerceptionSession.finish`) in the same order
(:func:`bendpath_ros.bags.process.process_bag`, :class:`bendpath_ros.nodes.perceive.
PerceiveNode`).  The workers import only the ROS-free core.
"""

from __future__ import annotations

import time


def _init_worker() -> None:
    """One OpenCV thread per worker (the workers share the cores); import the pipeline."""
    import cv2
    cv2.setNumThreads(1)
    import bendpath_ros.core.pipeline  # noqa: F401 - loaded as the worker starts


def understand_frame(image, method: str, config, exclude) -> tuple:
    """Return ``(SceneUnderstanding, wall ms)`` of ``understand(image, ...)``."""
    from bendpath_ros.core.pipeline import understand
    start = time.perf_counter()
    kwargs = {} if exclude is None else {'exclude': exclude}
    scene = understand(image, method=method, config=config, **kwargs)
    return scene, (time.perf_counter() - start) * 1e3


def start_pool(jobs: int):
    """Return a pool of ``jobs`` worker processes (spawned: no state of this process)."""
    import multiprocessing
    return multiprocessing.get_context('spawn').Pool(jobs, initializer=_init_worker)
