"""Per-robot constants of the Bionic Dog: joint order, legs, geometry, limits and the model file."""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

LEGS = ("fl", "fr", "hl", "hr")
"""Legs in order: front-left, front-right, hind-left, hind-right."""

JOINTS_PER_LEG = ("hip", "knee", "ankle")
"""Pitch joints of one leg, from the torso outwards."""

JOINT_NAMES = tuple(f"{leg}_{joint}" for leg in LEGS for joint in JOINTS_PER_LEG)
"""The one joint order used everywhere (leg-major): fl_hip, fl_knee, fl_ankle, fr_hip, ..., hr_ankle."""

NUM_JOINTS = len(JOINT_NAMES)

FOOT_SITES = tuple(f"{leg}_foot" for leg in LEGS)
"""Sites at the centre of each toe sphere, in leg order."""

TORSO_BODY = "torso"
IMU_SITE = "imu"
HOME_KEYFRAME = "home"

HIP_OFFSETS_M = np.array([[0.33, 0.17, 0.0], [0.33, -0.17, 0.0], [-0.33, 0.17, 0.0], [-0.33, -0.17, 0.0]])
"""Hip joint positions in the torso frame, in leg order."""

THIGH_LENGTH_M = 0.30
SHANK_LENGTH_M = 0.30
FOOT_LENGTH_M = 0.12
TOE_RADIUS_M = 0.025

HOME_TORSO_HEIGHT_M = 0.70
"""Torso-centre height of the home keyframe (the paper's ~0.7 m)."""

TORQUE_LIMIT_NM = 80.0
"""Actuator limit of every joint (MJCF ctrlrange)."""

PHYSICS_DT_S = 0.002
"""MuJoCo timestep of the model (500 Hz)."""

DECISION_PERIOD_S = 0.05
"""Default time between two decisions (the paper's 20 Hz); targets are held in between."""

PAPER_JOINT_ORDER = tuple(f"{leg}_{joint}" for joint in JOINTS_PER_LEG for leg in LEGS)
"""The paper's joint-major order [q_n1..q_n4, q_m1..q_m4, q_k1..q_k4] (n hip, m knee, k ankle)."""


def model_path() -> Path:
    """Path of the MJCF model shipped as package data."""
    return Path(__file__).resolve().parent / "robots" / "bionic_dog" / "bionic_dog.xml"


@lru_cache(maxsize=1)
def joint_limits_and_home() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower and upper joint limits and the home stance (rad) of the shipped model, in JOINT_NAMES order."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(model_path()))
    lower, upper = model.jnt_range[1:, 0].copy(), model.jnt_range[1:, 1].copy()
    home = model.keyframe(HOME_KEYFRAME).qpos[7:].copy()
    for array in (lower, upper, home):
        array.setflags(write=False)
    return lower, upper, home


def leg_ik(foot_x_m: float, foot_z_m: float) -> tuple[float, float, float]:
    """Hip, knee and ankle angles (rad) that put the toe centre at (x, z) from the hip, foot segment vertical.

    x is forward and z up in the torso frame. The knee bends forwards (positive knee angle); the ankle keeps
    the foot segment vertical. Points out of reach are pulled onto the reachable boundary.
    """
    ax, az = foot_x_m, foot_z_m + FOOT_LENGTH_M
    reach = THIGH_LENGTH_M + SHANK_LENGTH_M
    dist = math.hypot(ax, az)
    dist = min(max(dist, 1e-6), reach - 1e-6)
    cos_knee = (dist**2 - THIGH_LENGTH_M**2 - SHANK_LENGTH_M**2) / (2 * THIGH_LENGTH_M * SHANK_LENGTH_M)
    knee = math.acos(max(-1.0, min(1.0, cos_knee)))
    phi = math.atan2(-ax, -az)
    alpha = math.atan2(SHANK_LENGTH_M * math.sin(knee), THIGH_LENGTH_M + SHANK_LENGTH_M * math.cos(knee))
    hip = phi - alpha
    return hip, knee, -(hip + knee)


def leg_fk(hip_rad: float, knee_rad: float, ankle_rad: float) -> tuple[float, float]:
    """Toe-centre (x, z) relative to the hip in the torso frame, for the given leg angles."""
    a1, a2, a3 = hip_rad, hip_rad + knee_rad, hip_rad + knee_rad + ankle_rad
    x = -(THIGH_LENGTH_M * math.sin(a1) + SHANK_LENGTH_M * math.sin(a2) + FOOT_LENGTH_M * math.sin(a3))
    z = -(THIGH_LENGTH_M * math.cos(a1) + SHANK_LENGTH_M * math.cos(a2) + FOOT_LENGTH_M * math.cos(a3))
    return x, z
