"""JSON output shared by the subcommands: one format, one error message."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def write_json(path: str | Path, data: object, command: str) -> bool:
    """Write ``data`` as indented JSON to ``path``; on failure say why on stderr.

    Returns True when the file was written, False (after a ``bendpath COMMAND: cannot
    write ...`` message) when it could not be.
    """
    try:
        Path(path).write_text(json.dumps(data, indent=1) + '\n')
    except OSError as exc:
        print(f'bendpath {command}: cannot write {path}: {exc}', file=sys.stderr)
        return False
    return True
