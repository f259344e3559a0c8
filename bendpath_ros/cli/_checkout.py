"""Run Python code against another checkout of the package (a ``--baseline`` release)."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def python_in_checkout(checkout: str | Path, code: str, *args: str
                       ) -> tuple[list[str], dict[str, str]]:
    """Return ``(argv, env)`` that run ``code`` with ``checkout``'s ``bendpath_ros``.

    ``checkout`` (the folder holding ``bendpath_ros/``) is the only entry added to the
    module path; ``-P`` keeps the current directory off it, so the code imports that
    checkout's package, not this one.
    """
    env = {**os.environ, 'PYTHONPATH': str(Path(checkout).resolve())}
    return [sys.executable, '-P', '-c', code, *args], env
