"""Can the pitch-only dog turn by striding differently on its left and right legs? Open-loop, in the Gymnasium env.

Each case plays the trot generator with one stride for the left legs (fl, hl) and another for the right legs (fr, hr)
— stride ± half-difference — for 10 s (seed 0), and reports the forward speed and yaw rate after the first 2 s, or
the fall (|roll| or |pitch| > 0.7 rad, torso < 0.4 m). Gaits: the trot (diagonal pairs), the trot with a longer
stance (duty 0.6, 0.7), and a bound (front pair, then hind pair), which can pivot about the feet of one pair without
the feet slipping sideways: at the trot's 2 Hz, and at 3 Hz with duty 0.4 and a higher lift (the command task's
turn_gait bound). Figures go to bench/results/turning.{json,md}.
Run: .venv/bin/python bench/probes/probe_turning.py
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from dqn_decision.actions import SteeringConfig
from dog_learning.env import BionicDogEnv, EnvConfig
from dqn_decision.gait import TrotConfig, foot_offset
from dog_common.robots import BIONIC_DOG as robot

RESULTS = Path(__file__).resolve().parents[1] / "results"
GAITS = {
    "trot": ((0.0, 0.5, 0.5, 0.0), 0.5, 2.0, 0.08),
    "trot, duty 0.6": ((0.0, 0.5, 0.5, 0.0), 0.6, 2.0, 0.08),
    "trot, duty 0.7": ((0.0, 0.5, 0.5, 0.0), 0.7, 2.0, 0.08),
    "bound": ((0.0, 0.0, 0.5, 0.5), 0.5, 2.0, 0.08),
    "bound, 3 Hz, duty 0.4, lift 0.12": ((0.0, 0.0, 0.5, 0.5), 0.4, 3.0, 0.12),
}
_S = SteeringConfig()
BOUND = f"bound, {_S.bound_frequency_hz:g} Hz, duty {_S.bound_duty_factor:g}, lift {_S.bound_swing_height_m:g}"
GAITS[BOUND] = ((0.0, 0.0, 0.5, 0.5), _S.bound_duty_factor, _S.bound_frequency_hz, _S.bound_swing_height_m)
"""(leg phase offsets, duty factor, frequency Hz, toe lift m). The last is SteeringConfig's bound (turn_gait bound)."""
BOUND_CASE = (_S.bound_stride_m, round(0.3 / _S.bound_yaw_rate_per_difference_radps_per_m, 3))
"""The bound's stride and the map's half-difference for +0.3 rad/s."""
CASES = ((0.1, 0.0), (0.2, 0.0), (0.15, 0.01), (0.15, 0.02), (0.15, 0.03), (0.15, -0.03), (0.2, 0.04), (0.2, 0.05), (0.1, 0.06),
         (0.0, 0.06), (0.0, 0.1), (0.0, 0.15), (0.0, 0.2))
"""(stride m, half-difference m): the right legs stride stride + d, the left ones stride − d (d > 0 turns left)."""
LEFT = tuple(leg[1] == "l" for leg in robot.leg_names)


def targets(phase: float, left_m: float, right_m: float, offsets, trot: TrotConfig) -> np.ndarray:
    out = np.empty(robot.num_joints)
    for leg, offset in enumerate(offsets):
        stride = left_m if LEFT[leg] else right_m
        out[3 * leg:3 * leg + 3] = robot.kinematics.ik_planar(*foot_offset((phase + offset) % 1.0, stride, trot))
    return out


def run(gait: str, stride_m: float, half_difference_m: float, seconds: float = 10.0, seed: int = 0) -> dict:
    offsets, duty, frequency, lift = GAITS[gait]
    env = BionicDogEnv(EnvConfig(episode_s=60.0))
    env.reset(seed=seed)
    trot = replace(env.config.trot, duty_factor=duty, frequency_hz=frequency, swing_height_m=lift)
    p, pd, dt = env.physics, env.pd, env.config.decision_period_s
    q, qd = p.joint_positions_view, p.joint_velocities_view
    phase, left, right, trace = 0.0, 0.0, 0.0, []
    for _ in range(round(seconds / dt)):
        # Ramp the strides in at the action sets' rate limit (0.05 m per decision).
        left += float(np.clip(stride_m - half_difference_m - left, -0.05, 0.05))
        right += float(np.clip(stride_m + half_difference_m - right, -0.05, 0.05))
        phase = (phase + trot.frequency_hz * dt) % 1.0
        goal = pd.validate_targets(targets(phase, left, right, offsets, trot))
        for _ in range(env.n_substeps):
            pd.compute(goal, q, qd, out=p.ctrl_view)
            p.step()
        roll, pitch, yaw = p.rpy_rad
        if p.torso_height_m < 0.4 or abs(roll) > 0.7 or abs(pitch) > 0.7:
            return {"gait": gait, "seed": seed, "stride_m": stride_m, "half_difference_m": half_difference_m,
                    "fell_at_s": round(p.data.time, 2)}
        trace.append((p.data.time, p.data.qpos[0], p.data.qpos[1], yaw))
    a = np.array(trace)[round(2.0 / dt):]
    yaw = np.unwrap(a[:, 3])
    span = a[-1, 0] - a[0, 0]
    path = float(np.sum(np.hypot(np.diff(a[:, 1]), np.diff(a[:, 2]))))
    return {"gait": gait, "seed": seed, "stride_m": stride_m, "half_difference_m": half_difference_m, "fell_at_s": None,
            "speed_mps": round(path / span, 3), "yaw_rate_radps": round(float(yaw[-1] - yaw[0]) / span, 3)}


def main() -> None:
    rows = []
    for gait in GAITS:
        for stride, diff in CASES:
            row = run(gait, stride, diff)
            rows.append(row)
            print(row, flush=True)
    # How much the bound's yaw rate varies from episode to episode: the same strides on other seeds.
    seeds = []
    for seed in range(1, 8):
        row = run(BOUND, *BOUND_CASE, seed=seed)
        seeds.append(row)
        print(row, flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "turning.json").write_text(json.dumps({"cases": rows, "bound_seeds": seeds}, indent=1) + "\n")
    lines = ["# Turning by left/right stride difference (open loop, seed 0, 10 s)", "",
             "`.venv/bin/python bench/probes/probe_turning.py`; speed and yaw rate after the first 2 s.", "",
             "| gait | stride (m) | half-difference (m) | result | speed (m/s) | yaw rate (rad/s) |", "|---|---|---|---|---|---|"]
    for r in rows:
        fell = r["fell_at_s"] is not None
        lines.append(f"| {r['gait']} | {r['stride_m']} | {r['half_difference_m']} | "
                     + (f"fell at {r['fell_at_s']} s | - | - |" if fell else f"walks | {r['speed_mps']} | {r['yaw_rate_radps']:+.3f} |"))
    lines += ["", f"The {BOUND} at stride {BOUND_CASE[0]} m and half-difference {BOUND_CASE[1]} m (the map's +0.3 rad/s) on seeds 1–7:", "",
              "| seed | result | speed (m/s) | yaw rate (rad/s) |", "|---|---|---|---|"]
    for r in seeds:
        lines.append(f"| {r['seed']} | " + (f"fell at {r['fell_at_s']} s | - | - |" if r["fell_at_s"] is not None
                                          else f"walks | {r['speed_mps']} | {r['yaw_rate_radps']:+.3f} |"))
    (RESULTS / "turning.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
