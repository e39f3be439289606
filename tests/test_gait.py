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


@pytest.mark.parametrize("robot", [BIONIC_DOG, ABDUCTION], ids=["planar", "abduction"])
def test_steering_targets_blend_the_trot_into_the_bound_with_a_stride_per_side(robot):
    """Each foot on the trot's path (foot_offset) with its side's stride, the blended duty factor and phase offset,
    and the toe lift scaled."""
    from dqn_decision.gait import BOUND_PHASE_OFFSETS, steering_targets

    config = TrotConfig(duty_factor=0.6, swing_height_m=0.08, stance_height_m=0.6, foot_x_offset_m=0.02)
    for mix in (0.0, 0.5, 1.0):
        for phase in (0.05, 0.35, 0.55, 0.9):
            got = feet(robot, steering_targets(phase, 0.1, -0.04, 0.5, config, mix, 0.3, 0.14, 0.01, robot))
            duty = 0.6 + mix * (0.3 - 0.6)
            side_config = TrotConfig(duty_factor=duty, swing_height_m=(0.08 + mix * (0.14 - 0.08)) * 0.5,
                                     stance_height_m=0.6, foot_x_offset_m=0.02)
            for leg, base in enumerate(GAIT_PHASE_OFFSETS["trot"]):
                left = robot.leg_is_left[leg]
                offset = base + mix * (BOUND_PHASE_OFFSETS[leg] - base)
                x, z = foot_offset((phase + offset) % 1.0, 0.1 if left else -0.04, side_config)
                z -= -0.01 if left else 0.01  # the right legs 0.01 m longer
                np.testing.assert_allclose(got[leg], (x, 0.0, z), atol=1e-9, err_msg=f"mix {mix} leg {leg} at {phase}")


def test_steering_targets_defaults_are_the_trot_without_reflex():
    from dqn_decision.gait import steering_targets

    config = TrotConfig()
    for phase in (0.2, 0.7):
        plain = steering_targets(phase, 0.1, 0.05, 1.0, config)
        np.testing.assert_array_equal(plain, steering_targets(phase, 0.1, 0.05, 1.0, config, 0.0, 0.4, 0.12, 0.0,
                                                              BIONIC_DOG))
        np.testing.assert_array_equal(steering_targets(phase, 0.1, 0.05, 1.0, config, 1.0),
                                      steering_targets(phase, 0.1, 0.05, 1.0, config, 1.0, 0.4, 0.12))
    np.testing.assert_allclose(steering_targets(0.3, 0.2, 0.2, 1.0, config), trot_targets(0.3, 0.2, config), atol=1e-12)


def test_an_unknown_gait_is_refused_by_name():
    with pytest.raises(ValueError, match=r"^TrotConfig\.gait must be one of \('trot', 'walk'\), got 'gallop'$"):
        TrotConfig(gait="gallop")
