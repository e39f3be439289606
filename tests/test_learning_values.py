"""Small dog_learning helpers by value: the matrix's uphill speed on a made-up ground, the replay buffer's minibatch
on the device asked for."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from dog_learning.agent import ReplayBuffer
from dog_learning.matrix import UPHILL_GRADE, uphill_speed_mps


class _Ground:
    """A ground whose grade along x is given per sample x (the torso's x is the sample's index)."""

    def __init__(self, grades):
        self.grades = grades

    def slope_along_x(self, x: float, y: float) -> float:
        return self.grades[int(round(x))]


def test_the_uphill_speed_counts_the_samples_where_the_ground_rises_past_half_the_grade():
    slope_deg = 8.0
    threshold = UPHILL_GRADE * math.tan(math.radians(slope_deg))
    t = np.array([0.0, 1.0, 4.0, 5.0, 9.0])
    torso = np.zeros((5, 3))
    torso[:, 0] = [0.0, 1.0, 2.0, 3.0, 4.0]  # one metre per sample: 1 m/s, then 0.5 m/s, 1 m/s, 0.25 m/s
    grades = [2 * threshold, threshold, 3 * threshold, np.nextafter(threshold, math.inf), 0.0]
    # Uphill: samples 0, 2 and 3 (sample 1, 3 s long, lies exactly at the threshold): 3 m over 1 + 1 + 4 s.
    assert uphill_speed_mps({"torso_m": torso, "time_s": t}, _Ground(grades), slope_deg) == pytest.approx(3.0 / 6.0)
    two = {"torso_m": torso[:2], "time_s": t[:2]}
    assert uphill_speed_mps(two, _Ground(grades), slope_deg) == 1.0, "two samples are one step"
    assert math.isnan(uphill_speed_mps({"torso_m": torso[:1], "time_s": t[:1]}, _Ground(grades), slope_deg))
    assert math.isnan(uphill_speed_mps({"torso_m": torso, "time_s": t}, _Ground([0.0] * 5), slope_deg)), "no uphill"
    assert math.isnan(uphill_speed_mps({"torso_m": torso, "time_s": t}, _Ground(grades), 45.0)), "steeper slope"


def test_a_minibatch_lands_on_the_device_asked_for():
    buffer = ReplayBuffer(8, 3)
    for i in range(5):
        buffer.add(np.full(3, i, np.float32), i % 2, float(i), np.full(3, i + 1, np.float32), 0.5)
    batch = buffer.sample(4, np.random.default_rng(0), torch.device("meta"))
    assert all(t.device.type == "meta" for t in batch)
    cpu = buffer.sample(4, np.random.default_rng(0), torch.device("cpu"))
    idx = np.random.default_rng(0).integers(0, 5, size=4)
    assert cpu.observations.tolist() == [[float(i)] * 3 for i in idx] and cpu.rewards[:, 0].tolist() == idx.tolist()


def test_each_training_flag_reaches_its_env_setting():
    from dog_learning.agent import preset
    from dog_learning.env import EnvConfig
    from dog_learning.train import WALK_ACTIONS, WALK_TROT, TrainConfig, env_config_for_training
    from dqn_decision.actions import ActionSetConfig

    dqn = preset("tuned")
    ground = dict(robot="go1", terrain="bumps", terrain_difficulty=1.5, randomize=["friction", "payload"], episode_s=7.0)
    command = env_config_for_training(TrainConfig(task="command", turn_gait="bound", **ground), dqn)
    assert (command.robot, command.terrain, command.terrain_difficulty, command.randomize, command.episode_s) == (
        "go1", "bumps", 1.5, ("friction", "payload"), 7.0)
    assert (command.task, command.action_set, command.observation, command.steering.turn_gait) == (
        "command", "steering", "command", "bound")
    assert command.decision_period_s == EnvConfig.for_robot("go1").decision_period_s, "the robot's own defaults"
    forward = env_config_for_training(TrainConfig(action_set="paper", **ground), dqn)
    assert (forward.robot, forward.terrain, forward.terrain_difficulty, forward.randomize, forward.episode_s) == (
        "go1", "bumps", 1.5, ("friction", "payload"), 7.0)
    assert (forward.task, forward.action_set, forward.observation) == ("forward", "paper", dqn.observation)
    assert forward.actions == EnvConfig.for_robot("go1").actions and forward.trot == EnvConfig.for_robot("go1").trot
    walk = env_config_for_training(TrainConfig(gait="walk"), dqn)
    assert (walk.trot, walk.actions) == (WALK_TROT, WALK_ACTIONS)
    reflex = env_config_for_training(TrainConfig(gait="walk", roll_reflex_m_per_rad=0.3), dqn)
    assert reflex.actions == ActionSetConfig(phase_rates=WALK_ACTIONS.phase_rates, roll_gain_m_per_rad=0.3)
    assert env_config_for_training(TrainConfig(roll_reflex_m_per_rad=0.2), dqn).actions == ActionSetConfig(
        roll_gain_m_per_rad=0.2), "on the trot's own action settings"
    both = env_config_for_training(TrainConfig(roll_reflex_m_per_rad=0.1, phase_rates=[0.5, 1.0, 2.0]), dqn)
    assert both.actions == ActionSetConfig(roll_gain_m_per_rad=0.1, phase_rates=(0.5, 1.0, 2.0))
    assert type(both.actions.phase_rates) is tuple
    band = env_config_for_training(TrainConfig(stride_band_m=(0.1, 0.2)), dqn).reward
    assert (band.stride_min_m, band.stride_max_m) == (0.1, 0.2)
    for bad, message in [(dict(gait="gallop"), "gait must be trot or walk, got 'gallop'"),
                         (dict(stride_band_m=(0.1,)), "stride_band_m must be MIN MAX, got (0.1,)"),
                         (dict(task="command", stride_band_m=(0.1, 0.2)),
                          "stride_band_m belongs to the forward task's reward; the command task has its own")]:
        with pytest.raises(ValueError) as refused:
            env_config_for_training(TrainConfig(**bad), dqn)
        assert str(refused.value) == message


def _adam_state(**group):
    g = {"lr": 0.01, "betas": [0.8, 0.9], "eps": 1e-6, "weight_decay": 0, "amsgrad": False, "maximize": False,
         "params": [0]}
    g.update(group)
    return {"param_groups": [g], "state": {0: {"step": torch.tensor(7.0, dtype=torch.float64),
                                               "exp_avg": torch.arange(6, dtype=torch.float64),
                                               "exp_avg_sq": torch.full((6,), 0.5, dtype=torch.float64)}}}


def test_flat_adam_takes_back_a_saved_state_and_refuses_another_optimizers():
    from dog_learning.agent import FlatAdam

    param = torch.zeros(6, dtype=torch.float32)
    adam = FlatAdam(param, lr=1.0)
    adam.load_state_dict(_adam_state())
    group = adam.param_groups[0]
    assert (group["lr"], group["betas"], group["eps"]) == (0.01, (0.8, 0.9), 1e-6) and type(group["betas"]) is tuple
    state = adam.state[param]
    assert state["step"].dtype == torch.float32 and state["step"].shape == () and float(state["step"]) == 7.0
    assert state["exp_avg"].dtype == state["exp_avg_sq"].dtype == torch.float32
    assert state["exp_avg"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0] and state["exp_avg_sq"].tolist() == [0.5] * 6
    empty = _adam_state()
    empty["state"] = {}
    adam.load_state_dict(empty)
    assert adam.state == {}, "no moments saved yet: none kept"
    flat = "optimizer state is not that of one flat parameter"
    options = "optimizer state uses Adam options FlatAdam does not have (amsgrad, weight decay, maximize)"
    two = _adam_state()
    two["param_groups"].append(dict(two["param_groups"][0]))
    other = _adam_state()
    other["state"][1] = other["state"][0]
    for bad, message in [(two, flat), (_adam_state(params=[0, 1]), flat), (_adam_state(params=[]), flat), (other, flat),
                         (_adam_state(amsgrad=True), options), (_adam_state(weight_decay=0.1), options),
                         (_adam_state(maximize=True), options)]:
        with pytest.raises(ValueError) as refused:
            adam.load_state_dict(bad)
        assert str(refused.value) == message
    missing = _adam_state()
    del missing["param_groups"][0]["params"]
    with pytest.raises(ValueError, match=flat):
        adam.load_state_dict(missing)


def test_a_replay_buffer_takes_back_what_fits_it():
    buffer = ReplayBuffer(4, 2)
    arrays = {"observations": np.ones((4, 2), np.float32), "next_observations": np.ones((4, 2), np.float32),
              "actions": np.arange(4), "rewards": np.ones(4, np.float32), "discounts": np.ones(4, np.float32)}
    buffer.restore(arrays, 0)
    assert (buffer.size, buffer.pos) == (4, 0), "full, at its capacity"
    buffer.restore({k: v[:2] for k, v in arrays.items()}, 2)
    assert (buffer.size, buffer.pos) == (2, 2)
    buffer.restore({k: v[:3] for k, v in arrays.items()}, 3)
    for n, pos in ((5, 0), (2, 4), (2, -1)):
        too_many = {k: np.concatenate([v, v])[:n] for k, v in arrays.items()}
        with pytest.raises(ValueError) as refused:
            buffer.restore(too_many, pos)
        assert str(refused.value) == f"replay state of {n} transitions / pos {pos} does not fit capacity 4"


def test_the_ring_buffers_latest_writes():
    from dog_learning.train import _overwritten

    idx = np.array([5])
    assert not _overwritten(idx, 2, 0, 10), "nothing written"
    assert not _overwritten(idx, 2, 3, 10), "slots 2, 3, 4 written; 5 not"
    assert _overwritten(idx, 2, 4, 10) and _overwritten(np.array([1]), 8, 4, 10), "across the ring's end"
    assert _overwritten(np.array([7]), 8, 10, 10), "a whole lap"
