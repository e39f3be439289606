"""Would threads batch the env? N envs stepped by T threads (the C step releases the GIL; the decision work holds it).

Per (N, T): N BionicDogEnv, each in its own thread group, stepping the trot for --decisions steps together (a step of
the batch waits for all threads); total env steps/s, and the physics alone (the C kernel called for a decision period
per env, no Python between calls). Writes bench/results/batch_threads.json.
Run: .venv/bin/python bench/probes/probe_batch_threads.py [--decisions 300]
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from dog_learning.env import BionicDogEnv, EnvConfig

RESULTS = Path(__file__).resolve().parents[1] / "results"


def rate(n: int, threads: int, decisions: int, physics_only: bool) -> float:
    envs = [BionicDogEnv(EnvConfig(episode_s=100.0)) for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    groups = [envs[k::threads] for k in range(threads)]

    def run(group, d):
        for env in group:
            if physics_only:
                env._substeps.run(env.n_substeps, env.targets_rad, env.pd)
            else:
                env.step(env.actions.trot_action(d))

    with ThreadPoolExecutor(threads) as pool:
        start = time.perf_counter()
        for d in range(decisions):
            list(pool.map(run, groups, [d] * threads))
        return n * decisions / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--decisions", type=int, default=300)
    args = parser.parse_args()
    out = {}
    for physics_only in (False, True):
        key = "physics_only" if physics_only else "env_step"
        one = rate(1, 1, args.decisions, physics_only)
        out[key] = {"one_env_per_s": round(one)}
        for n, threads in ((2, 2), (8, 2), (8, 1)):
            r = rate(n, threads, args.decisions, physics_only)
            out[key][f"N={n} threads={threads}"] = {"per_s": round(r), "over_one": round(r / one, 3)}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "batch_threads.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
