"""N Bionic Dog environments stepped at once on all cores: worker processes, each holding a group of them.

The calling process steps the first group itself while the workers step theirs, so N = cores keeps every core busy.
Actions, observations, rewards, end flags and the numeric info go through shared memory; a step costs each worker one
byte each way on a pipe. Each environment is a function of its own reset seeds and actions, so a batch gives every
environment the trajectory it has alone, at any N and any number of workers (tests/test_batched.py).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from typing import NamedTuple, Sequence

import numpy as np

from sim_bridge.reward import TASKS

from .env import BionicDogEnv, EnvConfig

BASE_INFO = ("time_s", "x_m", "y_m", "torso_height_m", "ground_height_m", "roll_rad", "pitch_rad", "yaw_rad",
             "fell", "diverged")
"""Info keys of every step; the reward terms of the task follow them (info_keys)."""


def info_keys(config: EnvConfig) -> tuple[str, ...]:
    """The numeric info of a step in `config`'s task, in the order of BatchStep.info's columns."""
    command = ("command_forward_mps", "command_yaw_rate_radps") if config.task == "command" else ()
    return BASE_INFO + TASKS[config.task].term_names + command


class BatchStep(NamedTuple):
    """One step of every environment: arrays with the environments along the first axis."""

    obs: np.ndarray
    """(N, observation size) float32."""
    reward: np.ndarray
    """(N,) float64."""
    terminated: np.ndarray
    """(N,) bool: fell or diverged."""
    truncated: np.ndarray
    """(N,) bool: the episode reached its length."""
    info: np.ndarray
    """(N, len(keys)) float64: the step's info as info_keys(config) orders it (0 where a diverged step has none)."""


def cores() -> int:
    """CPU cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


class _Shared:
    """The batch's arrays in shared memory."""

    def __init__(self, ctx, n: int, obs_size: int, keys: int) -> None:
        self.buffers = {
            "actions": ctx.RawArray("q", n), "seeds": ctx.RawArray("q", n), "obs": ctx.RawArray("f", n * obs_size),
            "reward": ctx.RawArray("d", n), "flags": ctx.RawArray("b", 2 * n), "info": ctx.RawArray("d", n * keys),
        }
        self.shapes = {"actions": (n,), "seeds": (n,), "obs": (n, obs_size), "reward": (n,), "flags": (n, 2),
                       "info": (n, keys)}
        self.views()

    def views(self) -> None:
        dtypes = {"actions": np.int64, "seeds": np.int64, "obs": np.float32, "reward": np.float64, "flags": np.int8,
                  "info": np.float64}
        for name, buffer in self.buffers.items():
            setattr(self, name, np.frombuffer(buffer, dtype=dtypes[name]).reshape(self.shapes[name]))


class _Group:
    """The environments of rows `rows`, stepping and resetting from the shared arrays."""

    def __init__(self, config: EnvConfig, rows: range, shared: _Shared, keys: tuple[str, ...]) -> None:
        self.envs = [BionicDogEnv(config) for _ in rows]
        self.rows, self.shared, self.keys = rows, shared, keys
        self._zeros = [0.0] * len(keys)

    def reset(self) -> None:
        s = self.shared
        for env, row in zip(self.envs, self.rows):
            seed = int(s.seeds[row])
            if seed >= 0:
                s.obs[row], _ = env.reset(seed=seed)

    def step(self) -> None:
        s, keys, zeros = self.shared, self.keys, self._zeros
        actions, obs_out, reward_out, flags, info_out = s.actions.tolist(), s.obs, s.reward, s.flags, s.info
        for env, row in zip(self.envs, self.rows):
            obs, reward, terminated, truncated, info = env.step(actions[row])
            obs_out[row] = obs
            reward_out[row] = reward
            flags[row, 0], flags[row, 1] = terminated, truncated
            info_out[row] = list(map(info.get, keys, zeros))

    def close(self) -> None:
        for env in self.envs:
            env.close()


SPIN_S = 0.0002
"""How long a waiting side polls its pipe before it sleeps on it: the answer often comes sooner than a sleeping process
wakes up (tens of µs), and a step takes several hundred µs, so the polling costs little."""


def _receive(conn) -> bytes:
    end = time.perf_counter() + SPIN_S
    while not conn.poll(0) and time.perf_counter() < end:
        pass
    return conn.recv_bytes()


def _worker(conn, parent_end, config: EnvConfig, shared: _Shared, rows: range, keys: tuple[str, ...]) -> None:
    """Serve b"s" (step), b"r" (reset the rows with a seed >= 0) until b"" or a closed pipe; answer each with b"."."""
    parent_end.close()
    shared.views()
    group = _Group(config, rows, shared, keys)
    try:
        while True:
            request = _receive(conn)
            if request == b"s":
                group.step()
            elif request == b"r":
                group.reset()
            else:
                break
            conn.send_bytes(b".")
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass
    finally:
        group.close()
        conn.close()


def stop_workers(conns, procs) -> None:
    """Ask each worker to stop (an empty message), give each 5 s to exit, terminate the others, close the pipes."""
    for conn in conns:
        try:
            conn.send_bytes(b"")
        except (BrokenPipeError, OSError):
            pass
    for proc in procs:
        proc.join(timeout=5)
        if proc.is_alive():
            proc.terminate()
            proc.join()
    for conn in conns:
        conn.close()


class BatchedEnv:
    """`num_envs` environments of `config` stepped together: `workers` processes plus this one (default: one per core).

    reset(seeds) starts episodes (a seed < 0 leaves that environment as it is); step(actions) steps every
    environment once and returns a BatchStep. An environment whose episode ended must be reset before it steps again.
    """

    def __init__(self, config: EnvConfig, num_envs: int, workers: int | None = None) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        groups = min(num_envs, cores() if workers is None else workers + 1)
        if groups < 1:
            raise ValueError(f"workers must be >= 0, got {workers}")
        self.config, self.num_envs = config, num_envs
        self.keys = info_keys(config)
        bounds = np.linspace(0, num_envs, groups + 1).round().astype(int)
        ranges = [range(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
        # fork: workers start in milliseconds with the modules loaded, in this process's floating-point mode
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        probe = BionicDogEnv(config)
        self.observation_size = probe.observation_space.shape[0]
        self.num_actions = int(probe.action_space.n)
        probe.close()
        self._shared = _Shared(ctx, num_envs, self.observation_size, len(self.keys))
        self._conns, self._procs = [], []
        self._local = None
        try:
            for w, rows in enumerate(ranges[1:]):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker, args=(child, parent, config, self._shared, rows, self.keys),
                                   daemon=True, name=f"dog-batch-{w}")
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
            self._local = _Group(config, ranges[0], self._shared, self.keys)
        except BaseException:
            self.close()
            raise
        self._ended = np.ones(num_envs, dtype=bool)

    @property
    def workers(self) -> int:
        """Worker processes beside this one."""
        return len(self._procs)

    def _run(self, request: bytes, here) -> None:
        for w, conn in enumerate(self._conns):
            try:
                conn.send_bytes(request)
            except (BrokenPipeError, ConnectionResetError):
                self._died(w)
        here()
        for w, conn in enumerate(self._conns):
            try:
                _receive(conn)
            except (EOFError, ConnectionResetError):  # reset: it died with our request unread
                self._died(w)

    def _died(self, w: int):
        """RuntimeError naming worker `w`, which has died, and its exit code."""
        self._procs[w].join(timeout=1.0)
        raise RuntimeError(f"batch worker {w} died (exit code {self._procs[w].exitcode})") from None

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Start an episode in each environment with a seed >= 0 (seeds: one per environment); all observations."""
        seeds = np.asarray(seeds)
        if seeds.shape != (self.num_envs,) or seeds.dtype.kind not in "iu":
            raise ValueError(f"need {self.num_envs} integer seeds, got {seeds!r}")
        if np.any(seeds >= 2**32):
            raise ValueError("reset seeds must be < 2**32")
        self._shared.seeds[:] = seeds
        self._run(b"r", self._local.reset)
        self._ended &= seeds < 0
        return self._shared.obs.copy()

    def step(self, actions: Sequence[int]) -> BatchStep:
        """Step every environment with its action; copies of the results."""
        actions = np.asarray(actions)
        if (actions.shape != (self.num_envs,) or actions.dtype.kind not in "iu" or actions.min() < 0
                or actions.max() >= self.num_actions):
            raise ValueError(f"need {self.num_envs} integer actions in [0, {self.num_actions}), got {actions!r}")
        if self._ended.any():
            raise RuntimeError(f"environments {np.flatnonzero(self._ended).tolist()} must be reset first")
        s = self._shared
        s.actions[:] = actions
        self._run(b"s", self._local.step)
        terminated, truncated = s.flags[:, 0] != 0, s.flags[:, 1] != 0
        self._ended = terminated | truncated
        return BatchStep(s.obs.copy(), s.reward.copy(), terminated, truncated, s.info.copy())

    def close(self) -> None:
        if self._local is not None:
            self._local.close()
            self._local = None
        stop_workers(self._conns, self._procs)
        self._conns, self._procs = [], []

    def __enter__(self) -> "BatchedEnv":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
