"""Policy observations built from plain arrays, so the env and the decision node build them the same way."""

from __future__ import annotations

import math

import numpy as np

from dog_common.attitude import quat_to_rpy
from dog_common.robots import BIONIC_DOG, RobotSpec

HEADING_ERROR_LIMIT_RAD = 0.5
"""The command observation's heading error is clipped to ±this."""

JOINT_VELOCITY_SCALE = 0.1
"""Joint velocities are multiplied by this in the extended observation (rad/s → order 1)."""



def _paper(robot: RobotSpec) -> list[tuple[str, int, str]]:
    """[a_t, a_{t−1}]: the joint targets of this decision and of the one before."""
    n = robot.num_joints
    return [("joint_targets_now", n, "rad, joint order"), ("joint_targets_previous", n, "rad, joint order")]


def _extended(robot: RobotSpec) -> list[tuple[str, int, str]]:
    """The paper's, then roll and pitch, gyro, joint positions and velocities, gait phase and stride."""
    n = robot.num_joints
    return _paper(robot) + [
        ("imu_roll_pitch", 2, "rad"), ("imu_angular_velocity", 3, "rad/s, body x y z"),
        ("joint_positions", n, "rad, joint order"), ("joint_velocities_x0.1", n, "0.1 rad/s, joint order"),
        ("phase_sin_cos_stride", 3, "sin, cos of 2π·phase; stride m")]


def _command(robot: RobotSpec) -> list[tuple[str, int, str]]:
    """The extended one, then the steering state, the velocity command and the heading error (command_features)."""
    return _extended(robot) + [
        ("stride_difference", 1, "m, (right − left)/2"), ("swing_scale", 1, "0–1"),
        ("command_forward", 1, "m/s"), ("command_yaw_rate", 1, "rad/s"),
        ("heading_error", 1, f"rad, clipped to ±{HEADING_ERROR_LIMIT_RAD}")]


OBSERVATIONS = {"paper": _paper, "extended": _extended, "command": _command}
"""Observation kind → its blocks (name, size, unit) for a robot; build_observation fills them in this order."""


def observation_layout(kind: str, robot: RobotSpec = BIONIC_DOG) -> list[dict]:
    """The observation's blocks in order: name, first index, length, unit."""
    if kind not in OBSERVATIONS:
        raise ValueError(f"unknown observation {kind!r}; choose one of {tuple(OBSERVATIONS)}")
    out, start = [], 0
    for name, size, unit in OBSERVATIONS[kind](robot):
        out.append({"name": name, "start": start, "size": size, "unit": unit})
        start += size
    return out


def observation_size(kind: str, robot: RobotSpec = BIONIC_DOG) -> int:
    """Length of the observation vector of `kind`."""
    return sum(block["size"] for block in observation_layout(kind, robot))


def sensor_slices(robot: RobotSpec = BIONIC_DOG) -> dict[str, slice]:
    """Where the extended and command observations hold the sensor readings (for sensor noise)."""
    blocks = {b["name"]: slice(b["start"], b["start"] + b["size"]) for b in observation_layout("extended", robot)}
    return {"roll_pitch": blocks["imu_roll_pitch"], "gyro": blocks["imu_angular_velocity"],
            "joint_positions": blocks["joint_positions"], "joint_velocities": blocks["joint_velocities_x0.1"]}


SENSOR_SLICES = sensor_slices()
"""sensor_slices() of the default robot."""


def build_observation(
    kind: str,
    targets_now_rad: np.ndarray,
    targets_prev_rad: np.ndarray,
    imu_orientation_wxyz=None,
    imu_angular_velocity_radps=None,
    joint_positions_rad=None,
    joint_velocities_radps=None,
    phase: float = 0.0,
    stride_m: float = 0.0,
    command_features=None,
) -> np.ndarray:
    """`paper`: [a_t, a_{t−1}] (24); `extended` adds roll, pitch, gyro, joint positions and velocities, phase, stride;
    `command` adds `command_features` (command_features())."""
    parts = [targets_now_rad, targets_prev_rad]
    if kind in ("extended", "command"):
        w, x, y, z = imu_orientation_wxyz
        roll, pitch, _ = quat_to_rpy(w, x, y, z)
        angle = 2.0 * math.pi * phase
        parts += [
            (roll, pitch),
            imu_angular_velocity_radps,
            joint_positions_rad,
            np.asarray(joint_velocities_radps) * JOINT_VELOCITY_SCALE,
            (math.sin(angle), math.cos(angle), stride_m),
        ]
        if kind == "command":
            parts.append(command_features)
    elif kind != "paper":
        raise ValueError(f"unknown observation {kind!r}; choose one of {tuple(OBSERVATIONS)}")
    return np.concatenate([np.asarray(p, dtype=np.float64).ravel() for p in parts]).astype(np.float32)


def command_features(stride_difference_m: float, swing_scale: float, forward_cmd_mps: float, yaw_cmd_radps: float,
                     heading_error_rad: float) -> tuple[float, float, float, float, float]:
    """What the command observation adds: the steering state, the command, the heading error (clipped)."""
    limit = HEADING_ERROR_LIMIT_RAD
    return (stride_difference_m, swing_scale, forward_cmd_mps, yaw_cmd_radps, min(max(heading_error_rad, -limit), limit))
