"""Ground truth kept beside a generated bag: one CSV row per image message.

A bag made from the synthetic generator knows, for every frame, the true sloping gradient
G of the path ahead and which part of the drive it belongs to.  It is written as
``truth.csv`` inside a rosbag2 bag directory (rosbag2 readers ignore files that
``metadata.yaml`` does not list) or as ``<name>.truth.csv`` beside a bare storage file, so
the truth travels with the bag when it is copied.

Columns
-------
``index``      0-based message index in the bag's image topic.
``stamp_ns``   the image header stamp, nanoseconds (join key with any output).
``slope_rad``  true G (Eq. 33 of the bending paper), radians, positive uphill; empty if
               unknown.
``motion``     Table 3 motion of the true slope (``brake`` / ``accelerate`` /
               ``maintain``); empty if unknown.
``segment``    free text naming the part of the drive (``flat``, ``up``, ``bend`` ...).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

FIELDS = ('index', 'stamp_ns', 'slope_rad', 'motion', 'segment')


@dataclass(frozen=True)
class TruthRow:
    """Ground truth of one frame (see the module docstring for the columns)."""

    index: int
    stamp_ns: int
    slope_rad: float | None
    motion: str | None
    segment: str = ''


def truth_path(bag: str | Path) -> Path:
    """Return where the truth CSV of ``bag`` lives (inside a bag directory, else beside)."""
    bag = Path(bag)
    if bag.is_dir() or not bag.suffix:
        return bag / 'truth.csv'
    return bag.with_name(bag.stem + '.truth.csv')


def write_truth(bag: str | Path, rows: list[TruthRow]) -> Path:
    """Write ``rows`` as the truth CSV of ``bag``; return the CSV path."""
    path = truth_path(bag)
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(FIELDS)
        for row in rows:
            writer.writerow([row.index, row.stamp_ns,
                             '' if row.slope_rad is None else repr(float(row.slope_rad)),
                             row.motion or '', row.segment])
    return path


def read_truth(bag: str | Path) -> dict[int, TruthRow] | None:
    """Return the truth of ``bag`` keyed by stamp (ns), or None when it has none.

    Raises
    ------
    ValueError
        A truth CSV that exists but lacks the columns above or has a bad number.
    """
    path = truth_path(bag)
    if not path.is_file():
        return None
    rows: dict[int, TruthRow] = {}
    with open(path, newline='') as stream:
        reader = csv.DictReader(stream)
        missing = set(FIELDS) - set(reader.fieldnames or ())
        if missing:
            raise ValueError(f'{path}: missing column(s) {sorted(missing)}')
        for line, rec in enumerate(reader, start=2):
            try:
                slope = float(rec['slope_rad']) if rec['slope_rad'] else None
                row = TruthRow(int(rec['index']), int(rec['stamp_ns']),
                               slope if slope is None or math.isfinite(slope) else None,
                               rec['motion'] or None, rec['segment'])
            except ValueError as err:
                raise ValueError(f'{path}:{line}: {err}') from None
            rows[row.stamp_ns] = row
    return rows
