"""Several Bionic Dog environments stepped side by side in worker processes, with per-episode metric sums."""

from __future__ import annotations

import multiprocessing as mp
import os
import struct
import time
from typing import NamedTuple

import numpy as np

from dqn_decision.observation import observation_size

from .batched import cores, stop_workers
from .env import BionicDogEnv, EnvConfig

TERM_COLUMNS = {"forward": {t: t for t in ("r_forward", "r_roll", "r_pitch", "r_step")},
                "command": {"r_forward": "r_track_forward", "r_roll": "r_roll", "r_pitch": "r_pitch", "r_step": "r_step"}}
"""metrics.csv column → info term; in the command task the r_forward column sums the forward-tracking term."""

SUM_FIELDS = ("return", "r_forward", "r_roll", "r_pitch", "r_step")
"""The per-episode sums of an ended episode's `Step.episode` (its other keys: steps, fell, distance_m)."""


class Step(NamedTuple):
    """What one environment step hands the learner; `episode` holds the episode's sums when it ended here."""

    obs: np.ndarray
    reward: float
    terminated: bool
    truncated: bool
    episode: dict | None


class TalliedEnv:
    """One environment and the running sums of its episode (return, reward terms, steps, fall, distance)."""

    def __init__(self, config: EnvConfig) -> None:
        self.env = BionicDogEnv(config)
        self.columns = TERM_COLUMNS[config.task]
        self.sums: dict[str, float] = {}
        self.steps, self.x0 = 0, 0.0

    def reset(self, seed: int, terrain_difficulty: float | None = None) -> np.ndarray:
        options = None if terrain_difficulty is None else {"terrain_difficulty": terrain_difficulty}
        obs, info = self.env.reset(seed=seed, options=options)
        self.x0 = info["x_m"]
        self.sums = dict.fromkeys(SUM_FIELDS, 0.0)
        self.steps = 0
        return obs

    def step(self, action: int) -> Step:
        obs, reward, terminated, truncated, info = self.env.step(action)
        sums = self.sums
        sums["return"] += reward
        for column, term in self.columns.items():
            sums[column] += info.get(term, 0.0)
        self.steps += 1
        episode = None
        if terminated or truncated:
            episode = {**sums, "steps": self.steps, "fell": bool(info["fell"]), "distance_m": float(info["x_m"] - self.x0)}
        return Step(obs, reward, terminated, truncated, episode)

    def close(self) -> None:
        self.env.close()


_REQUEST = struct.Struct("<qq")
"""One environment's part of a request: its index in the worker, then an action (>= 0) or -1 - reset code (a reset)."""


def reset_code(seed: int, terrain_difficulty: float | None) -> int:
    """A reset's seed (< 2**32) and terrain difficulty (in millionths, or none) as one number."""
    if not 0 <= seed < 2**32:
        raise ValueError(f"reset seeds must lie in [0, 2**32), got {seed}")
    level = 0 if terrain_difficulty is None else round(terrain_difficulty * 1e6) + 1
    return seed | level << 32


def from_reset_code(code: int) -> tuple[int, float | None]:
    level = code >> 32
    return code & 0xFFFFFFFF, None if level == 0 else (level - 1) / 1e6
_STEP = struct.Struct("<d???")
"""A step's reward, terminated, truncated and whether the episode's sums follow."""
_EPISODE = struct.Struct("<" + "d" * len(SUM_FIELDS) + "q?d")
"""An ended episode's sums, steps, fell and distance_m."""
SPIN_S = 0.001
"""How long a waiting side polls its pipe before it sleeps on it, while the machine has a core to spare."""


def _wait(conn, allowed) -> None:
    """Poll `conn` for up to SPIN_S while `allowed` is set: a process that sleeps wakes up late and with cold caches."""
    if allowed.value:
        end = time.perf_counter() + SPIN_S
        while not conn.poll(0) and time.perf_counter() < end:
            pass


class _CoreGate:
    """Whether the pool's processes have their cores to themselves (judged from Linux /proc every PERIOD_S).

    While they do, new episodes go to the workers and a waiting side polls its pipe. While other processes want
    those cores, new episodes step in the learner's process: each hand-over between two processes that share a core
    costs more than their overlap saves. Back to the workers after RECOVER quiet periods in a row.
    """

    PERIOD_S = 0.25
    RECOVER = 4

    def __init__(self, allowed, pids: list[int]) -> None:
        self.allowed, self.pids = allowed, pids
        self.spare = cores() - len(pids) - 1
        self.quiet = 0
        self.last = self._sample()
        allowed.value = self.last is not None and self.spare >= 0

    def _sample(self) -> tuple[float, float, float] | None:
        """(time, CPU seconds the machine used, CPU seconds this process and the workers used)."""
        try:
            fields = [int(v) for v in open("/proc/stat").readline().split()[1:9]]
            ours = 0
            for pid in self.pids:
                stat = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
                ours += int(stat[11]) + int(stat[12])
        except (OSError, ValueError, IndexError):
            return None
        tick = os.sysconf("SC_CLK_TCK")
        busy = (sum(fields) - fields[3] - fields[4]) / tick
        return time.perf_counter(), busy, ours / tick + time.process_time()

    def update(self) -> None:
        if self.last is None or time.perf_counter() - self.last[0] < self.PERIOD_S:
            return
        now = self._sample()
        if now is None:
            self.allowed.value, self.last = False, None
            return
        others = max(0.0, (now[1] - self.last[1]) - (now[2] - self.last[2])) / (now[0] - self.last[0])
        self.quiet = self.quiet + 1 if others < self.spare + 0.25 else 0
        self.allowed.value = self.quiet >= (1 if self.allowed.value else self.RECOVER)
        self.last = now


def _worker(conn, parent_end, config: EnvConfig, obs_buffer, rows: range, flush_denormal: bool, spin) -> None:
    """Step and reset the environments of `rows` on request until an empty one or the pipe closes.

    Their observations go to their rows of `obs_buffer`; the reply holds a _STEP (+ _EPISODE) per step requested.
    """
    parent_end.close()
    import torch  # already loaded in a forked worker; only for the learner's floating-point mode

    torch.set_flush_denormal(flush_denormal)
    envs = [TalliedEnv(config) for _ in rows]
    obs_out = np.frombuffer(obs_buffer, dtype=np.float32).reshape(-1, observation_size(config.observation))[rows.start:rows.stop]
    try:
        while True:
            _wait(conn, spin)
            request = conn.recv_bytes()
            if not request:
                break
            reply = []
            for k, value in _REQUEST.iter_unpack(request):
                if value < 0:
                    obs_out[k] = envs[k].reset(*from_reset_code(-1 - value))
                    continue
                step = envs[k].step(value)
                obs_out[k] = step.obs
                reply.append(_STEP.pack(step.reward, step.terminated, step.truncated, step.episode is not None))
                if step.episode is not None:
                    e = step.episode
                    reply.append(_EPISODE.pack(*(e[name] for name in SUM_FIELDS), e["steps"], e["fell"], e["distance_m"]))
            conn.send_bytes(b"".join(reply) or b"\0")
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass
    finally:
        for env in envs:
            env.close()
        conn.close()


def default_processes(n: int) -> int:
    """Worker processes for `n` environments: one per core left over by the learner (at least one)."""
    return max(1, min(n, cores() - 1))


class EnvPool:
    """`n` environments stepped together: in worker processes (the caller works while they step) or in this one.

    The environments are split into contiguous groups, one per worker process, each stepping its group in turn;
    an episode starts in this process instead while other work wants the cores (_CoreGate). Requests go to the
    environments the caller names and results come back in that order, so a run is the same function of its seeds
    wherever the environments step. Observations travel through shared memory, the rest in a few bytes per step.
    """

    def __init__(self, config: EnvConfig, n: int, workers: bool = True, flush_denormal: bool = True,
                 processes: int | None = None) -> None:
        if n < 1:
            raise ValueError(f"need at least one environment, got {n}")
        self.n, self.workers, self.config = n, workers, config
        self._waiting: list[int] = []
        self._local: list[TalliedEnv | None] = [None] * n
        self._here = [True] * n
        """Whether each environment's current episode steps in this process."""
        self.overlaps = False
        """Whether some environment of the last step_async steps in a worker while the caller goes on."""
        self._conns, self._procs = [], []
        if not workers:
            self._local = [TalliedEnv(config) for _ in range(n)]
            return
        processes = min(n, processes or default_processes(n))
        bounds = np.linspace(0, n, processes + 1).round().astype(int)
        self._groups = [range(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
        self._owner = [(w, i - g.start) for w, g in enumerate(self._groups) for i in g]
        # fork: a worker starts in milliseconds with the modules already loaded; spawn where there is no fork
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        size = observation_size(config.observation)
        buffer = ctx.RawArray("f", n * size)
        self._obs = np.frombuffer(buffer, dtype=np.float32).reshape(n, size)
        self._spin = ctx.RawValue("b", 0)
        try:
            for w, rows in enumerate(self._groups):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker, args=(child, parent, config, buffer, rows, flush_denormal, self._spin),
                                   daemon=True, name=f"dog-env-{w}")
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
        except BaseException:
            self.close()
            raise
        self._gate = _CoreGate(self._spin, [proc.pid for proc in self._procs])

    @property
    def processes(self) -> int:
        """Worker processes (0 when the environments step in this process)."""
        return len(self._procs)

    def _send(self, requests: dict[int, int]) -> list[int]:
        """Send {env: value} to the workers; the workers asked, in order."""
        parts: dict[int, list[bytes]] = {}
        for i, value in requests.items():
            w, k = self._owner[i]
            parts.setdefault(w, []).append(_REQUEST.pack(k, value))
        for w, chunks in parts.items():
            try:
                self._conns[w].send_bytes(b"".join(chunks))
            except (BrokenPipeError, ConnectionResetError):
                self._died(w)
        return list(parts)

    def reset(self, seeds: dict[int, int], terrain_difficulty: dict[int, float] | None = None) -> dict[int, np.ndarray]:
        """Start an episode in each named environment with its reset seed (and terrain difficulty, to the millionth);
        their first observations."""
        codes = {i: reset_code(int(seed), (terrain_difficulty or {}).get(i)) for i, seed in seeds.items()}
        here = not self.workers or not self._gate.allowed.value
        for i in codes:
            self._here[i] = here
            if here and self._local[i] is None:
                self._local[i] = TalliedEnv(self.config)
        out = {}
        if not here:
            for w in self._send({i: -1 - code for i, code in codes.items()}):
                self._receive(w)
            out = {i: self._obs[i].copy() for i in codes}
        return {**out, **{i: self._local[i].reset(*from_reset_code(code)) for i, code in codes.items() if here}}

    def step_async(self, envs: list[int], actions: list[int]) -> None:
        """Send one action to each environment of `envs`; those in workers step while the caller goes on."""
        self._waiting, self._actions = list(envs), [int(a) for a in actions]
        away = {i: a for i, a in zip(envs, self._actions) if not self._here[i]}
        self._asked = self._send(away) if away else []
        self.overlaps = bool(away)

    def step_wait(self) -> list[Step]:
        """The results of the last step_async, in its order."""
        envs, self._waiting = self._waiting, []
        replies = {w: self._receive(w) for w in self._asked}
        if self.workers:
            self._gate.update()
        offsets = dict.fromkeys(replies, 0)
        out = []
        for i, action in zip(envs, self._actions):
            if self._here[i]:
                out.append(self._local[i].step(action))
                continue
            w = self._owner[i][0]
            step, offsets[w] = _unpack_step(replies[w], offsets[w], self._obs[i].copy())
            out.append(step)
        return out

    def _receive(self, w: int) -> bytes:
        try:
            _wait(self._conns[w], self._spin)
            return self._conns[w].recv_bytes()
        except (EOFError, ConnectionResetError):  # reset: it died with a request of ours unread
            self._died(w)

    def _died(self, w: int):
        """RuntimeError naming worker `w`, which has died, and its exit code."""
        self._procs[w].join(timeout=1.0)
        raise RuntimeError(f"environment worker {w} died (exit code {self._procs[w].exitcode})") from None

    def close(self) -> None:
        for env in self._local:
            if env is not None:
                env.close()
        stop_workers(self._conns, self._procs)
        self._local, self._conns, self._procs = [], [], []

    def __enter__(self) -> "EnvPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _unpack_step(reply: bytes, offset: int, obs: np.ndarray) -> tuple[Step, int]:
    reward, terminated, truncated, ended = _STEP.unpack_from(reply, offset)
    offset += _STEP.size
    episode = None
    if ended:
        values = _EPISODE.unpack_from(reply, offset)
        offset += _EPISODE.size
        n = len(SUM_FIELDS)
        episode = {**dict(zip(SUM_FIELDS, values[:n])), "steps": values[n], "fell": values[n + 1], "distance_m": values[n + 2]}
    return Step(obs, reward, terminated, truncated, episode), offset
