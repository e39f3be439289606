"""What the paper's reward pays the robust policy's walk per action, on flat ground: why the policy walks slowly.

Each action of the robust policy's action set (phase rate × stride 0.2 and 0.3 m) held for 3 episodes of 10 s on
flat ground, nominal dynamics, dog-eval's seeds of --seed 7. Per decision: the weighted forward term k1·r_forward,
the weighted stride term k3·r_step (the paper's band: 0.08–0.15 m of toe travel per decision earns, outside it
costs), the share of decisions inside the band, the median toe travel, and the distance walked. Figures go to
bench/results/walk_reward.json. Run: .venv/bin/python bench/probes/probe_walk_reward.py
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from dog_learning import checkpoint as ckpt
from dog_learning.env import BionicDogEnv
from dog_learning.evaluate import eval_seed

RESULTS = Path(__file__).resolve().parents[1] / "results"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", type=Path, default=RESULTS / "walk_reward.json")
    args = parser.parse_args(argv)
    contract = ckpt.load_policy(ckpt.named_policy_path("robust")).contract
    env = BionicDogEnv(ckpt.env_config_for(contract, episode_s=10.0))
    reward, actions = env.config.reward, env.config.actions
    rows = []
    for rate in actions.phase_rates:
        for stride in (0.2, 0.3):
            action = actions.phase_rates.index(rate) * len(actions.stride_levels_m) + actions.stride_levels_m.index(stride)
            forward, step, travel, distance = [], [], [], []
            for i in range(args.episodes):
                env.reset(seed=eval_seed(args.seed, i))
                while True:
                    _, _, terminated, truncated, info = env.step(action)
                    forward.append(info["r_forward"])
                    step.append(info["r_step"])
                    travel.append(info["stride_m"])
                    if terminated or truncated:
                        break
                distance.append(info["x_m"])
            travel = np.array(travel)
            rows.append({"phase_rate": rate, "stride_m": stride,
                         "k1_r_forward": reward.k_forward * float(np.mean(forward)),
                         "k3_r_step": reward.k_step * float(np.mean(step)),
                         "in_band": float(np.mean((travel >= reward.stride_min_m) & (travel <= reward.stride_max_m))),
                         "toe_travel_median_m": float(np.median(travel)),
                         "speed_mps": float(np.mean(distance)) / 10.0})
            r = rows[-1]
            print(f"rate {rate:g}, stride {stride:g}: {r['speed_mps']:.2f} m/s; per decision k1·r_forward "
                  f"{r['k1_r_forward']:.3f} + k3·r_step {r['k3_r_step']:.3f} = {r['k1_r_forward'] + r['k3_r_step']:.3f}; "
                  f"{r['in_band']:.0%} in the band, toe travel median {r['toe_travel_median_m']:.3f} m", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
