"""How fast can the robust policy's walk climb 8° slopes open-loop? Uphill speed per rate, stride and reflex.

The walk generator of the shipped robust policy (its contract) on slopes of difficulty 1, nominal dynamics, one action
held for whole 20 s episodes on dog-eval's seeds of --seed 7, 10 episodes per variant. A variant is
RATE,STRIDE,ROLL,PITCH: the phase rate, the stride level (m), the roll reflex gain (m/rad, as `--roll-reflex-m-per-rad`)
and a pitch reflex gain that no action set has (m/rad: the front legs longer and the hind legs shorter by that × the
measured pitch, within ±0.05 m). Falls, speed, uphill speed (dog-eval's) and slip ratio go to
bench/results/walk_uphill.json. Run: .venv/bin/python bench/probes/probe_walk_uphill.py [--episodes 10] [VARIANT ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

import dqn_decision.actions as actions
import dqn_decision.gait as gait
from dog_learning import checkpoint as ckpt
from dog_learning.evaluate import eval_seed
from dog_learning.matrix import run_cell

RESULTS = Path(__file__).resolve().parents[1] / "results"
VARIANTS = ["1.0,0.2,0,0", "1.0,0.3,0,0", "1.25,0.3,0,0", "1.5,0.2,0,0", "1.5,0.3,0,0", "1.5,0.3,0.3,0",
            "1.5,0.3,0,0.2", "1.5,0.3,0,-0.2", "1.5,0.3,0,0.4", "1.5,0.3,0,-0.4"]
PITCH_LIMIT_M = 0.05
pitch_reflex = {"gain_m_per_rad": 0.0, "pitch_rad": 0.0}


def targets_with_pitch_reflex(phase, stride_m, config, right_extension_m=0.0):
    """gait.trot_targets with the probe's pitch reflex added to the roll reflex."""
    e = float(np.clip(pitch_reflex["gain_m_per_rad"] * pitch_reflex["pitch_rad"], -PITCH_LIMIT_M, PITCH_LIMIT_M))
    targets = np.empty(gait.robot.num_joints)
    for leg, offset in enumerate(gait.GAIT_PHASE_OFFSETS[config.gait]):
        x, z = gait.foot_offset((phase + offset) % 1.0, stride_m, config)
        longer = gait._extension(leg, right_extension_m) + (e if gait.robot.leg_names[leg][0] == "f" else -e)
        targets[3 * leg : 3 * leg + 3] = gait.robot.kinematics.ik_planar(x, z - longer)
    return targets


def variant(spec: str, episodes: int, seed: int) -> dict:
    rate, stride, roll_gain, pitch_gain = (float(v) for v in spec.split(","))
    contract = ckpt.load_policy(ckpt.named_policy_path("robust")).contract
    base = ckpt.env_config_for(contract, episode_s=20.0, terrain="slope", terrain_difficulty=1.0)
    config = dataclasses.replace(base, actions=dataclasses.replace(base.actions, roll_gain_m_per_rad=roll_gain))
    levels = config.actions.stride_levels_m
    action = config.actions.phase_rates.index(rate) * len(levels) + levels.index(stride)
    pitch_reflex["gain_m_per_rad"] = pitch_gain

    class Held:
        def __init__(self, env):
            self.env = env

        def reset(self):
            pass

        def __call__(self, obs):
            pitch_reflex["pitch_rad"] = self.env.physics.pitch_rad
            return action

    cell = run_cell(Held, config, episodes, lambda i: eval_seed(seed, i))
    return {"phase_rate": rate, "stride_m": stride, "roll_gain_m_per_rad": roll_gain, "pitch_gain_m_per_rad": pitch_gain,
            **{k: cell[k] for k in ("episodes", "falls", "forward_speed_mps", "uphill_speed_mps", "slip_ratio")}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("variants", nargs="*", default=VARIANTS)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", type=Path, default=RESULTS / "walk_uphill.json")
    args = parser.parse_args(argv)
    actions.trot_targets = targets_with_pitch_reflex
    rows = []
    for spec in args.variants:
        rows.append(variant(spec, args.episodes, args.seed))
        r = rows[-1]
        print(f"{spec}: {r['falls']}/{r['episodes']} falls, {r['forward_speed_mps']:.3f} m/s, uphill "
              f"{r['uphill_speed_mps']:.3f} m/s, slip ratio {r['slip_ratio']:.3f}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
