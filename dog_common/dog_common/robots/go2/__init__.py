"""Unitree Go2: hip abduction, thigh and calf per leg, torque motors of 23.7/23.7/45.43 N·m, 15.2 kg (MJCF here)."""

from __future__ import annotations

from pathlib import Path

from ..spec import LegSpec, RobotSpec

LEGS = ("FL", "FR", "RL", "RR")
"""The project's leg order (front-left, front-right, hind-left, hind-right) with Unitree's leg names."""
JOINTS_PER_LEG = ("hip", "thigh", "calf")
TORQUE_LIMITS_PER_LEG_NM = (23.7, 23.7, 45.43)
"""Menagerie's motor control ranges (hip, thigh, calf)."""

SPEC = RobotSpec(
    name="go2",
    model_file=Path(__file__).resolve().parent / "go2.xml",
    legs=tuple(LegSpec(name=leg, left=leg[1] == "L", front=leg[0] == "F",
                       joints=tuple(f"{leg}_{joint}_joint" for joint in JOINTS_PER_LEG),
                       foot_site=f"{leg}_foot", foot_geom=f"{leg}_foot") for leg in LEGS),
    leg_layout="roll_pitch_pitch",
    torso_body="base",
    # MuJoCo Playground's Go1 (joystick.py), a robot of the same build: sim_dt 4 ms, ctrl_dt 20 ms, 5 physics steps
    # per decision.
    physics_dt_s=0.004,
    decision_period_s=0.02,
    # One value per joint (PDGains takes one or 12).
    torque_limit_nm=TORQUE_LIMITS_PER_LEG_NM * 4,
    # Hip height of the home keyframe: 0.287 m base less the 22 mm foot; thigh 0.899, calf -1.799 rad (Go1's legs).
    stance_height_m=0.287 - 0.022,
    # The Go1's pair (Menagerie's Go1 servo kp 100; its Go2 joint damping 2): the home pose sags 11 mm (0.067 rad at
    # the knees) in 2 s; Playground's Go1 Kp 35, Kd 0.5 sags 45 mm (0.27 rad), its policies' offsets doing the rest.
    pd_kp_nm_per_rad=100.0,
    pd_kd_nms_per_rad=2.0,
    # kp from Playground's Go1 35 to 1.5 times the default; kd from its 0.5 to 4 (a quarter of the explicit
    # stability bound 2·I/dt of the calf, I ≈ 0.016 kg·m² with armature); effort clamps from half the hip motors'
    # limit to the calf's.
    kp_range_nm_per_rad=(35.0, 150.0),
    kd_range_nms_per_rad=(0.5, 4.0),
    torque_range_nm=(11.85, 45.43),
    # The paper's dog's fall height as a share of its standing height (0.40 of 0.70 m), times 0.287 m; its angle.
    fall_height_m=0.16,
    fall_angle_rad=0.7,
    # The paper's dog's band as swing-toe speed (1.6–3.0 m/s over 50 ms), Froude-scaled by √(0.265 / 0.675 hip
    # height), over the 20 ms decision.
    stride_band_m=(0.020, 0.038),
    # Playground's Go1 randomization (randomize.py), the same-size robot: torso mass ±1 kg, centre of mass ±5 cm.
    payload_kg=(-1.0, 1.0),
    com_offset_m=0.05,
)
"""Unitree Go2: 4 ms physics, 20 ms decisions, torque PD kp 100, kd 2; sources in go2.xml and beside each field."""
