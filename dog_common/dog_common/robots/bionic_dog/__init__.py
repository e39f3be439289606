"""The paper's Bionic Dog: 12 pitch joints (hip, knee, ankle per leg), torque motors of ±80 N·m, 23.2 kg."""

from __future__ import annotations

from pathlib import Path

from ..spec import LegSpec, RobotSpec

LEGS = ("fl", "fr", "hl", "hr")
JOINTS_PER_LEG = ("hip", "knee", "ankle")

SPEC = RobotSpec(
    name="bionic_dog",
    model_file=Path(__file__).resolve().parent / "bionic_dog.xml",
    legs=tuple(LegSpec(name=leg, left=leg[1] == "l", front=leg[0] == "f",
                       joints=tuple(f"{leg}_{joint}" for joint in JOINTS_PER_LEG),
                       foot_site=f"{leg}_foot", foot_geom=f"{leg}_toe") for leg in LEGS),
    leg_layout="pitch_pitch_pitch",
    decision_period_s=0.05,
    stance_height_m=0.70 - 0.025,
    pd_kp_nm_per_rad=300.0,
    pd_kd_nms_per_rad=8.0,
    fall_height_m=0.40,
    fall_angle_rad=0.7,
    stride_band_m=(0.08, 0.15),
    payload_kg=(-1.0, 3.0),
    com_offset_m=0.02,
    paper_joint_names=tuple(f"{leg}_{joint}" for joint in JOINTS_PER_LEG for leg in LEGS),
)
"""The default robot: the paper's dog, built for this project (MJCF in this folder)."""
