"""The square patrol in-process: the env (command task) under dog-patrol's pure pursuit, many seeds, no DDS.

The env takes a command each decision (the pursuit updates it every other one, 10 Hz, as dog-patrol does over
DDS). Reports per seed whether the two laps finished, a fall, the sim time and the distance from the start at the
end; writes bench/results/patrol_sim.json.
Run: .venv/bin/python bench/probes/probe_patrol_sim.py [--policies steering steering_bound command] [--seeds 20]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from dog_learning.env import BionicDogEnv, EnvConfig
from dqn_decision.node_config import DecisionNodeConfig, resolve_policy
from dqn_decision.patrol import PatrolConfig, patrol_in_env

RESULTS = Path(__file__).resolve().parents[1] / "results"


def env_and_policy(name: str, episode_s: float):
    """(EnvConfig, greedy policy or None for an open-loop map) of a policy value, as the decision node resolves it."""
    policy, config = resolve_policy(DecisionNodeConfig(policy=name), EnvConfig())
    return dataclasses.replace(config, episode_s=episode_s), policy


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policies", nargs="+", default=["steering", "steering_bound", "command"])
    parser.add_argument("--seeds", type=int, default=20, help="episode seeds 1..N")
    parser.add_argument("--episode-s", type=float, default=240.0)
    parser.add_argument("--out", type=Path, default=RESULTS / "patrol_sim.json")
    args = parser.parse_args(argv)
    results = {}
    for name in args.policies:
        config, policy = env_and_policy(name, args.episode_s)
        env = BionicDogEnv(config)
        act = (lambda obs: env.actions.NO_CORRECTION) if policy is None else policy
        rows = [patrol_in_env(env, act, seed, PatrolConfig()) for seed in range(1, args.seeds + 1)]
        done = [r for r in rows if r["finished"]]
        summary = {"finished": len(done), "falls": sum(r["fell"] for r in rows), "episodes": len(rows),
                   "end_from_start_m_max": max((r["end_from_start_m"] for r in done), default=None),
                   "sim_s_range": [min((r["sim_s"] for r in done), default=None), max((r["sim_s"] for r in done), default=None)]}
        results[name] = {"summary": summary, "episodes": rows}
        print(name, summary, flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
