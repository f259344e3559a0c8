"""The pipeline call of one frame, in this process or in worker processes (``--jobs``).

``bendpath bag process --jobs N`` runs :func:`understand_frame` in ``N`` worker processes
while the main process reads the bag in order, folds every frame into the session's static
region before it is sent out and folds the results back into the session, the advisor
and the output bag in the same order (:func:`bendpath_ros.bags.process.process_bag`).
The workers import only the ROS-free core.
"""

from __future__ import annotations

import time


def _init_worker() -> None:
    """One OpenCV thread per worker: the workers share the machine's cores already."""
    import cv2
    cv2.setNumThreads(1)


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
