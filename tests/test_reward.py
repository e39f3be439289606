"""The paper's reward: each term, its boundaries, and the weighted total."""

import math

import numpy as np
import pytest

from sim_bridge.reward import (RewardConfig, RewardSample, angle_term, compute_reward, step_term, stride_length,
                               total_reward, wrap_angle)

CFG = RewardConfig()


def sample(x=0.0, roll=0.0, pitch=0.0, feet=(0.0, 0.0, 0.0, 0.0)):
    return RewardSample(x, roll, pitch, np.array(feet, dtype=float))


def test_paper_defaults():
    assert (CFG.k_forward, CFG.k_stability, CFG.k_step) == (0.4, 0.2, 0.1)
    assert (CFG.forward_scale, CFG.angle_threshold_rad, CFG.angle_scale) == (3.0, 0.05, 20.0)
    assert (CFG.stride_min_m, CFG.stride_max_m, CFG.stride_scale) == (0.08, 0.15, 6.0)


@pytest.mark.parametrize("delta,expected", [(0.0, 1.0), (0.02, 0.6), (-0.02, 0.6), (0.05, 0.0), (-0.05, 0.0),
                                            (0.0500001, -1.0), (-0.3, -1.0)])
def test_angle_term_boundaries(delta, expected):
    assert angle_term(delta, CFG) == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("stride,expected", [(0.08, 0.48), (0.15, 0.9), (0.1, 0.6), (0.0799999, -1.0),
                                             (0.1500001, -1.0), (0.0, -1.0), (-0.1, -1.0)])
def test_step_term_boundaries(stride, expected):
    assert step_term(stride, CFG) == pytest.approx(expected, abs=1e-9)


def test_forward_term_and_total_is_weighted_sum():
    start = sample(x=1.0, roll=0.01, pitch=-0.02, feet=(0.0, 0.1, 0.2, 0.3))
    end = sample(x=1.04, roll=0.03, pitch=0.05, feet=(0.05, 0.2, 0.21, 0.3))
    terms = compute_reward(start, end)
    assert terms.dx_m == pytest.approx(0.04)
    assert terms.r_forward == pytest.approx(0.12)
    assert terms.r_roll == pytest.approx((0.05 - 0.02) * 20)
    assert terms.r_pitch == -1.0
    assert terms.stride_m == pytest.approx(0.1)
    assert terms.r_step == pytest.approx(0.6)
    expected = 0.4 * terms.r_forward + 0.2 * (terms.r_roll + terms.r_pitch) + 0.1 * terms.r_step
    assert terms.r_total == pytest.approx(expected, abs=1e-12)
    assert total_reward(terms.r_forward, terms.r_roll, terms.r_pitch, terms.r_step, CFG) == terms.r_total


def test_standing_still_earns_point_three():
    terms = compute_reward(sample(), sample())
    assert terms.r_total == pytest.approx(0.4 * 0 + 0.2 * 2 + 0.1 * -1)


def test_stride_is_largest_forward_foot_displacement():
    assert stride_length(sample(feet=(0, 0, 0, 0)), sample(feet=(0.01, 0.09, -0.2, 0.05))) == pytest.approx(0.09)
    assert stride_length(sample(feet=(0, 0, 0, 0)), sample(feet=(-0.1, -0.2, -0.3, -0.1))) == pytest.approx(-0.1)


def test_angle_change_wraps_around_pi():
    assert wrap_angle(2 * math.pi - 0.01) == pytest.approx(-0.01)
    terms = compute_reward(sample(roll=math.pi - 0.01), sample(roll=-math.pi + 0.01))
    assert terms.droll_rad == pytest.approx(0.02)


def test_weights_are_configuration():
    cfg = RewardConfig(k_forward=1.0, k_stability=0.0, k_step=0.0)
    assert compute_reward(sample(), sample(x=0.1), cfg).r_total == pytest.approx(0.3)


@pytest.mark.parametrize("kwargs", [{"k_forward": float("nan")}, {"angle_threshold_rad": 0.0}, {"stride_min_m": 0.2}])
def test_bad_reward_config(kwargs):
    with pytest.raises(ValueError):
        RewardConfig(**kwargs)


def test_config_errors_name_the_problem():
    with pytest.raises(ValueError, match=r"^RewardConfig\.k_forward must be finite, got nan$"):
        RewardConfig(k_forward=float("nan"))
    with pytest.raises(ValueError, match=r"^angle_threshold_rad must be > 0$"):
        RewardConfig(angle_threshold_rad=0.0)
    with pytest.raises(ValueError, match=r"^need 0 <= stride_min_m <= stride_max_m$"):
        RewardConfig(stride_min_m=0.2)
    with pytest.raises(ValueError, match=r"^need 0 <= stride_min_m <= stride_max_m$"):
        RewardConfig(stride_min_m=-0.01)
    # The band's ends may meet, and may start at 0.
    assert RewardConfig(stride_min_m=0.0).stride_min_m == 0.0
    assert RewardConfig(stride_min_m=0.1, stride_max_m=0.1).stride_max_m == 0.1


def test_terms_carry_the_quantities_behind_them():
    terms = compute_reward(sample(x=0.5, roll=0.01, pitch=-0.02), sample(x=0.53, roll=0.03, pitch=0.05,
                                                                          feet=(0.0, 0.12, 0.0, 0.0)))
    assert terms.dx_m == pytest.approx(0.03)
    assert terms.droll_rad == pytest.approx(0.02)
    assert terms.dpitch_rad == pytest.approx(0.07)
    assert terms.stride_m == pytest.approx(0.12)


def test_sample_physics_reads_torso_x_roll_pitch_and_toe_x():
    import mujoco

    from sim_bridge.physics import DogPhysics
    from sim_bridge.reward import sample_physics

    physics = DogPhysics()
    physics.data.qpos[0:3] = [0.4, -0.3, 0.7]  # x and y differ, so a y read as x shows
    physics.data.qpos[3:7] = [np.cos(0.05), np.sin(0.05), 0.0, 0.0]  # 0.1 rad roll
    mujoco.mj_forward(physics.model, physics.data)
    s = sample_physics(physics)
    assert s.torso_x_m == 0.4
    assert s.roll_rad == pytest.approx(0.1) and s.pitch_rad == pytest.approx(0.0, abs=1e-12)
    feet = physics.foot_positions_world_m
    assert np.array_equal(s.foot_x_m, feet[:, 0]) and not np.allclose(feet[:, 0], feet[:, 1])


def test_the_command_reward_measures_the_period_from_wherever_it_starts():
    from sim_bridge.reward import CommandRewardConfig, body_velocity, compute_command_reward

    # 0.05 m along the mean heading 0.4 rad in 0.1 s, turning from 0.3 to 0.5 rad, rolling and pitching by 0.01 rad.
    start = RewardSample(1.0, 0.02, -0.03, np.array([0.1, 0.2, 0.3, 0.4]), torso_y_m=2.0, yaw_rad=0.3)
    end = RewardSample(1.0 + 0.05 * math.cos(0.4), 0.03, -0.02, np.array([0.15, 0.2, 0.32, 0.4]),
                       torso_y_m=2.0 + 0.05 * math.sin(0.4), yaw_rad=0.5)
    assert body_velocity(start, end, 0.1) == pytest.approx((0.5, 2.0))
    terms = compute_command_reward(start, end, 0.5, 2.0, 0.1)
    assert (terms.forward_speed_mps, terms.yaw_rate_radps) == pytest.approx((0.5, 2.0))
    assert (terms.droll_rad, terms.dpitch_rad, terms.stride_m) == pytest.approx((0.01, 0.01, 0.05))
    assert (terms.r_track_forward, terms.r_track_yaw) == pytest.approx((1.0, 1.0)), "no heading error by default"
    # Heading hold with a gain below 1/s: 0.5/s × 0.1 rad takes 0.05 rad/s off the yaw-rate target.
    hold = CommandRewardConfig(heading_gain_per_s=0.5)
    terms = compute_command_reward(start, end, 0.5, 2.05, 0.1, hold, heading_error_rad=0.1)
    assert terms.r_track_yaw == pytest.approx(1.0)
    assert compute_command_reward(start, end, 0.5, 2.0, 0.1, hold).r_track_yaw == pytest.approx(1.0)
