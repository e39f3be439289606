"""The robust policy's walk played open-loop on rough ground, with and without the phase_stride roll reflex.

The walk generator of the shipped robust policy (its contract: walk gait, its trot action at every decision) on
4 cm steps, 8° slopes and 4 cm bumps (difficulty 1), nominal dynamics, 20 s episodes on dog-eval's seeds of
--seed 7 (neither training's nor the matrix's), once with ActionSetConfig.roll_gain_m_per_rad 0 and once with each
--gains value. Falls and mean distance go to bench/results/walk_reflex.json.
Run: .venv/bin/python bench/probes/probe_walk_reflex.py [--episodes 20] [--gains 0 0.3]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from dog_learning import checkpoint as ckpt
from dog_learning.env import BionicDogEnv
from dog_learning.evaluate import eval_seed

RESULTS = Path(__file__).resolve().parents[1] / "results"


def walk(terrain: str, gain: float, episodes: int, seed: int) -> dict:
    contract = ckpt.load_policy(ckpt.named_policy_path("robust")).contract
    config = ckpt.env_config_for(contract, episode_s=20.0, terrain=terrain, terrain_difficulty=1.0)
    config = dataclasses.replace(config, actions=dataclasses.replace(config.actions, roll_gain_m_per_rad=gain))
    env = BionicDogEnv(config)
    falls, distances = 0, []
    for i in range(episodes):
        env.reset(seed=eval_seed(seed, i))
        while True:
            _, _, terminated, truncated, info = env.step(env.trot_action())
            if terminated or truncated:
                break
        falls += bool(info["fell"])
        distances.append(float(env.physics.data.qpos[0]))
    return {"terrain": terrain, "roll_gain_m_per_rad": gain, "falls": falls, "episodes": episodes,
            "mean_distance_m": float(np.mean(distances))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--gains", type=float, nargs="+", default=[0.0, 0.3])
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", type=Path, default=RESULTS / "walk_reflex.json")
    args = parser.parse_args(argv)
    rows = []
    for terrain in ("steps", "slope", "bumps"):
        for gain in args.gains:
            rows.append(walk(terrain, gain, args.episodes, args.seed))
            r = rows[-1]
            print(f"{terrain}, roll gain {gain:g} m/rad: {r['falls']}/{r['episodes']} falls, "
                  f"{r['mean_distance_m']:.2f} m on average", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
