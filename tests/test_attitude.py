"""The fall rule shared by the env and the sim node (dog_common.attitude.has_fallen), at its boundaries."""

from __future__ import annotations

import pytest

from dog_common.attitude import has_fallen


@pytest.mark.parametrize("height_m, roll_rad, pitch_rad, fallen", [
    (0.20, 0.0, 0.0, False),
    (0.10, 0.0, 0.0, False),  # at the fall height: still standing
    (0.0999, 0.0, 0.0, True),
    (0.20, 0.8, 0.0, False),  # at the fall angle: still standing
    (0.20, -0.8001, 0.0, True),
    (0.20, 0.0, 0.8, False),
    (0.20, 0.0, 0.8001, True),
    (0.20, 0.0, -0.8001, True),
])
def test_fallen_when_below_the_fall_height_or_tipped_past_the_fall_angle_on_either_axis(height_m, roll_rad, pitch_rad,
                                                                                       fallen):
    assert has_fallen(height_m, roll_rad, pitch_rad, fall_height_m=0.10, fall_angle_rad=0.8) is fallen
