"""Attitude of the torso: roll, pitch and yaw from a quaternion, and the fall rule."""

from __future__ import annotations

import math


def quat_to_rpy(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad, intrinsic Z-Y-X) of a unit quaternion."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def has_fallen(height_above_ground_m: float, roll_rad: float, pitch_rad: float, fall_height_m: float,
               fall_angle_rad: float) -> bool:
    """The fall rule of the env and the sim node: torso below fall_height_m above the local ground, or tipped over."""
    return height_above_ground_m < fall_height_m or abs(roll_rad) > fall_angle_rad or abs(pitch_rad) > fall_angle_rad
