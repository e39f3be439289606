"""Randomized dynamics (sim_bridge.randomization): each component's draw, what the model gets, the sensor noise and the
latency buffer."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from sim_bridge.randomization import (COMPONENTS, DynamicsApplier, EpisodeDynamics, LatencyBuffer, RandomizationRanges,
                                      SensorNoise, draw_dynamics)

FIELDS = {"friction": ("friction",), "payload": ("payload_kg", "com_offset_m"), "motor_strength": ("motor_strength",),
          "gains": ("kp_scale", "kd_scale"), "latency": ("latency_steps",), "sensor_noise": ("sensor_noise",)}
"""The EpisodeDynamics fields each component switches on."""


def test_each_component_alone_draws_what_it_draws_with_all_the_others_on():
    ranges = RandomizationRanges()
    everything = draw_dynamics(COMPONENTS, ranges, np.random.default_rng(3))
    for component, fields in FIELDS.items():
        alone = draw_dynamics((component,), ranges, np.random.default_rng(3))
        assert alone == EpisodeDynamics(**{f: getattr(everything, f) for f in fields}), component
        for f in fields:
            assert getattr(alone, f) != getattr(EpisodeDynamics(), f), f"{component} changes {f}"


def test_draws_cover_their_ranges_on_both_sides():
    draws = [draw_dynamics(COMPONENTS, RandomizationRanges(), np.random.default_rng(seed)) for seed in range(200)]
    assert all(len(d.com_offset_m) == 2 for d in draws)
    com = np.array([d.com_offset_m for d in draws])
    assert (com < -0.015).any() and (com > 0.015).any()
    assert {d.latency_steps for d in draws} == {0, 1, 2, 3, 4}
    late = [draw_dynamics(("latency",), RandomizationRanges(latency_steps=(2, 3)), np.random.default_rng(seed))
            for seed in range(50)]
    assert {d.latency_steps for d in late} == {2, 3}


def test_the_model_gets_the_payload_with_its_inertia_and_the_moved_centre_of_mass():
    from sim_bridge.physics import DogPhysics

    physics = DogPhysics()
    m, torso = physics.model, physics.torso_body_id
    mass, inertia, ipos = float(m.body_mass[torso]), m.body_inertia[torso].copy(), m.body_ipos[torso].copy()
    applier = DynamicsApplier(physics)
    applier.apply(EpisodeDynamics(payload_kg=3.0, com_offset_m=(0.01, -0.02)))
    assert m.body_mass[torso] == mass + 3.0
    np.testing.assert_allclose(m.body_inertia[torso], inertia * (mass + 3.0) / mass, rtol=1e-12)
    np.testing.assert_allclose(m.body_ipos[torso], ipos + (0.01, -0.02, 0.0), rtol=0, atol=1e-15)
    applier.apply(EpisodeDynamics())
    assert m.body_mass[torso] == mass and np.array_equal(m.body_ipos[torso], ipos)


def test_sensor_noise_is_uniform_within_each_range_on_both_sides():
    ranges = RandomizationRanges()
    noise = SensorNoise(ranges, np.random.default_rng(0))
    q, qd, gyro = np.full(12, 0.5), np.full(12, -1.0), np.array([0.1, 0.2, 0.3])
    dq, dqd, droll, dpitch, dgyro = [], [], [], [], []
    for _ in range(50):
        nq, nqd = noise.joints(q, qd)
        roll, pitch, ngyro = noise.imu(0.05, -0.05, gyro)
        dq.append(nq - q), dqd.append(nqd - qd), droll.append(roll - 0.05), dpitch.append(pitch + 0.05)
        dgyro.append(ngyro - gyro)
        assert np.unique(nq).size == np.unique(nqd).size == 12, "each joint its own noise"
        assert np.ptp(ngyro - gyro) > 1e-6, "each gyro axis its own noise"
    for values, bound in [(dq, ranges.joint_position_noise_rad), (dqd, ranges.joint_velocity_noise_radps),
                          (droll, ranges.imu_angle_noise_rad), (dpitch, ranges.imu_angle_noise_rad),
                          (dgyro, ranges.gyro_noise_radps)]:
        values = np.asarray(values)
        assert np.abs(values).max() <= bound
        assert values.min() < -0.8 * bound and values.max() > 0.8 * bound


def test_latency_buffer_refuses_a_negative_delay_and_holds_float_targets():
    with pytest.raises(ValueError, match=r"^delay_steps must be >= 0$"):
        LatencyBuffer(-1, np.zeros(12))
    buffer = LatencyBuffer(1, [0] * 12)
    buffer.push([1] * 12)
    first, second = buffer.advance(), buffer.advance()
    assert first.dtype == second.dtype == np.float64 and first[0] == 0.0 and second[0] == 1.0


def test_ranges_are_checked():
    with pytest.raises(ValueError, match="gain_error must be < 1"):
        RandomizationRanges(gain_error=1.0)
    assert dataclasses.replace(RandomizationRanges(), gain_error=0.5).gain_error == 0.5


RANGES = ("friction", "payload_kg", "motor_strength", "latency_steps")
AMOUNTS = ("com_offset_m", "gain_error", "joint_position_noise_rad", "joint_velocity_noise_radps", "imu_angle_noise_rad",
           "gyro_noise_radps")


@pytest.mark.parametrize("name", RANGES)
@pytest.mark.parametrize("bad", [(2, 1), (math.nan, 1), (1, math.inf), (-math.inf, 1)])
def test_each_range_is_refused_unless_low_and_high_are_finite_and_in_order(name, bad):
    with pytest.raises(ValueError, match=rf"^{name} must be \(low, high\) with low <= high, got {re.escape(repr(bad))}$"):
        RandomizationRanges(**{name: bad})


@pytest.mark.parametrize("name", RANGES)
def test_a_range_may_be_one_value(name):
    assert getattr(RandomizationRanges(**{name: (1, 1)}), name) == (1, 1)


@pytest.mark.parametrize("name, low", [("friction", 0.0), ("friction", -0.1), ("motor_strength", 0.0),
                                       ("latency_steps", -1)])
def test_friction_and_strength_stay_positive_and_latency_not_negative(name, low):
    with pytest.raises(ValueError, match=r"^friction and motor_strength must stay > 0 and latency_steps >= 0$"):
        RandomizationRanges(**{name: (low, 2)})


def test_the_lowest_accepted_friction_strength_and_latency():
    ranges = RandomizationRanges(friction=(1e-6, 1.0), motor_strength=(1e-6, 1.0), latency_steps=(0, 0))
    assert (ranges.friction[0], ranges.motor_strength[0], ranges.latency_steps) == (1e-6, 1e-6, (0, 0))


@pytest.mark.parametrize("name", AMOUNTS)
@pytest.mark.parametrize("bad", [-0.01, math.nan, math.inf])
def test_each_amount_is_refused_unless_finite_and_not_negative(name, bad):
    with pytest.raises(ValueError, match=rf"^{name} must be a finite number >= 0, got {bad!r}$"):
        RandomizationRanges(**{name: bad})


@pytest.mark.parametrize("name", AMOUNTS)
def test_each_amount_may_be_zero(name):
    assert getattr(RandomizationRanges(**{name: 0.0}), name) == 0.0


def test_gain_error_stays_below_one():
    with pytest.raises(ValueError, match=r"^gain_error must be < 1$"):
        RandomizationRanges(gain_error=1.0)
    assert RandomizationRanges(gain_error=0.999).gain_error == 0.999
