"""Forest road understanding (the forest-road paper, seed 001), one module per stage.

:func:`understand_forest` runs the whole pipeline; the stages are :mod:`.trunks`
(Eq. 3-6), :mod:`.contour` (Eq. 7-11), :mod:`.evidence` (Eq. 12-15), :mod:`.road`
(Eq. 16), and the cues beyond the paper :mod:`.road_vp`, :mod:`.colour`, :mod:`.temporal`.
"""

from bendpath_ros.core.forest.understand import ForestConfig, understand_forest

__all__ = ['ForestConfig', 'understand_forest']
