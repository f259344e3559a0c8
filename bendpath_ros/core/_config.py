"""The config-field helper of the core's frozen config dataclasses (project convention).

Every field carries ``metadata={'description': ..., 'range': (lo, hi)}`` (range optional)
so the ROS node can declare a parameter with a description and a range for it
(``bendpath_ros.nodes.parameters``).
"""

from __future__ import annotations

from dataclasses import field


def param(default, description: str, lo=None, hi=None):
    """Return a dataclass field with the project's ``description`` / ``range`` metadata.

    >>> from dataclasses import dataclass, fields
    >>> @dataclass(frozen=True)
    ... class C:
    ...     x: float = param(1.0, 'a length', 0.0, 2.0)
    >>> fields(C)[0].metadata['range']
    (0.0, 2.0)
    """
    meta = {'description': description}
    if lo is not None:
        meta['range'] = (lo, hi)
    return field(default=default, metadata=meta)
