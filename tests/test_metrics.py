"""Gait metrics on synthetic trajectories: real steps versus feet chattering while the torso skids."""

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG as robot
from dog_learning.metrics import gait_metrics

DT = 0.002
HIPS = robot.geometry.hip_offsets_m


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
        return np.where(p < 0.5, robot.geometry.foot_radius_m, robot.geometry.foot_radius_m + 0.05 * np.sin(np.pi * (p - 0.5) * 2.0))

    return trace(seconds, lambda t: speed * t, feet_x, feet_z, contacts)


def chattering(seconds=4.0, speed=1.0):
    def contacts(t, leg):
        return np.ones_like(t, dtype=bool)

    return trace(seconds, lambda t: speed * t, lambda t, leg: HIPS[leg, 0] + speed * t + 0.003 * np.sin(60 * t),
                 lambda t, leg: np.full_like(t, robot.geometry.foot_radius_m), contacts)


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
    assert m.stride_length_m == 0.0 and m.foot_clearance_m == 0.0
    assert m.touchdown_rate_hz == 0.0
    assert m.slip_ratio > 0.9


def test_attitude_statistics_and_fall():
    rec = walking(seconds=2.0)
    rec["rpy_rad"][:, 0] = np.linspace(-0.1, 0.05, len(rec["time_s"]))
    m = gait_metrics(rec, fell=True)
    assert m.roll_max_rad == pytest.approx(0.1)
    assert 0.08 < m.roll_p95_rad < 0.1
    assert m.fell and m.fall_time_s == pytest.approx(m.duration_s)


def _hand_made_trace():
    """400 samples from t = 1 s; four legs with known lift-offs, touchdowns, a debounced blip and a sliding foot."""
    n = 400
    t = 1.0 + np.arange(n) * DT
    torso = np.stack([2.0 + 0.5 * (t - 1.0), 0.3 - 0.1 * (t - 1.0), 0.7 + 0.01 * np.sin(7.0 * t)], axis=1)
    rpy = np.stack([0.03 * np.sin(5.0 * t) + 0.01, -0.02 * np.cos(3.0 * t), np.full(n, 0.3)], axis=1)
    hips = torso[:, None, :] + HIPS[None, :, :]
    feet = np.zeros((n, 4, 3))
    feet[:, :, 1] = hips[:, :, 1] + 0.02
    feet[:, :, 2] = robot.geometry.foot_radius_m
    contact = np.ones((n, 4), dtype=bool)
    i = np.arange(n)
    # leg 0: swing 100..199 (0.2 m forward, 0.06 m lift), stance after with a 3-sample blip at 250 (debounced away)
    contact[100:200, 0] = False
    contact[250:253, 0] = False
    feet[:, 0, 0] = np.where(i < 100, 2.4 + 1e-4 * (i - 100), np.where(i < 200, 2.4 + 0.2 * (i - 100) / 100,
                                                                      2.6 + 1e-4 * (i - 200)))
    feet[100:200, 0, 2] += 0.06 * np.sin(np.pi * (i[100:200] - 100) / 100)
    # leg 1: on for the first 3 samples only (kept: a first run is never debounced), swing 3..149 (0.3 m, 0.04 m),
    # in the air again for the last 10 samples (a lift-off without touchdown: no stride)
    contact[3:150, 1] = False
    contact[390:, 1] = False
    feet[:, 1, 0] = np.where(i < 3, 2.3, np.where(i < 150, 2.3 + 0.3 * (i - 3) / 147, 2.6))
    feet[3:150, 1, 2] += 0.04 * np.sin(np.pi * (i[3:150] - 3) / 147)
    # leg 2: on the ground, sliding forward at 0.1 m/s and sinking and rising 1 mm (not horizontal: not slip);
    # up for 380..396, then 3 samples down at the very end (debounced away: no touchdown, no stride)
    feet[:, 2, 0] = 1.5 + 0.1 * (t - 1.0)
    feet[:, 2, 2] += 0.001 * np.sin(40.0 * t)
    contact[380:397, 2] = False
    # leg 3: in the air until sample 50, then down: one touchdown, no stride; then a 5-sample step in place at
    # 300..304 (5 samples: kept) whose highest point is its last sample (0.02 m)
    contact[:50, 3] = False
    feet[:, 3, 0] = 1.2
    feet[:50, 3, 2] += 0.03
    contact[300:305, 3] = False
    feet[304, 3, 2] += 0.02
    return {"time_s": t, "torso_m": torso, "rpy_rad": rpy, "feet_m": feet, "hips_m": hips, "contacts": contact}


def _stance_speed(rec):
    """Mean horizontal toe speed over every pair of samples with the toe down at both."""
    speeds = []
    for leg in range(4):
        for k in range(len(rec["time_s"]) - 1):
            if rec["contacts"][k, leg] and rec["contacts"][k + 1, leg]:
                speeds.append(np.hypot(*(rec["feet_m"][k + 1, leg, :2] - rec["feet_m"][k, leg, :2])) / DT)
    return float(np.mean(speeds))


def test_every_metric_of_a_hand_made_trace():
    rec = _hand_made_trace()
    m = gait_metrics(rec, fell=True)
    duration = 399 * DT
    assert m.duration_s == pytest.approx(duration, abs=1e-12)
    assert m.distance_m == pytest.approx(0.5 * duration, abs=1e-12)
    assert m.forward_speed_mps == pytest.approx(0.5, abs=1e-9)
    assert m.lateral_drift_m == pytest.approx(-0.1 * duration, abs=1e-12)
    assert m.fell and m.fall_time_s == m.duration_s
    for name, column in (("roll", 0), ("pitch", 1)):
        a = np.abs(rec["rpy_rad"][:, column])
        assert getattr(m, f"{name}_mean_rad") == pytest.approx(a.mean(), abs=1e-15)
        assert getattr(m, f"{name}_max_rad") == pytest.approx(a.max(), abs=1e-15)
        assert getattr(m, f"{name}_p95_rad") == pytest.approx(np.percentile(a, 95), abs=1e-15)
    assert m.height_mean_m == pytest.approx(rec["torso_m"][:, 2].mean(), abs=1e-15)
    assert m.height_std_m == pytest.approx(rec["torso_m"][:, 2].std(), abs=1e-15)
    assert m.stride_length_m == pytest.approx((0.2 + 0.3 + 0.0) / 3, abs=1e-12)
    assert m.foot_clearance_m == pytest.approx((0.06 + 0.04 + 0.02) / 3, abs=1e-4)
    assert m.touchdown_rate_hz == pytest.approx(4 / (4 * duration), abs=1e-12)  # legs 0 and 1 once, leg 3 twice
    rel = rec["feet_m"] - rec["hips_m"]
    rel_x = rel[:, :, 0] * np.cos(0.3) + rel[:, :, 1] * np.sin(0.3)
    assert m.foot_x_min_m == pytest.approx(np.mean([np.percentile(rel_x[:, leg], 5) for leg in range(4)]), abs=1e-12)
    assert m.foot_x_max_m == pytest.approx(np.mean([np.percentile(rel_x[:, leg], 95) for leg in range(4)]), abs=1e-12)
    slip = _stance_speed(rec)
    assert m.stance_slip_mps == pytest.approx(slip, abs=1e-9)
    assert m.slip_ratio == pytest.approx(slip / 0.5, abs=1e-9)
    assert np.isnan(gait_metrics(rec, fell=False).fall_time_s)


def test_metrics_of_one_and_two_samples_and_of_standing_still():
    rec = _hand_made_trace()
    one = gait_metrics({k: v[:1] for k, v in rec.items()}, fell=False)
    assert (one.duration_s, one.forward_speed_mps, one.touchdown_rate_hz, one.stance_slip_mps, one.slip_ratio) == (0, 0, 0, 0, 0)
    two = gait_metrics({k: v[:2] for k, v in rec.items()}, fell=False)
    assert two.duration_s == pytest.approx(DT) and two.forward_speed_mps == pytest.approx(0.5)
    assert two.stance_slip_mps > 0
    assert two.stance_slip_mps == pytest.approx(_stance_speed({k: v[:2] for k, v in rec.items()}), abs=1e-9)
    still = {k: v.copy() for k, v in rec.items()}
    still["torso_m"][:, 0] = 2.0
    assert gait_metrics(still, fell=False).slip_ratio == float("inf"), "sliding feet under a torso that does not move"
    still["feet_m"][:, :, 0] = 1.0
    still["feet_m"][:, :, 1] = 0.0
    standing = gait_metrics(still, fell=False)
    assert standing.stance_slip_mps == 0.0 and standing.slip_ratio == 0.0
    flying = {**rec, "contacts": np.zeros_like(rec["contacts"])}
    in_air = gait_metrics(flying, fell=True)
    assert in_air.stance_slip_mps == 0.0 and in_air.stride_length_m == 0.0 and in_air.foot_clearance_m == 0.0
    assert in_air.touchdown_rate_hz == 0.0


def test_contact_debounce():
    from dog_learning.metrics import _debounce

    T, F = True, False
    cases = [
        ([T] * 3 + [F] * 10 + [T] * 3, 5, [T] * 3 + [F] * 13),         # first run kept, short last run removed
        ([F] + [T] * 3 + [F] * 10, 5, [F] * 14),                         # a short run starting at sample 1 removed
        ([T] * 6 + [F] * 5 + [T] * 6, 5, [T] * 6 + [F] * 5 + [T] * 6),  # exactly min_steps: kept
        ([T] * 6 + [F] * 4 + [T] * 6, 5, [T] * 16),                      # one fewer: removed
        ([T] + [F] * 2 + [T] * 6 + [F] * 6, 5, [T] * 9 + [F] * 6),      # takes the value before it, not the last one
        ([], 5, []),
        ([F], 5, [F]),
    ]
    for raw, steps, expected in cases:
        assert list(_debounce(np.array(raw, dtype=bool), steps)) == expected, raw


def test_recorder_arrays_have_one_row_per_step():
    from dog_learning.metrics import GaitRecorder
    from sim_bridge.physics import DogPhysics

    physics, recorder = DogPhysics(), GaitRecorder()
    for _ in range(3):
        recorder.record(physics)
        physics.step(np.zeros(12))
    a = recorder.arrays()
    assert a["time_s"].shape == (3,) and a["torso_m"].shape == (3, 3) and a["rpy_rad"].shape == (3, 3)
    assert a["feet_m"].shape == a["hips_m"].shape == (3, 4, 3) and a["contacts"].shape == (3, 4)
    assert a["contacts"].dtype == bool and np.array_equal(a["time_s"], [0.0, 0.002, 0.004])
    assert np.array_equal(a["torso_m"][0], [0.0, 0.0, 0.70])
    recorder.clear()
    assert recorder.arrays()["torso_m"].shape == (0, 3)
    m = gait_metrics(a, fell=False)
    assert m.as_dict()["duration_s"] == m.duration_s and set(m.as_dict()) >= {"slip_ratio", "stride_length_m"}


def test_toe_clearance_is_the_highest_point_between_lift_off_and_touchdown_only():
    rec = _hand_made_trace()
    before = gait_metrics(rec, fell=False).foot_clearance_m
    after_touchdown = {k: v.copy() for k, v in rec.items()}
    after_touchdown["feet_m"][201, 0, 2] += 0.3  # the sample after leg 0's touchdown sample (200): a box under it
    assert gait_metrics(after_touchdown, fell=False).foot_clearance_m == before


def test_below_a_millimetre_a_second_the_dog_counts_as_standing():
    t = np.arange(501) * DT  # 1 s
    rec = {"time_s": t, "torso_m": np.zeros((501, 3)), "rpy_rad": np.zeros((501, 3)),
           "feet_m": np.zeros((501, 4, 3)), "hips_m": np.zeros((501, 4, 3)), "contacts": np.ones((501, 4), dtype=bool)}
    rec["torso_m"][:, 0] = 1e-3 * t / t[-1]  # exactly 1 mm in the second
    rec["feet_m"][:, :, 0] = 1e-3 * t[:, None] / t[-1]  # every foot sliding at 1 mm/s
    m = gait_metrics(rec, fell=False)
    assert m.forward_speed_mps == pytest.approx(1e-3, rel=1e-12) and m.stance_slip_mps == pytest.approx(1e-3, rel=1e-9)
    assert m.slip_ratio in (0.0, float("inf")), "no ratio to a speed of 1 mm/s"
    t = np.array([0.0, 0.5, 1.0])  # steps whose foot travel and speed are exact in binary
    still = {"time_s": t, "torso_m": np.zeros((3, 3)), "rpy_rad": np.zeros((3, 3)), "feet_m": np.zeros((3, 4, 3)),
             "hips_m": np.zeros((3, 4, 3)), "contacts": np.ones((3, 4), dtype=bool)}
    still["feet_m"][:, :, 0] = np.array([0.0, 0.0005, 0.001])[:, None]
    m = gait_metrics(still, fell=False)
    assert m.stance_slip_mps == 1e-3 and m.slip_ratio == 0.0, "1 mm/s of slip under a still torso is none"
