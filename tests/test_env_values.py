"""The env's commands, pushes and trot by value over whole episodes; the batch's command columns; a policy's env on
a user's robot."""

from __future__ import annotations

import numpy as np
import pytest

from dog_common.command import STOP, VelocityCommand
from dog_learning.batched import BatchedEnv, info_keys
from dog_learning.checkpoint import env_config_for
from dog_learning.env import BionicDogEnv, EnvConfig
from dqn_decision.command import CommandSampling, Segment
from dqn_decision.contract import PolicyContractError, policy_contract
from dqn_decision.controller import ControllerConfig

COMMAND = dict(task="command", action_set="steering", observation="command")


def test_a_schedule_gives_its_first_command_from_the_reset_and_the_next_at_its_change():
    env = BionicDogEnv(EnvConfig(episode_s=2.0, **COMMAND))
    schedule = (Segment("walk", 0.5, VelocityCommand(0.6, 0.0)), Segment("stop", 2.0, STOP))
    env.reset(seed=1, options={"schedule": schedule})
    commands = [env.command]
    for _ in range(20):
        env.step(env.trot_action())
        commands.append(env.command)
    assert commands[:10] == [VelocityCommand(0.6, 0.0)] * 10 and commands[10:] == [STOP] * 11


def test_drawn_commands_change_no_sooner_than_the_min_interval_and_on_the_decision_that_reaches_it():
    sampling = CommandSampling(stop_probability=0.0, mean_change_interval_s=1.0, min_change_interval_s=1.0)
    env = BionicDogEnv(EnvConfig(episode_s=8.0, command_sampling=sampling, **COMMAND))
    env.reset(seed=3)
    commands = [env.command]
    for _ in range(159):
        env.step(env.trot_action())
        commands.append(env.command)
    changes = [k for k in range(1, len(commands)) if commands[k] != commands[k - 1]]
    gaps = np.diff([0, *changes])
    assert len(changes) >= 3 and gaps.min() >= 20, "1.0 s at least: 20 decisions of 0.05 s"
    assert 20 in gaps, "an interval of exactly 1.0 s changes on the 20th decision (the physics time within 1e-9 s)"


def test_pushes_last_their_duration_with_a_horizontal_force_between_half_and_all_of_theirs():
    config = EnvConfig(episode_s=4.0, push_force_n=60.0, push_interval_s=0.4, push_duration_s=0.1)
    env = BionicDogEnv(config)
    env.reset(seed=2)
    torso = env.physics.torso_body_id
    pushed = []
    for _ in range(80):
        env.step(env.trot_action())
        force = env.physics.data.xfrc_applied[torso].copy()
        if np.any(force):
            assert force[2:].tolist() == [0.0] * 4 and 30.0 <= np.hypot(*force[:2]) <= 60.0
        pushed.append(bool(np.any(force)))
    runs, length = [], 0
    for p in pushed + [False]:
        if p:
            length += 1
        elif length:
            runs.append(length)
            length = 0
    assert len(runs) >= 5, "a push every 0.2 to 0.6 s"
    assert max(runs) <= 2, "0.1 s of push is seen at most at two decision ends (0.05 s apart)"


def test_the_open_loop_trot_walks_the_papers_poses_in_turn():
    env = BionicDogEnv(EnvConfig(action_set="paper", observation="paper"))
    env.reset(seed=0)
    for decision in range(14):
        assert env.decision == decision and env.trot_action() == (decision + 1) % 12
        env.step(env.trot_action())


def test_a_batch_of_the_command_task_reports_each_envs_command():
    config = EnvConfig(episode_s=1.0, **COMMAND)
    keys = info_keys(config)
    assert keys[-2:] == ("command_forward_mps", "command_yaw_rate_radps")
    assert "command_forward_mps" not in info_keys(EnvConfig())
    alone = BionicDogEnv(config)
    alone.reset(seed=4)
    with BatchedEnv(config, 1, workers=0) as batch:
        batch.reset([4])
        for _ in range(5):
            step = batch.step([alone.trot_action()])
            info = alone.step(alone.trot_action())[4]
            assert step.info[0, -2:].tolist() == [info["command_forward_mps"], info["command_yaw_rate_radps"]]


def test_a_policy_for_a_users_robot_gets_an_env_on_that_robots_spec_file(tmp_path):
    from test_robots import _custom_robot

    spec = str(_custom_robot(tmp_path))
    contract = policy_contract(ControllerConfig(robot=spec))
    config = env_config_for(contract, robot=spec, episode_s=3.0)
    assert (config.robot, config.episode_s) == (spec, 3.0)
    assert BionicDogEnv(config).physics.robot.name == "my_dog"
    with pytest.raises(PolicyContractError, match=r"the policy drives robot 'my_dog', which is not a bundled robot"):
        env_config_for(contract)


def test_a_command_set_on_the_env_is_the_one_it_rewards_and_observes_until_the_schedule_changes_it():
    env = BionicDogEnv(EnvConfig(episode_s=2.0, **COMMAND))
    schedule = (Segment("walk", 1.0, VelocityCommand(0.6, 0.0)), Segment("stop", 2.0, STOP))
    env.reset(seed=1, options={"schedule": schedule})
    env.set_command(VelocityCommand(0.3, 0.2))
    assert env.command == VelocityCommand(0.3, 0.2)
    _, _, _, _, info = env.step(env.trot_action())
    assert (info["command_forward_mps"], info["command_yaw_rate_radps"]) == (0.3, 0.2)
