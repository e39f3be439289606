"""Variants of the robust policy's walk played open-loop on 4 cm steps: what might keep it from rolling over.

Each variant holds one action (a phase rate and a stride of the walk's action set) for 20 s episodes on steps at
difficulty 1, nominal dynamics, on dog-eval's seeds of --seed 7 (neither training's nor the matrix's). Variants not
in the product are patched in here only: a heading hold (the stride half-difference −gain × IMU yaw, within a
limit), a roll-rate term added to the roll reflex, and the walk's diagonal leg sequence (fl, hr, fr, hl) instead of
its lateral one. Falls, mean distance and |yaw| p95 go to bench/results/walk_steps.json.
Run: .venv/bin/python bench/probes/probe_walk_steps.py [--episodes 20]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from dqn_decision import actions, gait
from dog_learning import checkpoint as ckpt
from dog_learning.env import BionicDogEnv
from dog_learning.evaluate import eval_seed

RESULTS = Path(__file__).resolve().parents[1] / "results"
DIAGONAL_WALK = (0.0, 0.5, 0.75, 0.25)
"""Leg phase offsets (fl, fr, hl, hr) of a diagonal-sequence walk."""


class PatchedWalk(actions.PhaseStrideActions):
    """The phase_stride set with a heading hold and a roll-rate term (both off at 0)."""

    heading_gain_m_per_rad = 0.0
    heading_limit_m = 0.0
    roll_rate_gain_s = 0.0
    yaw_rad = 0.0
    roll_rate_radps = 0.0

    def set_roll(self, roll_rad: float) -> None:
        super().set_roll(roll_rad + self.roll_rate_gain_s * self.roll_rate_radps)

    def targets(self, action: int) -> np.ndarray:
        plain = super().targets(action)  # advances the phase and the stride
        if self.heading_gain_m_per_rad == 0.0:
            return plain
        c = self.config
        extension = actions.roll_extension_m(c.roll_gain_m_per_rad, self._roll_rad, c.max_leg_extension_m)
        d = min(max(-self.heading_gain_m_per_rad * self.yaw_rad, -self.heading_limit_m), self.heading_limit_m)
        return gait.steering_targets(self._phase, self._stride - d, self._stride + d, 1.0, self.trot,
                                     right_extension_m=extension)


def walk(name: str, episodes: int, seed: int, rate: float = 1.0, stride: float = 0.2, roll_gain: float = 0.0,
         heading: tuple[float, float] = (0.0, 0.0), roll_rate_gain_s: float = 0.0, diagonal: bool = False) -> dict:
    contract = ckpt.load_policy(ckpt.named_policy_path("robust")).contract
    config = ckpt.env_config_for(contract, episode_s=20.0, terrain="steps", terrain_difficulty=1.0)
    rates = config.actions.phase_rates if rate in config.actions.phase_rates else (rate, 1.0, 1.5)
    config = dataclasses.replace(config, actions=dataclasses.replace(config.actions, roll_gain_m_per_rad=roll_gain,
                                                                     phase_rates=rates))
    lateral = gait.GAIT_PHASE_OFFSETS["walk"]
    gait.GAIT_PHASE_OFFSETS["walk"] = DIAGONAL_WALK if diagonal else lateral
    try:
        env = BionicDogEnv(config)
        patched = PatchedWalk(config.trot, config.actions, config.decision_period_s)
        patched.heading_gain_m_per_rad, patched.heading_limit_m = heading
        patched.roll_rate_gain_s = roll_rate_gain_s
        env.actions = patched
        action = rates.index(rate) * len(config.actions.stride_levels_m) + config.actions.stride_levels_m.index(stride)
        falls, distances, yaws = 0, [], []
        for i in range(episodes):
            env.reset(seed=eval_seed(seed, i))
            while True:
                rpy = env.physics.rpy_rad
                patched.yaw_rad = float(rpy[2])
                patched.roll_rate_radps = float(env.physics.data.qvel[3])
                _, _, terminated, truncated, info = env.step(action)
                yaws.append(abs(float(env.physics.rpy_rad[2])))
                if terminated or truncated:
                    break
            falls += bool(info["fell"])
            distances.append(float(env.physics.data.qpos[0]))
    finally:
        gait.GAIT_PHASE_OFFSETS["walk"] = lateral
    return {"variant": name, "phase_rate": rate, "stride_m": stride, "roll_gain_m_per_rad": roll_gain,
            "heading_gain_m_per_rad": heading[0], "heading_limit_m": heading[1], "roll_rate_gain_s": roll_rate_gain_s,
            "diagonal_sequence": diagonal, "falls": falls, "episodes": episodes,
            "mean_distance_m": float(np.mean(distances)), "abs_yaw_p95_rad": float(np.percentile(yaws, 95))}


VARIANTS = {
    "walk": {},
    "walk + roll reflex 0.3": {"roll_gain": 0.3},
    "+ heading hold 0.5 m/rad (±0.1 m)": {"roll_gain": 0.3, "heading": (0.5, 0.1)},
    "+ heading hold 0.2 m/rad (±0.03 m)": {"roll_gain": 0.3, "heading": (0.2, 0.03)},
    "+ roll rate 0.05 s": {"roll_gain": 0.3, "roll_rate_gain_s": 0.05},
    "+ diagonal sequence": {"roll_gain": 0.3, "diagonal": True},
    "+ rate 0.75": {"roll_gain": 0.3, "rate": 0.75},
    "+ rate 0.75, stride 0.1": {"roll_gain": 0.3, "rate": 0.75, "stride": 0.1},
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", type=Path, default=RESULTS / "walk_steps.json")
    args = parser.parse_args(argv)
    rows = []
    for name, kwargs in VARIANTS.items():
        rows.append(walk(name, args.episodes, args.seed, **kwargs))
        r = rows[-1]
        print(f"{name:40s} {r['falls']:2d}/{r['episodes']} falls, {r['mean_distance_m']:.2f} m on average, "
              f"|yaw| p95 {r['abs_yaw_p95_rad']:.3f} rad", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
