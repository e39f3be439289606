"""Settings of the joint_executor node (ROS-free); its ROS parameters are generated from these dataclasses."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dog_common.params import (EXECUTORS, TIMINGS, ParamSpec, check_choice, check_positive, decision_steps,
                               specs_from_dataclass)
from dog_common.robots import BIONIC_DOG, DEFAULT_ROBOT, RobotSpec, get_robot

from .pd import PDGains


@dataclass(frozen=True)
class ExecutorNodeConfig:
    """How the joint_executor node runs."""

    robot: str = DEFAULT_ROBOT
    """Robot driven: a name in dog_common.robots.ROBOTS (bionic_dog: the paper's dog) or a robot spec file (.yaml)."""
    mode: str = "lockstep"
    """lockstep: at each decision boundary wait (up to target_timeout_s) for the targets computed from that state; realtime: always use the newest targets."""
    target_timeout_s: float = 0.5
    """Hold the measured pose when the targets waited for have not come for this long (wall seconds; lockstep: a decision step's, realtime: ones within max_target_age_steps); resume on the next valid one."""
    hold_after_s: float = 0.1
    """realtime: hold the measured pose when no valid joint_targets arrived for this long in sim time (two decision periods; with max_target_age_steps on, the wait for fresh targets comes first); resume on the next valid one."""
    max_target_age_steps: int = 30
    """realtime: use targets computed from a state at most this many physics steps old (one decision period plus 5 steps, 10 ms, of latency); older ones make the executor wait (up to target_timeout_s, then hold) for newer targets, so sim time slips instead of walking on stale ones; below hold_after_s (0 = off)."""
    target_tolerance_rad: float = 0.05
    """joint_targets with a value outside its joint's range by more than this are rejected whole (within it they are clamped)."""
    hold_settle_s: float = 0.2
    """While holding, move from the latched measured pose to the home stance over this long (sim seconds; 0 = keep the measured pose)."""
    decision_period_s: float = BIONIC_DOG.decision_period_s
    """Period of the decision node's targets (lockstep: where new targets are due)."""
    executor: str = "events"
    """rclpy executor driving the node through spin_once: events (rclpy.experimental.EventsExecutor) or single."""
    stats_path: str = ""
    """Write timing statistics (JSON: state → targets latency at decision steps) here at shutdown; empty = none."""
    diagnostics_period_s: float = 1.0
    """Publish /diagnostics (rejected messages per topic and reason, holds) every this many wall seconds (0 = never)."""

    def __post_init__(self) -> None:
        check_choice("mode", self.mode, TIMINGS)
        check_choice("executor", self.executor, EXECUTORS)
        check_positive("target_timeout_s", self.target_timeout_s)
        check_positive("hold_settle_s", self.hold_settle_s, allow_zero=True)
        check_positive("diagnostics_period_s", self.diagnostics_period_s, allow_zero=True)
        check_positive("decision_period_s", self.decision_period_s)
        check_positive("target_tolerance_rad", self.target_tolerance_rad, allow_zero=True)
        dt_s = get_robot(self.robot).physics_dt_s
        decision_steps(self.decision_period_s, dt_s)
        if not (math.isfinite(self.hold_after_s) and self.hold_after_s > self.decision_period_s):
            raise ValueError(f"hold_after_s must be longer than one decision period ({self.decision_period_s} s), "
                             f"got {self.hold_after_s!r}")
        period, hold = decision_steps(self.decision_period_s, dt_s), self.hold_after_s / dt_s
        if self.max_target_age_steps != 0 and not period <= self.max_target_age_steps < hold:
            raise ValueError(f"max_target_age_steps must be 0 (off) or at least one decision period ({period} steps) "
                             f"and fewer than hold_after_s ({hold:g} steps), got {self.max_target_age_steps!r}")


def gain_ranges(robot: RobotSpec = BIONIC_DOG) -> dict[str, tuple[float, float]]:
    """Accepted range of each PD parameter of the node (every joint's value), from the robot's spec."""
    return {"kp_nm_per_rad": robot.kp_range_nm_per_rad, "kd_nms_per_rad": robot.kd_range_nms_per_rad,
            "torque_limit_nm": robot.torque_range_nm}


def check_gain_ranges(gains, robot: RobotSpec = BIONIC_DOG) -> None:
    """Raise ValueError naming the first PD parameter (of a PDGains) whose values leave the robot's gain ranges."""
    for name, (low, high) in gain_ranges(robot).items():
        values = gains.vector(name)
        if np.any(values < low) or np.any(values > high):
            raise ValueError(f"parameter {name}: every value must lie in [{low:g}, {high:g}], got {getattr(gains, name)!r}")


def parameter_specs() -> list[ParamSpec]:
    """All parameters of the node, generated from its dataclasses."""
    return (specs_from_dataclass(ExecutorNodeConfig, live=("target_timeout_s", "hold_after_s", "target_tolerance_rad",
                                                                    "max_target_age_steps"))
            + specs_from_dataclass(PDGains, read_only=False))
