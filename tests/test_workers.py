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
