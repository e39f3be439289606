"""The env's compiled physics steps and the batched env: the same bits as the numpy path and as one env alone."""

import json
import shutil

import numpy as np
import pytest
from env_digest import CASES, DATA, case_env, trajectory_digest

from dog_learning import substeps
from dog_learning.batched import BatchedEnv, info_keys
from dog_learning.env import BionicDogEnv, EnvConfig
from sim_bridge.physics import SimulationDiverged

RECORDED = json.loads(DATA.read_text())


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler: the env steps in numpy")
def test_the_kernel_is_built():
    """`make venv` builds the C kernel where there is a compiler; without it the env steps in numpy (same results)."""
    assert substeps.COMPILED


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("compiled", [True, False], ids=["c", "numpy"])
def test_trajectories_are_the_recorded_ones(case, compiled, monkeypatch):
    """Fixed-seed trajectories (flat, bumps, steps + commands, randomized + pushes, the paper's set-up) hash to the
    digests recorded from the env before the compiled step, on both paths."""
    env = case_env(case)
    env._substeps = substeps.PDSubsteps(env.physics, compiled=compiled)
    assert trajectory_digest(env) == RECORDED[case]


def _diverging_env(compiled: bool) -> BionicDogEnv:
    env = BionicDogEnv(EnvConfig())
    env._substeps = substeps.PDSubsteps(env.physics, compiled=compiled)
    env.reset(seed=4)
    env.step(0)
    env.step(0)
    env.physics.data.qvel[8] = 1e12  # MuJoCo counts a bad qvel in the next step and resets the state
    return env


def test_a_diverged_step_ends_the_episode_at_the_same_physics_step_on_both_paths():
    ends = []
    for compiled in (True, False):
        env = _diverging_env(compiled)
        obs, reward, terminated, truncated, info = env.step(0)
        assert (terminated, truncated, reward, info["diverged"], info["fell"]) == (True, False, 0.0, True, True)
        ends.append((env.physics.data.time, env.physics.data.qpos.copy(), obs))
        with pytest.raises(SimulationDiverged, match="call reset"):
            env._substeps.run(1, env._targets, env.pd)
    assert ends[0][0] == ends[1][0]
    np.testing.assert_array_equal(ends[0][1], ends[1][1])
    np.testing.assert_array_equal(ends[0][2], ends[1][2])


def _rollouts_alone(config, seeds, actions):
    """Each environment stepped alone: the BatchStep fields stacked per step; ended episodes restart at seed + 1000."""
    keys = info_keys(config)
    out = []
    for i, seed in enumerate(seeds):
        env = BionicDogEnv(config)
        rows, restart = [], seed
        env.reset(seed=seed)
        for a in actions[:, i]:
            obs, reward, terminated, truncated, info = env.step(int(a))
            rows.append((obs, reward, terminated, truncated, [info.get(k, 0.0) for k in keys]))
            if terminated or truncated:
                restart += 1000
                env.reset(seed=restart)
        out.append(rows)
    return out


def _rollouts_batched(config, seeds, actions, workers):
    with BatchedEnv(config, len(seeds), workers=workers) as batch:
        assert batch.workers == workers
        restart = np.array(seeds)
        batch.reset(restart)
        steps = []
        for a in actions:
            step = batch.step(a)
            steps.append(step)
            ended = step.terminated | step.truncated
            restart = np.where(ended, restart + 1000, restart)
            if ended.any():
                batch.reset(np.where(ended, restart, -1))
    return steps


CONFIG = EnvConfig(episode_s=1.0, terrain="bumps", observation="extended", randomize=("friction", "latency"))


def test_a_batch_gives_each_environment_its_trajectory_alone_at_any_worker_count():
    seeds = [5, 6, 7]
    actions = np.random.default_rng(2).integers(12, size=(45, len(seeds)))
    alone = _rollouts_alone(CONFIG, seeds, actions)
    for workers in (0, 2):
        steps = _rollouts_batched(CONFIG, seeds, actions, workers)
        for t, step in enumerate(steps):
            for i in range(len(seeds)):
                obs, reward, terminated, truncated, info = alone[i][t]
                np.testing.assert_array_equal(step.obs[i], obs)
                assert (step.reward[i], step.terminated[i], step.truncated[i]) == (reward, terminated, truncated)
                np.testing.assert_array_equal(step.info[i], info)
    assert any(step.truncated.any() for step in steps)


def test_bad_batch_calls_are_refused():
    with BatchedEnv(EnvConfig(episode_s=0.2), 2, workers=1) as batch:
        with pytest.raises(RuntimeError, match=r"environments \[0, 1\] must be reset first"):
            batch.step([0, 0])
        with pytest.raises(ValueError, match="need 2 integer seeds"):
            batch.reset([1])
        batch.reset([1, 2])
        with pytest.raises(ValueError, match=r"need 2 integer actions in \[0, 12\)"):
            batch.step([0, 12])
        with pytest.raises(ValueError, match="need 2 integer actions"):
            batch.step([0])
        with pytest.raises(ValueError, match="need 2 integer actions"):
            batch.step([0.5, 1.0])
        for _ in range(4):
            step = batch.step([3, 4])
        assert step.truncated.all()
        with pytest.raises(RuntimeError, match=r"environments \[0, 1\] must be reset first"):
            batch.step([0, 0])
    with pytest.raises(ValueError, match="num_envs must be >= 1"):
        BatchedEnv(EnvConfig(), 0)
