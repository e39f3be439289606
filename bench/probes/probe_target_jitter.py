"""How late may the realtime executor use a decision's targets? The shipped policy with jittered target latency, in-process.

Each decision's targets reach the PD law L ~ U{0..LMAX} physics steps after the state they were computed from (drawn
per decision, as when a loaded decision node answers late; joint_executor's `max_target_age_steps` minus one decision
period bounds LMAX in realtime). Episodes of 20 s from eval_seed(5, i), nominal dynamics, flat ground. Writes falls,
speed and roll/pitch p95 per LMAX to bench/results/target_jitter.json. Run:
.venv/bin/python bench/probes/probe_target_jitter.py [--policy shipped] [--episodes 60] [--lmax 0 5 10 15 25]
"""

import argparse
import json
from pathlib import Path

import numpy as np

import dog_learning.env as dog_env
from dog_learning import checkpoint as ckpt
from dog_learning.evaluate import run_episodes, summarize
from sim_bridge.randomization import LatencyBuffer, RandomizationRanges

OUT = Path(__file__).resolve().parents[1] / "results" / "target_jitter.json"


class JitteredLatency(LatencyBuffer):
    """A LatencyBuffer whose delay is drawn per decision from U{0..lmax}."""

    rng = np.random.default_rng(0)
    lmax = 0

    def push(self, targets: np.ndarray) -> None:
        due = self._step + int(self.rng.integers(0, self.lmax + 1))
        self._queue.append((due, np.array(targets, dtype=np.float64)))
        self._queue.sort(key=lambda item: item[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="shipped")
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--lmax", type=int, nargs="+", default=[0, 5, 10, 15, 25])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    policy = ckpt.load_policy(ckpt.named_policy_path(args.policy) or args.policy)
    dog_env.LatencyBuffer = JitteredLatency
    cfg = ckpt.env_config_for(policy.contract, episode_s=20.0, randomize=("latency",),
                              randomization=RandomizationRanges(latency_steps=(0, 0)))
    rows = []
    for lmax in args.lmax:
        JitteredLatency.rng, JitteredLatency.lmax = np.random.default_rng(lmax), lmax
        s = summarize(run_episodes(lambda env: policy, cfg, args.episodes, 5))
        row = {"lmax_steps": lmax, "episodes": s["episodes"], "falls": s["falls"],
               "forward_speed_mps": round(s["forward_speed_mps"], 3), "roll_p95_rad": round(s["roll_p95_rad"], 3),
               "pitch_p95_rad": round(s["pitch_p95_rad"], 3), "roll_p95_worst_rad": round(s["roll_p95_rad_worst"], 3)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"policy": args.policy, "episode_s": 20.0, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
