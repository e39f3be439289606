"""The worker loops of BatchedEnv and EnvPool driven request by request (in a thread, so that each line they run is
this process's), the C kernel's loader, the default worker count and the env's camera."""

from __future__ import annotations

import ctypes
import importlib.machinery
import json
import multiprocessing as mp
import os
import threading

import mujoco
import numpy as np
import pytest
from env_digest import DATA, case_env, trajectory_digest

from dog_learning import substeps
from dog_learning.batched import BatchedEnv, _Shared
from dog_learning.batched import _worker as batch_worker
from dog_learning.batched import cores, info_keys
from dog_learning.env import BionicDogEnv, EnvConfig
from dog_learning.vector import _EPISODE, _REQUEST, _STEP, SUM_FIELDS, TalliedEnv
from dog_learning.vector import _worker as pool_worker
from dog_learning.vector import reset_code

CONFIG = EnvConfig(episode_s=0.2)
"""Episodes of 4 decisions: a few requests reach an episode's end."""


def start(target, *args):
    """`target(ours' other end, a spare end it closes, *args)` in a thread; (our end, the spare end, the thread)."""
    ctx = mp.get_context("fork")
    ours, theirs = ctx.Pipe()
    spare, _ = ctx.Pipe()
    thread = threading.Thread(target=target, args=(theirs, spare, *args), daemon=True)
    thread.start()
    return ours, theirs, spare, thread


def ask(conn, request: bytes) -> bytes:
    conn.send_bytes(request)
    assert conn.poll(30), "the worker did not answer"
    return conn.recv_bytes()


def test_a_batch_worker_resets_and_steps_its_rows_as_the_envs_alone_until_an_empty_request():
    keys = info_keys(CONFIG)
    size = BionicDogEnv(CONFIG).observation_space.shape[0]
    shared = _Shared(mp.get_context("fork"), 3, size, len(keys))
    ours, theirs, spare, thread = start(batch_worker, CONFIG, shared, range(1, 3), keys)
    alone = {1: BionicDogEnv(CONFIG), 2: BionicDogEnv(CONFIG)}
    shared.seeds[:] = [-1, 5, 6]
    assert ask(ours, b"r") == b"."
    assert spare.closed, "the worker closes the parent's end of its pipe"
    for row, seed in ((1, 5), (2, 6)):
        np.testing.assert_array_equal(shared.obs[row], alone[row].reset(seed=seed)[0])
    assert not shared.obs[0].any(), "row 0 is not the worker's"
    for decision in range(4):
        shared.actions[:] = [0, decision, 11 - decision]
        assert ask(ours, b"s") == b"."
        for row in (1, 2):
            obs, reward, terminated, truncated, info = alone[row].step(int(shared.actions[row]))
            np.testing.assert_array_equal(shared.obs[row], obs)
            assert (shared.reward[row], tuple(shared.flags[row])) == (reward, (terminated, truncated))
            np.testing.assert_array_equal(shared.info[row], [float(info.get(k, 0.0)) for k in keys])
    assert tuple(shared.flags[1]) == (0, 1), "the fourth decision ends a 0.2 s episode"
    before = shared.obs.copy()
    shared.seeds[:] = [-1, -1, 9]
    assert ask(ours, b"r") == b"."
    np.testing.assert_array_equal(shared.obs[1], before[1])
    np.testing.assert_array_equal(shared.obs[2], alone[2].reset(seed=9)[0])
    ours.send_bytes(b"")
    thread.join(10)
    assert not thread.is_alive() and theirs.closed


def test_a_batch_worker_stops_when_its_pipe_closes():
    keys = info_keys(CONFIG)
    shared = _Shared(mp.get_context("fork"), 1, BionicDogEnv(CONFIG).observation_space.shape[0], len(keys))
    ours, theirs, _, thread = start(batch_worker, CONFIG, shared, range(0, 1), keys)
    ours.close()
    thread.join(10)
    assert not thread.is_alive() and theirs.closed


class Spin:
    value = 1


def pool_reply(reply: bytes) -> list:
    """A pool worker's reply as [(reward, terminated, truncated, episode sums or None), ...]."""
    out, at = [], 0
    while at < len(reply):
        reward, terminated, truncated, ended = _STEP.unpack_from(reply, at)
        at += _STEP.size
        episode = None
        if ended:
            *sums, steps, fell, distance = _EPISODE.unpack_from(reply, at)
            at += _EPISODE.size
            episode = {**dict(zip(SUM_FIELDS, sums)), "steps": steps, "fell": fell, "distance_m": distance}
        out.append((reward, terminated, truncated, episode))
    return out


def test_a_pool_worker_resets_and_steps_as_tallied_envs_alone_until_an_empty_request():
    size = BionicDogEnv(CONFIG).observation_space.shape[0]
    buffer = mp.get_context("fork").RawArray("f", 3 * size)
    obs = np.frombuffer(buffer, dtype=np.float32).reshape(3, size)
    ours, theirs, spare, thread = start(pool_worker, CONFIG, buffer, range(1, 3), False, Spin())
    alone = [TalliedEnv(CONFIG), TalliedEnv(CONFIG)]
    resets = _REQUEST.pack(0, -1 - reset_code(5, None)) + _REQUEST.pack(1, -1 - reset_code(6, None))
    assert ask(ours, resets) == b"\0", "resets alone are answered with one zero byte"
    assert spare.closed
    np.testing.assert_array_equal(obs[1], alone[0].reset(5))
    np.testing.assert_array_equal(obs[2], alone[1].reset(6))
    assert not obs[0].any()
    for decision in range(4):
        reply = pool_reply(ask(ours, _REQUEST.pack(0, decision) + _REQUEST.pack(1, 11 - decision)))
        for k, action in enumerate((decision, 11 - decision)):
            step = alone[k].step(action)
            np.testing.assert_array_equal(obs[1 + k], step.obs)
            assert reply[k][:3] == (step.reward, step.terminated, step.truncated)
            assert reply[k][3] == (None if step.episode is None else pytest.approx(step.episode))
    assert reply[0][3]["steps"] == 4 and reply[0][2], "the fourth decision ends the episode with its sums"
    ours.send_bytes(b"")
    thread.join(10)
    assert not thread.is_alive() and theirs.closed


def test_a_pool_worker_stops_when_its_pipe_closes():
    buffer = mp.get_context("fork").RawArray("f", BionicDogEnv(CONFIG).observation_space.shape[0])
    ours, theirs, _, thread = start(pool_worker, CONFIG, buffer, range(0, 1), False, Spin())
    ours.close()
    thread.join(10)
    assert not thread.is_alive() and theirs.closed


def test_cores_are_the_ones_this_process_may_run_on_and_batches_use_them_all():
    assert cores() == len(os.sched_getaffinity(0))
    with BatchedEnv(CONFIG, 8) as batch:
        assert batch.workers == cores() - 1, "one process per core, this one included"
    with BatchedEnv(CONFIG, 1) as batch:
        assert batch.workers == 0, "never more processes than environments"


@pytest.mark.skipif(not substeps.COMPILED, reason="the C kernel is not built")
def test_the_kernel_loads_unless_switched_off_and_steps_the_recorded_trajectory(monkeypatch):
    monkeypatch.delenv("DOG_FAST_STEP", raising=False)
    kernel = substeps._load_kernel()
    assert kernel is not None and kernel.restype is ctypes.c_int
    assert kernel.argtypes == [ctypes.c_int, ctypes.POINTER(substeps._Args)]
    for value in ("1", ""):
        monkeypatch.setenv("DOG_FAST_STEP", value)
        assert substeps._load_kernel() is not None
    monkeypatch.setenv("DOG_FAST_STEP", "0")
    assert substeps._load_kernel() is None
    monkeypatch.delenv("DOG_FAST_STEP")
    suffixes = list(importlib.machinery.EXTENSION_SUFFIXES)
    monkeypatch.setattr(importlib.machinery, "EXTENSION_SUFFIXES", [".none.so"])
    assert substeps._load_kernel() is None, "no built kernel: the numpy path"
    monkeypatch.setattr(importlib.machinery, "EXTENSION_SUFFIXES", [".none.so", *suffixes])
    monkeypatch.setattr(substeps, "_KERNEL", substeps._load_kernel())
    env = case_env("flat")
    env._substeps = substeps.PDSubsteps(env.physics, compiled=True)
    assert trajectory_digest(env) == json.loads(DATA.read_text())["flat"]


@pytest.mark.skipif(not substeps.COMPILED, reason="the C kernel is not built")
def test_the_kernel_calls_the_mj_step_of_the_library_the_bindings_loaded():
    address = substeps._mj_step_address()
    assert address == substeps._MJ_STEP
    step = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(address)
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body>"
                                           "</worldbody></mujoco>")
    data = mujoco.MjData(model)
    step(model._address, data._address)
    assert data.time == model.opt.timestep and data.qvel[2] < 0.0, "one step of free fall"


def test_the_env_renders_the_tracking_camera_only_in_rgb_array_mode():
    env = BionicDogEnv(CONFIG, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (540, 960, 3) and frame.dtype == np.uint8 and frame.std() > 5.0
    env.close()
    env.close()
    plain = BionicDogEnv(CONFIG)
    plain.reset(seed=0)
    assert plain.render() is None


def test_cores_count_the_affinity_not_the_machine():
    allowed = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(allowed)})
    try:
        assert cores() == 1
    finally:
        os.sched_setaffinity(0, allowed)


def test_a_pool_worker_reports_a_fall_and_its_episode():
    config = EnvConfig(episode_s=1.0, fall_height_m=0.75)  # over the standing height: the first step falls
    buffer = mp.get_context("fork").RawArray("f", BionicDogEnv(config).observation_space.shape[0])
    ours, _, _, thread = start(pool_worker, config, buffer, range(0, 1), False, Spin())
    alone = TalliedEnv(config)
    alone.reset(5)
    ask(ours, _REQUEST.pack(0, -1 - reset_code(5, None)))
    (reward, terminated, truncated, episode), = pool_reply(ask(ours, _REQUEST.pack(0, 0)))
    step = alone.step(0)
    assert (terminated, truncated, episode["fell"], episode["steps"]) == (True, False, True, 1)
    assert episode == pytest.approx(step.episode) and reward == step.reward
    ours.send_bytes(b"")
    thread.join(10)


def test_a_batch_reports_a_diverged_step_as_ended_with_zeros_for_the_terms_it_has_not():
    config = EnvConfig(episode_s=1.0)
    keys = info_keys(config)
    with BatchedEnv(config, 1, workers=0) as batch:
        batch.reset([4])
        batch.step([0])
        batch._local.envs[0].physics.data.qvel[8] = 1e12  # MuJoCo counts a bad qvel in the next step
        step = batch.step([0])
    assert step.terminated.tolist() == [True] and step.truncated.tolist() == [False]
    info = dict(zip(keys, step.info[0]))
    assert (info["diverged"], info["fell"]) == (1.0, 1.0)
    assert [info[k] for k in ("r_forward", "r_roll", "r_pitch", "r_step", "r_total")] == [0.0] * 5


def test_a_batch_resets_seed_0_and_keeps_the_envs_it_is_not_asked_to_reset():
    config = EnvConfig(episode_s=1.0)
    alone = [BionicDogEnv(config), BionicDogEnv(config)]
    with BatchedEnv(config, 2, workers=0) as batch:
        obs = batch.reset([0, 0])
        np.testing.assert_array_equal(obs[0], alone[0].reset(seed=0)[0])
        alone[1].reset(seed=0)
        batch.step([1, 1])
        alone[0].step(1)
        alone[1].step(1)
        obs = batch.reset([-1, 7])
        np.testing.assert_array_equal(obs[1], alone[1].reset(seed=7)[0])
        step = batch.step([2, 2])  # env 0 goes on where it was
        np.testing.assert_array_equal(step.obs[0], alone[0].step(2)[0])


def test_a_batch_refuses_seeds_of_33_bits_and_negative_worker_counts():
    config = EnvConfig(episode_s=1.0)
    with BatchedEnv(config, 1, workers=0) as batch:
        batch.reset([2**32 - 1])
        with pytest.raises(ValueError, match=r"^reset seeds must be < 2\*\*32$"):
            batch.reset([2**32])
    with pytest.raises(ValueError, match=r"^workers must be >= 0, got -1$"):
        BatchedEnv(config, 2, workers=-1)


def test_a_batch_closes_twice_and_its_workers_die_with_the_program():
    with BatchedEnv(CONFIG, 2, workers=1) as batch:
        assert [p.daemon for p in batch._procs] == [True], "a script that never closes the batch still exits"
        batch.close()
    batch.close()


def test_a_worker_that_cannot_start_fails_the_batch_with_its_own_error(monkeypatch):
    def refuse(self):
        raise OSError("no more processes")

    monkeypatch.setattr(mp.get_context("fork").Process, "start", refuse)
    with pytest.raises(OSError, match="^no more processes$"):
        BatchedEnv(CONFIG, 2, workers=1)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_randomized_env_at_nominal_ranges_steps_as_the_nominal_env(compiled, monkeypatch):
    from sim_bridge.randomization import RandomizationRanges

    nominal = RandomizationRanges(friction=(1.0, 1.0))
    randomized = BionicDogEnv(EnvConfig(randomize=("friction",), randomization=nominal, episode_s=1.0))
    plain = BionicDogEnv(EnvConfig(episode_s=1.0))
    plain._substeps = substeps.PDSubsteps(plain.physics, compiled=compiled and substeps.COMPILED)
    np.testing.assert_array_equal(randomized.reset(seed=3)[0], plain.reset(seed=3)[0])
    for k in range(10):
        np.testing.assert_array_equal(randomized.step(k % 12)[0], plain.step(k % 12)[0])
        np.testing.assert_array_equal(randomized.physics.data.qpos, plain.physics.data.qpos)


def test_randomized_gains_keep_the_robots_own_torque_limits():
    env = BionicDogEnv(EnvConfig.for_robot("go1", randomize=("gains",)))
    env.reset(seed=1)
    np.testing.assert_array_equal(env.pd.limit, env.physics.robot.torque_limits_nm)
    assert not np.array_equal(env.pd.kp, EnvConfig.for_robot("go1").pd.vector("kp_nm_per_rad"))


def test_a_randomized_episode_is_recorded_and_pushed_with_any_push_force():
    config = EnvConfig(randomize=("friction",), episode_s=2.0, push_force_n=1.0, push_interval_s=0.3)
    env = BionicDogEnv(config, record=True)
    env.reset(seed=2)
    pushed = False
    for _ in range(20):
        env.step(env.trot_action())
        pushed |= bool(env.physics.data.xfrc_applied[env.physics.torso_body_id].any())
    assert pushed, "a 1 N push is applied too"
    assert len(env.recorder.arrays()["time_s"]) == 1 + 20 * env.n_substeps, "the reset, then every physics step"


@pytest.mark.parametrize("seeds", [[1.5, 2.0], [1], [[1, 2]], ["1", "2"]])
def test_a_batch_refuses_seeds_that_are_not_one_integer_per_env(seeds):
    with BatchedEnv(CONFIG, 2, workers=0) as batch:
        with pytest.raises(ValueError, match=r"^need 2 integer seeds, got array\("):
            batch.reset(seeds)


def test_a_batch_worker_whose_pipe_refuses_a_request_is_named_with_its_exit_code():
    with BatchedEnv(CONFIG, 2, workers=1) as batch:
        batch.reset([1, 2])
        real = batch._conns[0]

        class Refusing:
            def send_bytes(self, data):
                raise BrokenPipeError(32, "Broken pipe")

            def close(self):
                real.close()

        batch._conns[0] = Refusing()
        batch._procs[0].kill()
        with pytest.raises(RuntimeError, match=r"^batch worker 0 died \(exit code -9\)$"):
            batch.step([0, 0])
