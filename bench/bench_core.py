"""Core benchmark: raw mj_step against the env's physics steps/s, and batched envs against one env.

    .venv/bin/python bench/bench_core.py [--robot bionic_dog] [--seconds 20] [--repeats 5] [--envs 1 2 4 8 16]

Single env, per robot and terrain (flat, bumps): the open-loop trot through BionicDogEnv.step, physics in the C
kernel (dog_learning.substeps) and in numpy, against raw mj_step replaying the efforts of that same run (so the
same trajectory, contacts and all). Repeats take turns; the medians are reported. Batched: BatchedEnv with N envs
(workers = cores − 1, plus this process) stepping the trot, total env steps/s over those of one BionicDogEnv alone. Writes
bench/results/core.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from dog_common.robots import ROBOTS
from dog_learning import substeps
from dog_learning.batched import BatchedEnv, cores
from dog_learning.env import BionicDogEnv, EnvConfig

RESULTS = Path(__file__).resolve().parent / "results"
TERRAINS = {"flat": {}, "bumps": {"terrain": "bumps", "terrain_difficulty": 1.0}}


def make_env(robot: str, terrain: str, seconds: float, compiled: bool) -> BionicDogEnv:
    env = BionicDogEnv(EnvConfig.for_robot(robot, episode_s=seconds, **TERRAINS[terrain]))
    env._substeps = substeps.PDSubsteps(env.physics, compiled=compiled)
    return env


def trot_run(env: BionicDogEnv) -> int:
    """One episode of the open-loop trot from seed 0 (to its end or a fall); physics steps taken."""
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, terminated, truncated, _ = env.step(env.trot_action())
        steps += env.n_substeps
        if terminated or truncated:
            return steps


def recorded_efforts(robot: str, terrain: str, seconds: float) -> np.ndarray:
    """The efforts of every physics step of trot_run, recorded on the numpy path."""
    env = make_env(robot, terrain, seconds, compiled=False)
    step, efforts = env.physics.step, []

    def recording_step():
        efforts.append(env.physics.ctrl_view.copy())
        step()

    env.physics.step = recording_step
    trot_run(env)
    return np.array(efforts)


def raw_rate(robot: str, terrain: str, efforts: np.ndarray) -> float:
    """mj_step steps/s replaying `efforts` from the same reset."""
    env = make_env(robot, terrain, 1.0, compiled=False)
    env.reset(seed=0)
    model, data = env.physics.model, env.physics.data
    start = time.perf_counter()
    for ctrl in efforts:
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
    return len(efforts) / (time.perf_counter() - start)


def env_rate(env: BionicDogEnv) -> tuple[float, float]:
    """(physics steps/s through env.step, seconds of the reset before them) of trot_run."""
    start = time.perf_counter()
    env.reset(seed=0)
    reset_s = time.perf_counter() - start
    steps = 0
    while True:
        _, _, terminated, truncated, _ = env.step(env.trot_action())
        steps += env.n_substeps
        if terminated or truncated:
            return steps / (time.perf_counter() - start - reset_s), reset_s


def single(robot: str, terrain: str, seconds: float, repeats: int) -> dict:
    efforts = recorded_efforts(robot, terrain, seconds)
    envs = {path: make_env(robot, terrain, seconds, compiled=path == "c") for path in ("c", "numpy")}
    rates, resets = {"raw": [], "c": [], "numpy": []}, []
    for _ in range(repeats):
        rates["raw"].append(raw_rate(robot, terrain, efforts))
        for path, env in envs.items():
            rate, reset_s = env_rate(env)
            rates[path].append(rate)
            resets.append(reset_s)
    med = {k: statistics.median(v) for k, v in rates.items()}
    return {"physics_steps": len(efforts), "reset_ms": round(1e3 * statistics.median(resets), 2),
            "raw_mj_step_steps_per_s": round(med["raw"]),
            "env_steps_per_s": round(med["c"]), "env_numpy_steps_per_s": round(med["numpy"]),
            "env_over_raw": round(med["c"] / med["raw"], 3), "env_numpy_over_raw": round(med["numpy"] / med["raw"], 3),
            "env_over_raw_per_repeat": [round(c / r, 3) for c, r in zip(rates["c"], rates["raw"])]}


def batched_rate(robot: str, n: int, decisions: int, workers: int | None) -> float:
    """Env steps/s of a BatchedEnv of `n` envs stepping the trot for `decisions` steps each (ended envs restart)."""
    config = EnvConfig.for_robot(robot, episode_s=20.0)
    probe = BionicDogEnv(config)
    with BatchedEnv(config, n, workers=workers) as batch:
        seeds = np.arange(n)
        batch.reset(seeds)
        batch.step(np.full(n, probe.trot_action()))  # the workers' first step, off the clock
        start = time.perf_counter()
        for d in range(decisions):
            step = batch.step(np.full(n, probe.actions.trot_action(d + 1)))
            ended = step.terminated | step.truncated
            if ended.any():
                seeds = np.where(ended, seeds + n, seeds)
                batch.reset(np.where(ended, seeds, -1))
        return n * decisions / (time.perf_counter() - start)


def one_env_rate(robot: str, decisions: int) -> float:
    """Env steps/s of one BionicDogEnv alone stepping the trot, as batched_rate's envs do."""
    env = BionicDogEnv(EnvConfig.for_robot(robot, episode_s=20.0))
    seed = 0
    env.reset(seed=seed)
    env.step(env.trot_action())
    start = time.perf_counter()
    for d in range(decisions):
        _, _, terminated, truncated, _ = env.step(env.actions.trot_action(d + 1))
        if terminated or truncated:
            seed += 1
            env.reset(seed=seed)
    return decisions / (time.perf_counter() - start)


def batched(robot: str, sizes: list[int], decisions: int, repeats: int) -> dict:
    """Total env steps/s of BatchedEnv at each size over one env alone; the sizes and the single env take turns."""
    rows, ones, rates = {}, [], {n: [] for n in sizes}
    for _ in range(repeats):
        ones.append(one_env_rate(robot, decisions))
        for n in sizes:
            rates[n].append(batched_rate(robot, n, max(decisions // n, 50), None))
    one = statistics.median(ones)
    for n in sizes:
        rate = statistics.median(rates[n])
        rows[n] = {"env_steps_per_s": round(rate), "over_one_env": round(rate / one, 3)}
    return {"one_env_steps_per_s": round(one), "by_num_envs": rows, "workers": cores() - 1}


def markdown(result: dict) -> str:
    lines = ["# Core: the env's physics against raw mj_step, batched envs against one env", "",
             f"`bench/bench_core.py`, one run, {result['machine']}, {result['cores']} cores, "
             f"{result['simulated_s']:g} s of open-loop trot per measurement, median of {result['repeats']} repeats "
             f"taking turns; a reset (which draws a new terrain on bumps) is timed apart from the steps. Targets: single env ≥ {result['target_env_over_raw']} of raw; batched ≥ "
             f"{result['target_batched_over_one']}× one env.", "",
             "| robot | terrain | physics steps | raw mj_step steps/s | env (C kernel) | env / raw | env (numpy) | numpy / raw | "
             "reset |", "|---|---|---|---|---|---|---|---|---|"]
    for robot, per in result["single"].items():
        for terrain, r in per.items():
            lines.append(f"| {robot} | {terrain} | {r['physics_steps']} | {r['raw_mj_step_steps_per_s']} | "
                         f"{r['env_steps_per_s']} | **{r['env_over_raw']}** | {r['env_numpy_steps_per_s']} | "
                         f"{r['env_numpy_over_raw']} | {r['reset_ms']} ms |")
    for robot, b in result["batched"].items():
        lines += ["", f"Batched, {robot}: one env alone {b['one_env_steps_per_s']} env steps/s; BatchedEnv with "
                      f"{b['workers']} worker process(es) beside this one.", "",
                  "| envs | env steps/s | over one env |", "|---|---|---|"]
        lines += [f"| {n} | {r['env_steps_per_s']} | **{r['over_one_env']}×** |" for n, r in b["by_num_envs"].items()]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", nargs="+", default=list(ROBOTS), choices=list(ROBOTS), help="robots to measure")
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per single-env measurement")
    parser.add_argument("--repeats", type=int, default=5, help="repeats taking turns; the median is reported")
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 2, 4, 8, 16], help="batch sizes")
    parser.add_argument("--decisions", type=int, default=800, help="decisions per batched measurement (at least 50 "
                        "per env)")
    parser.add_argument("--out", type=Path, default=RESULTS / "core.json", help="where to write the figures (.json, "
                        "and .md beside it)")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    if not substeps.COMPILED:
        sys.exit("the compiled kernel is not built: run `make venv` (needs a C compiler)")
    result = {
        "single": {robot: {t: single(robot, t, args.seconds, args.repeats) for t in TERRAINS} for robot in args.robot},
        "batched": {robot: batched(robot, args.envs, args.decisions, args.repeats) for robot in args.robot},
        "target_env_over_raw": 0.85, "target_batched_over_one": 1.8,
        "simulated_s": args.seconds, "repeats": args.repeats, "cores": cores(),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "python": platform.python_version(), "mujoco": mujoco.__version__, "date": time.strftime("%Y-%m-%d"),
        "load_average_1min_before": round(load_before, 2),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    args.out.with_suffix(".md").write_text(markdown(result))
    print(markdown(result))
    return result


if __name__ == "__main__":
    main()
