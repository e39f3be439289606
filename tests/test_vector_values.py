"""EnvPool's parts by value: an episode's sums against the env's own steps, reset codes, the worker count, a dead
worker named, and the core gate's measurements and decisions."""

from __future__ import annotations

import io
import os
import signal
import threading
import time

import numpy as np
import pytest

from dog_learning import vector
from dog_learning.env import BionicDogEnv, EnvConfig
from dog_learning.vector import EnvPool, TalliedEnv, _CoreGate, default_processes, from_reset_code, reset_code

COMMAND = dict(task="command", action_set="steering", observation="command")


@pytest.mark.parametrize("task", ["forward", "command"])
def test_an_episodes_sums_are_the_envs_own_rewards_terms_steps_fall_and_distance(task):
    config = EnvConfig(episode_s=0.5, **(COMMAND if task == "command" else {}))
    tallied, env = TalliedEnv(config), BionicDogEnv(config)
    np.testing.assert_array_equal(tallied.reset(3), env.reset(seed=3)[0])
    x0 = env.physics.data.qpos[0]
    forward = "r_track_forward" if task == "command" else "r_forward"
    sums = dict.fromkeys(("return", "r_forward", "r_roll", "r_pitch", "r_step"), 0.0)
    for k in range(10):
        action = (k * 5) % env.action_space.n
        step = tallied.step(action)
        obs, reward, terminated, truncated, info = env.step(action)
        np.testing.assert_array_equal(step.obs, obs)
        sums["return"] += reward
        sums["r_forward"] += info[forward]
        for term in ("r_roll", "r_pitch", "r_step"):
            sums[term] += info[term]
        assert (step.reward, step.terminated, step.truncated) == (reward, terminated, truncated)
        if k < 9:
            assert step.episode is None
    assert truncated and step.episode == {**sums, "steps": 10, "fell": False,
                                          "distance_m": pytest.approx(info["x_m"] - x0, abs=1e-12)}
    assert sums["r_forward"] != 0.0 and sums["r_step"] != 0.0


def test_a_tallied_env_takes_a_terrain_difficulty_for_its_reset():
    config = EnvConfig(terrain="bumps", terrain_difficulty=1.0)
    tallied, env = TalliedEnv(config), BionicDogEnv(config)
    tallied.reset(5, 0.25)
    env.reset(seed=5, options={"terrain_difficulty": 0.25})
    np.testing.assert_array_equal(tallied.env.physics.terrain.heights_m, env.physics.terrain.heights_m)
    tallied.reset(5)
    assert tallied.env.physics.terrain.heights_m.max() > env.physics.terrain.heights_m.max(), "the config's 1.0"


@pytest.mark.parametrize("seed, difficulty", [(0, None), (7, 0.0), (2**32 - 1, 0.25), (12, 3.0)])
def test_reset_codes_carry_the_seed_and_the_difficulty_to_the_millionth(seed, difficulty):
    assert from_reset_code(reset_code(seed, difficulty)) == (seed, difficulty)


@pytest.mark.parametrize("seed", [-1, 2**32])
def test_reset_codes_refuse_seeds_outside_32_bits(seed):
    with pytest.raises(ValueError, match=rf"^reset seeds must lie in \[0, 2\*\*32\), got {seed}$"):
        reset_code(seed, None)


@pytest.mark.parametrize("cores, n, expected", [(2, 8, 1), (4, 8, 3), (4, 2, 2), (1, 4, 1), (16, 3, 3)])
def test_a_pool_takes_a_worker_per_core_left_by_the_learner(monkeypatch, cores, n, expected):
    monkeypatch.setattr(vector, "cores", lambda: cores)
    assert default_processes(n) == expected


def test_a_worker_that_dies_while_stepping_is_named_with_its_exit_code(monkeypatch):
    monkeypatch.setattr(vector, "cores", lambda: 8)  # as if the cores were idle: every episode goes to a worker
    with EnvPool(EnvConfig(episode_s=0.2), 2, workers=True, processes=1) as pool:
        pool.reset({0: 1, 1: 2})
        pid = pool._procs[0].pid
        os.kill(pid, signal.SIGSTOP)  # so that it cannot answer before it dies
        pool.step_async([0, 1], [0, 0])
        os.kill(pid, signal.SIGKILL)
        pool._procs[0].join()
        with pytest.raises(RuntimeError, match=r"^environment worker 0 died \(exit code -9\)$"):
            pool.step_wait()


class Flag:
    def __init__(self, value) -> None:
        self.value = value


def scripted_gate(spare: int) -> _CoreGate:
    """A gate with `spare` cores, allowed, measuring nothing until a test gives it samples."""
    gate = _CoreGate.__new__(_CoreGate)
    gate.allowed, gate.pids, gate.spare, gate.quiet = Flag(True), [], spare, 0
    return gate


def measure(gate: _CoreGate, others_cores: float) -> bool:
    """One update over half a second, with `others_cores` of other processes' load in it (times exact in binary)."""
    start = float(int(time.perf_counter()) - 2)  # over PERIOD_S ago
    gate.last = (start, 10.0, 4.0)
    gate._sample = lambda: (start + 0.5, 10.0 + 0.5 * (1.0 + others_cores), 4.0 + 0.5)  # 1 core of the pool's own
    gate.update()
    return gate.allowed.value


def test_the_gate_moves_episodes_here_under_other_load_and_back_after_quiet_periods():
    gate = scripted_gate(spare=0)
    assert measure(gate, 0.2) is True, "0.2 cores of other load: the workers keep stepping"
    assert measure(gate, 0.25) is False, "a quarter core over the spare ones: new episodes step here"
    quiet = [measure(gate, 0.0) for _ in range(_CoreGate.RECOVER)]
    assert quiet == [False] * (_CoreGate.RECOVER - 1) + [True], f"back after {_CoreGate.RECOVER} quiet periods"
    spare = scripted_gate(spare=1)
    assert measure(spare, 1.2) is True and measure(spare, 1.3) is False, "a spare core takes one core of load"


def test_a_pool_with_no_core_to_spare_steps_new_episodes_here_from_the_start(monkeypatch):
    monkeypatch.setattr(vector, "cores", lambda: 2)
    assert _CoreGate(Flag(True), [os.getpid()]).allowed.value is True, "2 cores: the learner and one worker"
    assert _CoreGate(Flag(True), [os.getpid()] * 2).allowed.value is False, "2 workers and the learner on 2 cores"


def test_the_gate_waits_a_period_between_measurements_and_stops_when_it_cannot_measure():
    gate = scripted_gate(1)
    gate.last = (time.perf_counter(), 0.0, 0.0)
    calls = []
    gate._sample = lambda: calls.append(1) or None
    gate.update()
    assert calls == [] and gate.allowed.value is True, "within PERIOD_S of the last measurement"
    gate.last = (time.perf_counter() - _CoreGate.PERIOD_S - 0.01, 0.0, 0.0)
    gate.update()
    assert calls == [1] and gate.allowed.value is False and gate.last is None
    gate.update()
    assert calls == [1], "no more measurements once /proc could not be read"


PROC_STAT = "cpu  100 20 30 400 50 6 7 8 9 10\ncpu0 1 2 3 4 5 6 7 8 9 10\n"
"""user nice system idle iowait irq softirq steal (guest guest_nice): busy = 100+20+30+6+7+8 = 171 ticks."""


def pid_stat(pid: int, utime: int, stime: int) -> str:
    """/proc/<pid>/stat of a process whose name holds parentheses, with its user and system ticks."""
    after = ["S"] + [str(k) for k in range(1, 11)] + [str(utime), str(stime), "9999", "8888"]
    return f"{pid} (dog) (worker)) " + " ".join(after) + "\n"


def test_the_gate_reads_the_machines_busy_time_and_its_workers_ticks_from_proc(monkeypatch):
    files = {"/proc/stat": PROC_STAT, "/proc/11/stat": pid_stat(11, 500, 70), "/proc/12/stat": pid_stat(12, 30, 4)}
    monkeypatch.setattr(vector, "open", lambda path, *a, **k: io.StringIO(files[path]), raising=False)
    gate = _CoreGate(Flag(False), [11, 12])
    tick = os.sysconf("SC_CLK_TCK")
    before = time.process_time()
    now, busy, ours = gate._sample()
    after = time.process_time()
    assert busy == 171 / tick
    assert before <= ours - (500 + 70 + 30 + 4) / tick <= after, "the workers' ticks plus this process's CPU time"
    files["/proc/12/stat"] = "12 (gone"
    assert gate._sample() is None, "a worker's stat that cannot be read: no measurement"


def test_a_dead_worker_is_named_when_a_request_cannot_reach_it(monkeypatch):
    monkeypatch.setattr(vector, "cores", lambda: 8)
    with EnvPool(EnvConfig(episode_s=0.2), 2, workers=True, processes=1) as pool:
        pool.reset({0: 1, 1: 2})
        pool._procs[0].kill()
        pool._procs[0].join()
        with pytest.raises(RuntimeError, match=r"^environment worker 0 died \(exit code -9\)$"):
            pool.reset({0: 3, 1: 4})


@pytest.mark.parametrize("while_stepping", [True, False])
def test_a_dead_batch_worker_is_named_with_its_exit_code(while_stepping):
    from dog_learning.batched import BatchedEnv

    with BatchedEnv(EnvConfig(episode_s=0.2), 2, workers=1) as batch:
        batch.reset([1, 2])
        pid = batch._procs[0].pid
        if while_stepping:  # stopped, it takes the request and dies before it answers
            os.kill(pid, signal.SIGSTOP)
            threading.Timer(0.3, os.kill, (pid, signal.SIGKILL)).start()
        else:
            os.kill(pid, signal.SIGKILL)
            batch._procs[0].join()
        with pytest.raises(RuntimeError, match=r"^batch worker 0 died \(exit code -9\)$"):
            batch.step([0, 0])


def test_a_diverged_step_adds_nothing_to_the_episodes_sums_and_ends_it_as_a_fall():
    tallied = TalliedEnv(EnvConfig(episode_s=1.0))
    tallied.reset(4)
    before = [tallied.step(0), tallied.step(0)]
    sums = dict(tallied.sums)
    tallied.env.physics.data.qvel[8] = 1e12  # MuJoCo counts a bad qvel in the next step and resets the state
    step = tallied.step(0)
    assert before[-1].episode is None and (step.reward, step.terminated) == (0.0, True)
    assert step.episode == {**sums, "steps": 3, "fell": True, "distance_m": step.episode["distance_m"]}
