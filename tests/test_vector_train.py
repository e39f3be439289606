"""Several environments at once: rollouts per seed, the same run with or without worker processes, exact resume."""

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.numpy import load_file

from dog_learning import checkpoint as ckpt
from dog_learning import vector
from dog_learning.agent import PRESETS, DQNAgent, preset
from dog_learning.env import BionicDogEnv, EnvConfig
from dog_learning.train import TrainConfig, episode_seed, read_metrics, train
from dog_learning.vector import EnvPool, default_processes

torch.set_num_threads(1)  # one thread is fastest for this small network, and the machine is shared

SMALL = dict(episodes=8, learning_starts=40, buffer_size=100, target_update_episodes=2, hidden_sizes=(32, 32))
"""A run short enough for a test whose replay buffer still wraps around."""


def _run(out, dqn_overrides=None, **kw):
    config = TrainConfig(out=str(out), episode_s=1.0, checkpoint_every=4, progress=False, tensorboard=False, **kw)
    return train(config, preset("tuned", **{**SMALL, **(dqn_overrides or {})}), log=lambda *a: None)


def _same_files(a: Path, b: Path, names) -> None:
    for name in names:
        ta, tb = load_file(str(a / name)), load_file(str(b / name))
        assert ta.keys() == tb.keys()
        for key in ta:
            np.testing.assert_array_equal(ta[key], tb[key], err_msg=f"{name}: {key}")
    assert (a / "metrics.csv").read_text() == (b / "metrics.csv").read_text()


@pytest.mark.parametrize("processes", [1, 2])
def test_vector_rollouts_match_single_env_rollouts_per_seed(processes):
    """Each worker's episode is the one a fresh single env plays from that reset seed, whatever ran before it."""
    config = EnvConfig(observation="extended", episode_s=0.5)
    rng = np.random.default_rng(0)
    schedule = {0: [101, 103], 1: [102]}  # env index → reset seeds of its episodes, in turn
    actions = {seed: rng.integers(0, 12, size=10).tolist() for seeds in schedule.values() for seed in seeds}
    seen = {}
    with EnvPool(config, 2, workers=True, processes=processes) as pool:
        assert pool.processes == processes
        queue = {i: list(seeds) for i, seeds in schedule.items()}
        current = {i: queue[i].pop(0) for i in queue}
        obs = pool.reset(current)
        traces = {seed: [obs[i]] for i, seed in current.items()}
        while current:
            envs = sorted(current)
            pool.step_async(envs, [actions[current[i]][len(traces[current[i]]) - 1] for i in envs])
            for i, step in zip(envs, pool.step_wait()):
                seed = current[i]
                traces[seed].append((step.obs, step.reward, step.terminated, step.truncated))
                if step.episode is not None:
                    seen[seed] = (traces[seed], step.episode)
                    if queue[i]:
                        current[i] = queue[i].pop(0)
                        traces[current[i]] = [pool.reset({i: current[i]})[i]]
                    else:
                        del current[i]
    assert sorted(seen) == [101, 102, 103]
    for seed, (trace, episode) in seen.items():
        env = BionicDogEnv(config)
        obs, info = env.reset(seed=seed)
        np.testing.assert_array_equal(trace[0], obs)
        total, x0 = 0.0, info["x_m"]
        for action, (w_obs, w_reward, w_term, w_trunc) in zip(actions[seed], trace[1:]):
            obs, reward, terminated, truncated, info = env.step(action)
            np.testing.assert_array_equal(w_obs, obs)
            assert (w_reward, w_term, w_trunc) == (reward, terminated, truncated)
            total += reward
        assert terminated or truncated
        assert episode["return"] == total and episode["steps"] == len(trace) - 1
        assert episode["distance_m"] == info["x_m"] - x0 and episode["fell"] == info["fell"]


@pytest.mark.parametrize("num_envs, train_freq", [(1, 2), (2, 2), (3, 1)])
def test_workers_and_in_process_give_the_same_run(tmp_path, monkeypatch, num_envs, train_freq):
    """The updates taken while the workers step (and undone when their guess fails) change nothing."""
    undone = []
    restore = DQNAgent.restore
    monkeypatch.setattr(DQNAgent, "restore", lambda self, saved: (undone.append(1), restore(self, saved))[1])
    here = _run(tmp_path / "here", {"train_freq": train_freq}, num_envs=num_envs, env_workers=False)
    assert not undone
    monkeypatch.setattr(vector, "cores", lambda: 8)  # as if the cores were idle: every episode goes to a worker
    there = _run(tmp_path / "there", {"train_freq": train_freq}, num_envs=num_envs)
    assert undone and len(undone) < there.updates  # some guesses failed, most held
    assert (here.decisions, here.updates) == (there.decisions, there.updates)
    _same_files(tmp_path / "here", tmp_path / "there", ["policy.safetensors", "checkpoints/" + ckpt.checkpoint_name(8)])


def test_episodes_moved_between_workers_and_here_give_the_same_run(tmp_path, monkeypatch):
    """Where an episode steps follows the machine's load; the run does not."""
    here = _run(tmp_path / "here", num_envs=2, env_workers=False)
    placed = []

    def flip(gate):
        gate.allowed.value = not gate.allowed.value
        placed.append(gate.allowed.value)

    monkeypatch.setattr(vector._CoreGate, "update", flip)
    there = _run(tmp_path / "there", num_envs=2)
    assert True in placed and False in placed
    assert (here.decisions, here.updates) == (there.decisions, there.updates)
    _same_files(tmp_path / "here", tmp_path / "there", ["policy.safetensors", "checkpoints/" + ckpt.checkpoint_name(8)])


def test_core_gate_yields_to_other_work_and_comes_back(monkeypatch):
    """Busy other processes send new episodes here at once; RECOVER quiet periods send them back to the workers."""
    points = [(0.0, 0.0, 0.0)]
    for load in (0.1, 0.6, 0.1, 0.1, 0.1, 0.1, 0.6):  # other processes' cores, one sample a second
        t, busy, ours = points[-1]
        points.append((t + 1.0, busy + 1.5 + load, ours + 1.5))  # the pool's processes use 1.5 cores
    samples = iter(points)
    monkeypatch.setattr(vector._CoreGate, "_sample", lambda self: next(samples))
    monkeypatch.setattr(vector, "cores", lambda: 2)
    allowed = type("Flag", (), {"value": 0})()
    gate = vector._CoreGate(allowed, [12345])
    assert allowed.value and gate.spare == 0
    seen = []
    for _ in points[1:]:
        gate.update()
        seen.append(bool(allowed.value))
    assert seen == [True, False, False, False, False, True, False]


def test_vector_run_counts_episodes_steps_and_updates(tmp_path):
    result = _run(tmp_path / "v", num_envs=2)
    data = read_metrics(tmp_path / "v" / "metrics.csv")
    np.testing.assert_array_equal(data["episode"], np.arange(8))
    agent = result.agent
    assert agent.episodes == 8 and agent.steps == data["steps"].sum() == result.decisions
    assert data["epsilon"].tolist() == [agent.epsilon_at(e) for e in range(8)]
    c = agent.config
    assert result.updates == sum(1 for s in range(1, agent.steps + 1) if s >= c.learning_starts and s % c.train_freq == 0)
    assert len(agent.replay) == c.buffer_size and not agent._pending
    # Updates start at step 40, during episodes 2 and 3; from then on every episode, whichever env it ran in, has a loss.
    assert np.isfinite(data["mean_loss"][4:]).all()


def test_vector_run_stopped_and_resumed_is_bit_identical(tmp_path):
    _run(tmp_path / "full", num_envs=2)
    stopped = _run(tmp_path / "cut", num_envs=2, stop_after_episodes=5)
    assert not stopped.finished
    assert ckpt.latest_valid_checkpoint(tmp_path / "cut" / "checkpoints").name == ckpt.checkpoint_name(4)
    resumed = _run(tmp_path / "cut", num_envs=2, resume=True)
    assert resumed.finished
    _same_files(tmp_path / "full", tmp_path / "cut", ["policy.safetensors", "checkpoints/" + ckpt.checkpoint_name(8)])


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    found.append(int(entry.name))
            except (OSError, IndexError, ValueError):
                pass
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_sigkilled_vector_run_resumes_exactly_and_its_workers_exit(tmp_path):
    args = ["--episode-s", "1.0", "--checkpoint-every", "2", "--no-progress", "--no-tensorboard", "--episodes", "8",
            "--learning-starts", "40", "--buffer-size", "100", "--hidden-sizes", "32", "32", "--num-envs", "2"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "dog_learning.train", *args]
    proc = subprocess.Popen(cmd + ["--out", str(tmp_path / "kill")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    config = TrainConfig(out=str(tmp_path / "full"), episode_s=1.0, checkpoint_every=2, progress=False, tensorboard=False,
                         num_envs=2)
    train(config, preset("tuned", episodes=8, learning_starts=40, buffer_size=100, hidden_sizes=(32, 32)), log=lambda *a: None)
    deadline = time.time() + 60
    while time.time() < deadline and not (tmp_path / "kill" / "checkpoints" / "ckpt_000004.json").exists():
        time.sleep(0.01)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "kill" / "policy.safetensors").exists(), "the run ended before it was killed"
    assert len(workers) == default_processes(2)
    deadline = time.time() + 10
    while time.time() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
        time.sleep(0.05)
    assert not any(Path(f"/proc/{w}").exists() for w in workers), "environment workers outlived the trainer"
    subprocess.run(cmd + ["--out", str(tmp_path / "kill"), "--resume"], check=True, capture_output=True, env=env, timeout=120)
    a = load_file(str(tmp_path / "full" / "policy.safetensors"))
    b = load_file(str(tmp_path / "kill" / "policy.safetensors"))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert read_metrics(tmp_path / "kill" / "metrics.csv")["episode"].tolist() == list(range(8))


def test_act_batch_draws_as_act_row_by_row():
    cfg = dataclasses.replace(PRESETS["tuned"], hidden_sizes=(16,))
    obs = np.random.default_rng(1).normal(size=(5, 4)).astype(np.float32)
    for epsilons in ([1.0] * 5, [0.0] * 5, [0.5, 0.0, 0.9, 0.3, 1.0]):
        a, b = DQNAgent(4, 6, cfg, seed=2), DQNAgent(4, 6, cfg, seed=2)
        for _ in range(20):
            assert a.act_batch(obs, epsilons) == [b.act(o, eps) for o, eps in zip(obs, epsilons)]
        assert a.rng.bit_generator.state == b.rng.bit_generator.state


def test_rng_after_act_is_the_rng_act_batch_leaves():
    cfg = dataclasses.replace(PRESETS["tuned"], hidden_sizes=(16,))
    obs = np.random.default_rng(1).normal(size=(3, 4)).astype(np.float32)
    agent = DQNAgent(4, 6, cfg, seed=2)
    for epsilons in ([1.0], [0.0], [0.4], [0.5, 0.0, 0.9]):
        for _ in range(10):
            copy = agent.rng_after_act(epsilons)
            agent.act_batch(obs[:len(epsilons)], epsilons)
            assert copy.bit_generator.state == agent.rng.bit_generator.state
            assert copy.random() == agent.rng.random()  # and the copy is independent of the agent's RNG


def test_one_env_run_overlaps_the_learner_with_the_worker(tmp_path, monkeypatch):
    """With one environment in a worker, the forward half of the step due after every second decision is taken
    during the decision before it (_prepare), and a transition is stored after the next action is sent
    (_store_later): most gradient steps start from a prepared half, not from learn(), and most decisions skip
    _store_and_learn. (Small minibatches: a large one from a small replay buffer often holds a row the coming
    steps overwrite.)"""
    from dog_learning import train as train_module

    learned, stored = [], []
    learn, store = DQNAgent.learn, train_module._store_and_learn
    monkeypatch.setattr(DQNAgent, "learn", lambda self, idx: (learned.append(1), learn(self, idx))[1])
    monkeypatch.setattr(train_module, "_store_and_learn", lambda *a: (stored.append(1), store(*a))[1])
    monkeypatch.setattr(vector, "cores", lambda: 8)
    result = _run(tmp_path / "one", {"buffer_size": 2000, "batch_size": 4, "episodes": 12}, num_envs=1)
    print(f"{len(learned)} of {result.updates} gradient steps from learn(), {len(stored)} of {result.decisions} "
          "decisions through _store_and_learn")
    assert result.updates > 80 and len(learned) < 0.5 * result.updates
    assert len(stored) < 0.5 * result.decisions


def _step(obs, reward=0.0, terminated=False, truncated=False, episode=None):
    return vector.Step(np.asarray(obs, dtype=np.float32), reward, terminated, truncated, episode)


def test_store_later_only_when_the_transition_goes_where_store_and_learn_puts_it():
    from dog_learning.train import _Lookahead, _store_later

    cfg = dataclasses.replace(PRESETS["tuned"], learning_starts=0, batch_size=4, buffer_size=10, n_step=1,
                              train_freq=2, hidden_sizes=(8,))
    agent = DQNAgent(3, 2, cfg, seed=0)
    for _ in range(5):  # steps 5, replay 5, pos 5: an update is due after the next step
        agent.remember(np.zeros(3), 0, 0.0, np.ones(3), False, False)
    ok = _step([1.0, 2.0, 3.0])
    guess = _Lookahead(6, np.array([0, 1, 2, 3]), 0.5, agent.snapshot())
    assert _store_later(agent, 0, ok, {0: guess})
    assert not _store_later(agent, 0, ok, {})  # due, but nothing was taken ahead
    assert not _store_later(agent, 0, ok, {0: guess._replace(idx=np.array([0, 1, 5, 3]))})  # slot 5 is written now
    assert not _store_later(agent, 0, ok, {0: guess._replace(replay_size=5)})
    assert not _store_later(agent, 0, _step([1.0, np.nan, 3.0]), {0: guess})  # stored as terminal instead
    assert not _store_later(agent, 0, _step([1.0, 2.0, 3.0], reward=np.inf), {0: guess})
    assert not _store_later(agent, 0, _step([1.0, 2.0, 3.0], truncated=True, episode={}), {0: guess})
    agent.remember(np.zeros(3), 0, 0.0, np.ones(3), False, False)  # now no update is due after the next step
    assert _store_later(agent, 0, ok, {}) and not _store_later(agent, 0, ok, {0: guess})


@pytest.mark.parametrize("first", [True, False])
def test_restore_undoes_gradient_steps_exactly(first):
    cfg = dataclasses.replace(PRESETS["tuned"], learning_starts=0, batch_size=8, hidden_sizes=(16,))
    agent = DQNAgent(3, 2, cfg, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(40):
        agent.remember(rng.normal(size=3), int(rng.integers(2)), float(rng.normal()), rng.normal(size=3), False, False)
    if not first:
        agent.learn(agent.replay.draw(8, agent.rng))
    saved = agent.snapshot()
    state = lambda: ([p.detach().clone() for p in agent.q.parameters()],  # noqa: E731
                     {k: v.clone() for k, v in agent.optimizer.state.get(agent._flat, {}).items()},
                     agent.rng.bit_generator.state, agent.updates)
    before = state()
    losses = [agent.learn(agent.replay.draw(8, agent.rng)) for _ in range(3)]
    agent.restore(saved)
    after = state()
    assert all(torch.equal(x, y) for x, y in zip(before[0], after[0]))
    assert before[1].keys() == after[1].keys() and all(torch.equal(before[1][k], after[1][k]) for k in before[1])
    assert before[2:] == after[2:]
    assert [agent.learn(agent.replay.draw(8, agent.rng)) for _ in range(3)] == losses


def test_episode_seeds_do_not_depend_on_the_number_of_envs(tmp_path, monkeypatch):
    """Episode e starts from the reset seed episode_seed(seed, e) whichever environment plays it."""
    seeds = []
    reset = BionicDogEnv.reset
    # Recorded in this process: the in-process pool resets here.
    monkeypatch.setattr(BionicDogEnv, "reset", lambda self, *, seed=None, options=None:
                        (seeds.append(seed), reset(self, seed=seed, options=options))[1])
    _run(tmp_path / "v", num_envs=3, env_workers=False)
    assert sorted(seeds) == sorted(episode_seed(0, e) for e in range(8))
