"""The registry of understanding methods: ``name -> callable(image, config)``.

A module of its own so that methods can find each other without importing the pipeline:
``core.pipeline`` registers ``'bending'``, ``'forest'`` and ``'auto'`` when it is imported,
and ``core.fusion``'s ``auto`` looks the bending method up here (the pipeline imports
the fusion, never the other way round).

A method may also take the frame's line segments, already detected, as a keyword
``segments=`` (:func:`takes_segments` tells); ``auto`` then detects once and hands the
same segments to every method it runs.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

import numpy as np

__all__ = ['METHODS', 'register_method', 'takes_segments']

#: Method name -> callable(image, config) -> SceneUnderstanding.
METHODS: dict[str, Callable[[np.ndarray, object], object]] = {}


def register_method(name: str, func: Callable[[np.ndarray, object], object]) -> None:
    """Register (or replace) a method of :func:`bendpath_ros.core.pipeline.understand`."""
    METHODS[name] = func


def takes_segments(func: Callable) -> bool:
    """Tell whether a registered method accepts the keyword ``segments=`` (shared lines)."""
    try:
        return 'segments' in inspect.signature(func).parameters
    except (TypeError, ValueError):      # a builtin or C callable without a signature
        return False
