"""Policy observations built from plain arrays, so the env and the decision node build them the same way."""

from __future__ import annotations

import math

import numpy as np

from dog_common.attitude import quat_to_rpy

OBSERVATIONS = ("paper", "extended", "command")

HEADING_ERROR_LIMIT_RAD = 0.5
"""The command observation's heading error is clipped to ±this."""

JOINT_VELOCITY_SCALE = 0.1
"""Joint velocities are multiplied by this in the extended observation (rad/s → order 1)."""

SENSOR_SLICES = {"roll_pitch": slice(24, 26), "gyro": slice(26, 29), "joint_positions": slice(29, 41),
                 "joint_velocities": slice(41, 53)}
"""Where the extended and command observations hold the sensor readings (for sensor noise)."""


def observation_size(kind: str) -> int:
    """Length of the observation vector of `kind`."""
    if kind == "paper":
        return 24
    if kind == "extended":
        return 24 + 2 + 3 + 12 + 12 + 3
    if kind == "command":
        return observation_size("extended") + 5
    raise ValueError(f"unknown observation {kind!r}; choose one of {OBSERVATIONS}")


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
        raise ValueError(f"unknown observation {kind!r}; choose one of {OBSERVATIONS}")
    return np.concatenate([np.asarray(p, dtype=np.float64).ravel() for p in parts]).astype(np.float32)


def command_features(stride_difference_m: float, swing_scale: float, forward_cmd_mps: float, yaw_cmd_radps: float,
                     heading_error_rad: float) -> tuple[float, float, float, float, float]:
    """What the command observation adds: the steering state, the command, the heading error (clipped)."""
    limit = HEADING_ERROR_LIMIT_RAD
    return (stride_difference_m, swing_scale, forward_cmd_mps, yaw_cmd_radps, min(max(heading_error_rad, -limit), limit))
