"""The gait generators by value: each leg's foot where its phase puts it, through the legs' kinematics, for the paper's
planar legs and for legs with hip abduction."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG, LegKinematics
from dqn_decision.gait import GAIT_PHASE_OFFSETS, TrotConfig, foot_offset, trot_targets

SIDE_M = 0.08
ABDUCTION = SimpleNamespace(
    kinematics=LegKinematics("roll_pitch_pitch", [[[0.0, side, 0.0], [0.0, 0.0, -0.35], [0.0, 0.0, -0.35]]
                                                  for side in (SIDE_M, -SIDE_M, SIDE_M, -SIDE_M)]),
    num_joints=12, leg_is_left=(True, False, True, False))
"""A robot with hip abduction (roll, then two pitch joints), as a user's robot spec gives one."""


def feet(robot, targets):
    """(x, y, z) of each foot by forward kinematics (y = 0: under the thigh joint)."""
    return np.array([robot.kinematics.fk(leg, *targets[3 * leg: 3 * leg + 3]) for leg in range(4)])


@pytest.mark.parametrize("gait", ["trot", "walk"])
@pytest.mark.parametrize("robot", [BIONIC_DOG, ABDUCTION], ids=["planar", "abduction"])
def test_each_foot_is_where_its_phase_puts_it(robot, gait):
    config = TrotConfig(gait=gait, stance_height_m=0.6)
    for phase in (0.1, 0.3, 0.65):
        got = feet(robot, trot_targets(phase, 0.2, config, robot=robot))
        for leg, offset in enumerate(GAIT_PHASE_OFFSETS[gait]):
            x, z = foot_offset((phase + offset) % 1.0, 0.2, config)
            np.testing.assert_allclose(got[leg], (x, 0.0, z), atol=1e-9, err_msg=f"{gait} leg {leg} at {phase}")


def test_the_roll_reflex_lengthens_the_right_legs_of_either_robot():
    config = TrotConfig(stance_height_m=0.6)
    for robot in (BIONIC_DOG, ABDUCTION):
        plain = feet(robot, trot_targets(0.2, 0.1, config, robot=robot))
        reflex = feet(robot, trot_targets(0.2, 0.1, config, 0.02, robot=robot))
        np.testing.assert_allclose(reflex[:, 2] - plain[:, 2], [0.02, -0.02, 0.02, -0.02], atol=1e-9)
        np.testing.assert_allclose(reflex[:, :2], plain[:, :2], atol=1e-9)
