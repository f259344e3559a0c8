"""Bending-path stages of the paper (Sec. 3.2-3.5): clusters, sub-clusters, pairs, surfaces.

One module per stage, each a pure vectorised function with a frozen config dataclass:

- :mod:`.clusters` — Eq. 9-11, Table 1;
- :mod:`.subclusters` — Eq. 12-15, Table 2;
- :mod:`.pairs` — Eq. 16-24;
- :mod:`.surfaces` — Eq. 25-30;
- :mod:`.manhattan` — Manhattan surfaces (floor, sides, overhead) from the LVP.
"""
