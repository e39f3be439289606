"""Gait metrics on synthetic trajectories: real steps versus feet chattering while the torso skids."""

import numpy as np
import pytest

from dqn_decision.metrics import gait_metrics
from sim_bridge import robot

DT = 0.002
HIPS = robot.HIP_OFFSETS_M


def trace(seconds, torso_x, feet_x, feet_z, contacts, roll=None):
    t = np.arange(int(seconds / DT)) * DT
    n = len(t)
    torso = np.zeros((n, 3))
    torso[:, 0] = torso_x(t)
    torso[:, 2] = 0.7
    rpy = np.zeros((n, 3))
    if roll is not None:
        rpy[:, 0] = roll(t)
    hips = torso[:, None, :] + HIPS[None, :, :]
    feet = np.zeros((n, 4, 3))
    for leg in range(4):
        feet[:, leg, 0] = feet_x(t, leg)
        feet[:, leg, 1] = HIPS[leg, 1]
        feet[:, leg, 2] = feet_z(t, leg)
    return {"time_s": t, "torso_m": torso, "rpy_rad": rpy, "feet_m": feet, "hips_m": hips,
            "contacts": np.stack([contacts(t, leg) for leg in range(4)], axis=1)}


def walking(seconds=4.0, speed=1.0, period=0.5):
    def phase(t, leg):
        return (t / period + (0.5 if leg in (1, 2) else 0.0)) % 1.0

    def contacts(t, leg):
        return phase(t, leg) < 0.5

    def feet_x(t, leg):
        # Stance: foot fixed in the world; swing: it moves at twice the body speed.
        cycle = np.floor(t / period + (0.5 if leg in (1, 2) else 0.0))
        p = phase(t, leg)
        stride = speed * period
        base = HIPS[leg, 0] + cycle * stride
        return np.where(p < 0.5, base, base + stride * (p - 0.5) * 2.0)

    def feet_z(t, leg):
        p = phase(t, leg)
        return np.where(p < 0.5, robot.TOE_RADIUS_M, robot.TOE_RADIUS_M + 0.05 * np.sin(np.pi * (p - 0.5) * 2.0))

    return trace(seconds, lambda t: speed * t, feet_x, feet_z, contacts)


def chattering(seconds=4.0, speed=1.0):
    def contacts(t, leg):
        return np.ones_like(t, dtype=bool)

    return trace(seconds, lambda t: speed * t, lambda t, leg: HIPS[leg, 0] + speed * t + 0.003 * np.sin(60 * t),
                 lambda t, leg: np.full_like(t, robot.TOE_RADIUS_M), contacts)


def test_real_walk():
    m = gait_metrics(walking(), fell=False)
    assert m.forward_speed_mps == pytest.approx(1.0, rel=0.01)
    assert m.stride_length_m == pytest.approx(0.5, abs=0.02)
    assert m.foot_clearance_m == pytest.approx(0.05, abs=0.005)
    assert m.touchdown_rate_hz == pytest.approx(2.0, rel=0.1)
    assert m.stance_slip_mps < 0.05
    assert m.slip_ratio < 0.05
    assert m.foot_x_max_m - m.foot_x_min_m == pytest.approx(0.9 * 0.25, abs=0.02)  # p5..p95 of a 0.25 m sweep


def test_chattering_feet_and_skidding_torso_are_exposed():
    m = gait_metrics(chattering(), fell=False)
    assert m.forward_speed_mps == pytest.approx(1.0, rel=0.01)
    assert m.stride_length_m == 0.0
    assert m.touchdown_rate_hz == 0.0
    assert m.slip_ratio > 0.9


def test_attitude_statistics_and_fall():
    rec = walking(seconds=2.0)
    rec["rpy_rad"][:, 0] = np.linspace(-0.1, 0.05, len(rec["time_s"]))
    m = gait_metrics(rec, fell=True)
    assert m.roll_max_rad == pytest.approx(0.1)
    assert 0.08 < m.roll_p95_rad < 0.1
    assert m.fell and m.fall_time_s == pytest.approx(m.duration_s)
