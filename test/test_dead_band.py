"""Table 3's dead band: one number, between the grades taken as level and as a slope."""

from __future__ import annotations

import math

import pytest

from bendpath_ros.core.advisor import AdvisorConfig
from bendpath_ros.core.slope import SlopeConfig, motion_for_slope
from bendpath_ros.core.types import DEAD_BAND_RAD


@pytest.mark.parametrize('deg', [0.0, 0.5, 1.0, 1.5, -1.5])
def test_a_level_grade_is_maintain(deg):
    # within 1.5 deg: the grades the evaluation (and a robot) treats as level ground
    assert motion_for_slope(math.radians(deg)) == 'maintain'


@pytest.mark.parametrize('deg, motion', [(3.0, 'accelerate'), (5.0, 'accelerate'),
                                         (-3.0, 'brake'), (-8.0, 'brake')])
def test_a_slope_beyond_three_degrees_is_acted_on(deg, motion):
    assert motion_for_slope(math.radians(deg)) == motion


def test_the_single_image_rule_and_the_advisor_share_the_band():
    assert SlopeConfig().dead_band_rad == DEAD_BAND_RAD
    assert AdvisorConfig().slope_enter_rad == DEAD_BAND_RAD
    assert AdvisorConfig().slope_exit_rad < DEAD_BAND_RAD
