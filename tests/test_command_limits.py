"""Limits on commands and parameters without ROS: target ranges with a tolerance, gain ranges, parameter errors by name."""

from __future__ import annotations

import math

import numpy as np
import pytest

from joint_executor.node_config import ExecutorNodeConfig, check_gain_ranges, gain_ranges
from joint_executor.pd import InvalidCommand, PDController, PDGains
from dog_common.robots import BIONIC_DOG as robot
from dog_common.params import dataclass_from_values, specs_from_dataclass

LOWER, UPPER, HOME = robot.joint_limits_and_home()


def controller() -> PDController:
    return PDController(PDGains(), LOWER, UPPER)


def test_targets_within_the_tolerance_are_clamped():
    pd = controller()
    targets = HOME.copy()
    targets[3] = UPPER[3] + 0.049
    targets[7] = LOWER[7] - 0.049
    out = pd.check_targets(targets, 0.05)
    assert out[3] == UPPER[3] and out[7] == LOWER[7]
    assert np.array_equal(np.delete(out, [3, 7]), np.delete(HOME, [3, 7]))


@pytest.mark.parametrize("index, offset", [(0, 0.051), (11, -0.051), (5, 1e9)])
def test_targets_beyond_the_tolerance_are_rejected_whole(index, offset):
    pd = controller()
    targets = HOME.copy()
    targets[index] = (UPPER[index] if offset > 0 else LOWER[index]) + offset
    with pytest.raises(InvalidCommand) as err:
        pd.check_targets(targets, 0.05)
    assert err.value.reason == "out_of_range"
    assert f"index {index}" in str(err.value) and "1 outside" in str(err.value)


def test_zero_tolerance_rejects_anything_outside():
    pd = controller()
    targets = HOME.copy()
    targets[2] = UPPER[2] + 1e-6
    with pytest.raises(InvalidCommand, match="outside the joint ranges"):
        pd.check_targets(targets, 0.0)
    assert np.array_equal(pd.check_targets(UPPER, 0.0), UPPER)


@pytest.mark.parametrize("values, reason", [([0.0] * 11, "length"), ([math.nan] + [0.0] * 11, "non_finite"),
                                            ([math.inf] * 12, "non_finite"), (["a"] * 12, "not_numeric")])
def test_rejection_reasons(values, reason):
    with pytest.raises(InvalidCommand) as err:
        controller().check_targets(values, 0.05)
    assert err.value.reason == reason


def test_validate_targets_still_clamps_for_the_env():
    far = UPPER + 1.0
    assert np.array_equal(controller().validate_targets(far), UPPER), "the env's clamping is unchanged"


def test_gain_ranges_are_inclusive_and_name_the_parameter():
    for name, (low, high) in gain_ranges().items():
        check_gain_ranges(PDGains(**{name: low}))
        check_gain_ranges(PDGains(**{name: high}))
        for bad in (low * 0.99, high * 1.01):
            with pytest.raises(ValueError, match=rf"^parameter {name}: every value must lie in"):
                check_gain_ranges(PDGains(**{name: bad}))
    per_joint = [300.0] * 11 + [601.0]
    with pytest.raises(ValueError, match="kp_nm_per_rad"):
        check_gain_ranges(PDGains(kp_nm_per_rad=tuple(per_joint)))
    check_gain_ranges(PDGains())


def test_gain_parameters_take_one_value_or_a_list():
    specs = {s.name: s for s in specs_from_dataclass(PDGains)}
    assert all(s.scalar_or_list for s in specs.values())
    assert not any(s.scalar_or_list for s in specs_from_dataclass(ExecutorNodeConfig))
    gains = dataclass_from_values(PDGains, {"kp_nm_per_rad": [310] * 12, "kd_nms_per_rad": 9})
    assert gains.kp_nm_per_rad == (310.0,) * 12 and isinstance(gains.kp_nm_per_rad[0], float)
    assert gains.kd_nms_per_rad == 9.0
    with pytest.raises(ValueError, match="parameter kd_nms_per_rad: expected a number or a list of numbers"):
        dataclass_from_values(PDGains, {"kd_nms_per_rad": "soft"})
    with pytest.raises(ValueError, match="parameter kp_nm_per_rad: expected a number or a list"):
        dataclass_from_values(PDGains, {"kp_nm_per_rad": [300.0, True]})


def test_a_refused_parameter_is_named_alone():
    values = {"mode": "realtime", "target_timeout_s": 0.5, "hold_after_s": -1.0, "hold_settle_s": 0.2}
    with pytest.raises(ValueError) as err:
        dataclass_from_values(ExecutorNodeConfig, values)
    assert str(err.value).startswith("parameter hold_after_s:")
    assert "target_timeout_s" not in str(err.value) and "mode" not in str(err.value)


def test_hold_after_must_be_longer_than_a_decision_period():
    ExecutorNodeConfig(hold_after_s=0.051, max_target_age_steps=0)
    for bad in (0.05, 0.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="hold_after_s"):
            ExecutorNodeConfig(hold_after_s=bad)
    assert ExecutorNodeConfig().hold_after_s == 2 * ExecutorNodeConfig().decision_period_s


def test_max_target_age_lies_between_a_decision_period_and_the_hold():
    assert ExecutorNodeConfig().max_target_age_steps == 30
    ExecutorNodeConfig(max_target_age_steps=25)
    ExecutorNodeConfig(max_target_age_steps=49)
    ExecutorNodeConfig(max_target_age_steps=0)
    for bad in (24, 50, -1):
        with pytest.raises(ValueError, match="max_target_age_steps must be 0 .off. or at least one decision period"):
            ExecutorNodeConfig(max_target_age_steps=bad)
    with pytest.raises(ValueError, match="fewer than hold_after_s .30 steps."):
        ExecutorNodeConfig(hold_after_s=0.06)
