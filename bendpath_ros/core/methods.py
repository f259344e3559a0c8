"""The registry of understanding methods: ``name -> callable(image, config)``.

A module of its own so that methods can find each other without importing the pipeline:
``core.pipeline`` registers ``'bending'``, ``'forest'`` and ``'auto'`` when it is imported,
and ``core.fusion``'s ``auto`` looks the bending method up here (the pipeline imports
the fusion, never the other way round).

A method may also take the frame's line segments, already detected, as a keyword
``segments=`` (:func:`takes_segments` tells); ``auto`` then detects once and hands the
same segments to every method it runs.  A method that grows the path from a seed may take
``exclude=`` (:func:`takes_exclude`): pixels that are never path nor seed.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable

import numpy as np

__all__ = ['METHODS', 'register_method', 'takes_segments', 'takes_exclude']

#: Method name -> callable(image, config) -> SceneUnderstanding.
METHODS: dict[str, Callable[[np.ndarray, object], object]] = {}


def register_method(name: str, func: Callable[[np.ndarray, object], object]) -> None:
    """Register (or replace) a method of :func:`bendpath_ros.core.pipeline.understand`."""
    METHODS[name] = func


@functools.lru_cache(maxsize=64)
def _takes(func: Callable, keyword: str) -> bool:
    # cached: understand() asks on every frame of a stream with a static region
    try:
        return keyword in inspect.signature(func).parameters
    except (TypeError, ValueError):      # a builtin or C callable without a signature
        return False


def takes_segments(func: Callable) -> bool:
    """Tell whether a registered method accepts the keyword ``segments=`` (shared lines)."""
    return _takes(func, 'segments')


def takes_exclude(func: Callable) -> bool:
    """Tell whether a registered method accepts the keyword ``exclude=``.

    ``func(image, config, exclude=mask)`` keeps the (H, W) bool ``mask`` (a static region
    of the stream, :class:`~bendpath_ros.core.appearance.StaticRegion`) out of what it
    grows the path from (the forest road's colour seed).
    """
    return _takes(func, 'exclude')
