"""The Gymnasium env: API, determinism, reward info, falls, divergence, and the open-loop trot."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from dog_learning.env import BionicDogEnv, EnvConfig, episode_seeds
from dog_learning.metrics import gait_metrics
from dqn_decision.policies import OpenLoopTrot, RandomPolicy
from sim_bridge.reward import RewardConfig


@pytest.mark.parametrize("kwargs", [{}, {"observation": "extended"}, {"action_set": "paper"}])
def test_env_checker(kwargs):
    env = BionicDogEnv(**kwargs)
    check_env(env, skip_render_check=True)
    env.close()


def test_registered_with_gymnasium():
    env = gym.make("dqn_decision:BionicDog-v0", observation="extended", episode_s=1.0)
    obs, info = env.reset(seed=0)
    assert obs.shape == (56,)
    assert env.action_space.n == 12
    env.close()


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        trace.append(np.r_[obs, reward, info["x_m"], info["y_m"], info["torso_height_m"]])
        if terminated or truncated:
            break
    return np.concatenate(trace)


def test_same_seed_same_trajectory():
    actions = RandomPolicy(12, seed=3)
    seq = [actions(None) for _ in range(60)]
    a = rollout(BionicDogEnv(observation="extended"), 5, seq)
    b = rollout(BionicDogEnv(observation="extended"), 5, seq)
    c = rollout(BionicDogEnv(observation="extended"), 6, seq)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_reset_draws_the_published_episode_seeds():
    from sim_bridge.physics import DogPhysics, PhysicsConfig

    env = BionicDogEnv()
    env.reset(seed=11)
    physics = DogPhysics(PhysicsConfig(reset_joint_noise_rad=env.config.reset_joint_noise_rad))
    physics.reset(episode_seeds(11)[0])
    assert np.array_equal(physics.joint_positions_rad, env.physics.joint_positions_rad)


def test_info_terms_sum_to_reward():
    env = BionicDogEnv()
    env.reset(seed=0)
    cfg = RewardConfig()
    for k in range(40):
        _, reward, _, _, info = env.step(k % 12)
        expected = cfg.k_forward * info["r_forward"] + cfg.k_stability * (info["r_roll"] + info["r_pitch"]) + cfg.k_step * info["r_step"]
        assert reward == pytest.approx(expected, abs=1e-12)
        assert reward == info["r_total"]


def test_timing_and_truncation():
    env = BionicDogEnv(episode_s=1.0)
    env.reset(seed=0)
    assert env.n_substeps == 25
    for k in range(20):
        _, _, terminated, truncated, info = env.step(6)
        assert not terminated
        assert truncated == (k == 19)
    assert info["time_s"] == pytest.approx(1.0)


def test_fall_terminates():
    env = BionicDogEnv()
    env.reset(seed=0)
    env.physics.data.qpos[3:7] = [np.cos(0.45), np.sin(0.45), 0.0, 0.0]  # 0.9 rad roll
    _, _, terminated, truncated, info = env.step(6)
    assert terminated and info["fell"] and not truncated


def test_divergence_ends_the_episode_without_a_reward():
    env = BionicDogEnv()
    env.reset(seed=0)
    env.physics.data.qvel[8] = 1e12
    _, reward, terminated, _, info = env.step(6)
    assert terminated and info["diverged"] and reward == 0.0
    env.reset(seed=1)
    _, _, terminated, _, info = env.step(6)
    assert not terminated and not info["diverged"]


def test_bad_env_config():
    with pytest.raises(ValueError):
        EnvConfig(observation="camera")
    with pytest.raises(ValueError):
        EnvConfig(decision_period_s=0.003).substeps(0.002)
    with pytest.raises(ValueError):
        EnvConfig(episode_s=-1.0)


def run_trot(seed, **overrides):
    env = BionicDogEnv(record=True, **overrides)
    policy = OpenLoopTrot(env)
    obs, _ = env.reset(seed=seed)
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break
    metrics = gait_metrics(env.recorder.arrays(), info["fell"])
    env.close()
    return metrics


@pytest.mark.parametrize("seed", [0, 1])
def test_open_loop_trot_walks(seed):
    m = run_trot(seed, episode_s=10.0)
    assert not m.fell
    assert m.duration_s == pytest.approx(10.0)
    assert m.forward_speed_mps >= 0.5
    assert m.roll_p95_rad <= 0.05 and m.pitch_p95_rad <= 0.05
    assert abs(m.height_mean_m - 0.70) <= 0.03
    assert m.stride_length_m > 0.2 and m.foot_clearance_m > 0.03
    assert m.slip_ratio < 0.2


def test_marching_in_place_is_told_apart_from_walking():
    env = BionicDogEnv(record=True, episode_s=3.0)
    env.reset(seed=0)
    while True:
        _, _, terminated, truncated, info = env.step(4)  # rate 1.0, stride 0: marching in place
        if terminated or truncated:
            break
    m = gait_metrics(env.recorder.arrays(), info["fell"])
    trot = run_trot(0, episode_s=3.0)
    assert m.touchdown_rate_hz > 1.0
    assert m.stride_length_m < 0.3 * trot.stride_length_m
    assert m.forward_speed_mps < 0.3 * trot.forward_speed_mps
    assert m.foot_x_max_m - m.foot_x_min_m < 0.5 * (trot.foot_x_max_m - trot.foot_x_min_m)
