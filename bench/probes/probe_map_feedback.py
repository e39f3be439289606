"""The command map's feedback, switched on and off: the trot's roll reflex and the bound's heading loop, in-process.

For each variant of the bound map (`policy:=steering_bound`, action 4 at every decision): falls on random
schedules (20 s, drawn like the training commands), the two turns of the fixed schedule (mean yaw rate after the
segment's first 1.5 s), the stop (time to < 0.05 m/s), and 20 s straight at 1.0 m/s (|roll|, |pitch| p95 after
the first 1.5 s; forward speed). Seeds 1000+ (fixed), 2000+ (random), 3000+ (straight): neither dog-eval's nor
training's. Figures go to bench/results/map_feedback.json.
Run: .venv/bin/python bench/probes/probe_map_feedback.py [--random 100] [--fixed 20] [--straight 10]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from dqn_decision.actions import LEGACY_STEERING, SteeringConfig
from dqn_decision.command import FIXED_SCHEDULE, Segment, random_schedule, schedule_duration_s
from dog_learning.command_eval import SETTLE_S, schedule_metrics, trace_row
from dog_learning.env import BionicDogEnv, EnvConfig
from dog_common.command import VelocityCommand

RESULTS = Path(__file__).resolve().parents[1] / "results"
FLIP_ROLL = "flip_roll"
"""A variant's key: the action set is given −roll (the reflex pushes the wrong way)."""
_LOOP = ("bound_heading_gain_m_per_rad", "bound_yaw_rate_gain_m_per_radps")
VARIANTS = {
    "off (the map before)": dict(LEGACY_STEERING),
    "roll reflex with the roll's sign flipped": {FLIP_ROLL: True, **{name: 0.0 for name in _LOOP}},
    "roll reflex only": {name: 0.0 for name in _LOOP},
    "heading loop only": {"roll_gain_m_per_rad": 0.0},
    "both (the default)": {},
}


def episode(env: BionicDogEnv, schedule, seed: int) -> tuple[np.ndarray, bool]:
    env.reset(seed=seed, options={"schedule": schedule})
    rows = []
    while True:
        _, _, terminated, truncated, info = env.step(env.actions.NO_CORRECTION)
        rows.append(trace_row(info))
        if terminated or truncated:
            return np.array(rows), bool(info["fell"])


def fall_of(trace: np.ndarray, seed: int) -> dict:
    """What a falling random-schedule episode was doing: the last command, and roll and pitch 2 s and 0 s before the end."""
    end, before = trace[-1], trace[max(0, len(trace) - 41)]
    return {"seed": seed, "time_s": float(end[0]), "command_forward_mps": float(end[1]),
            "command_yaw_rate_radps": float(end[2]), "roll_2s_before_rad": float(before[8]), "roll_at_end_rad": float(end[8]),
            "pitch_at_end_rad": float(end[9])}


def measure(steering: SteeringConfig, n_random: int, n_fixed: int, n_straight: int, flip_roll: bool = False) -> dict:
    def env(duration_s: float) -> BionicDogEnv:
        out = BionicDogEnv(EnvConfig(task="command", action_set="steering", observation="command",
                                     episode_s=duration_s, steering=steering))
        if flip_roll:
            set_roll = out.actions.set_roll
            out.actions.set_roll = lambda roll_rad: set_roll(-roll_rad)
        return out

    fixed_env, period = env(schedule_duration_s(FIXED_SCHEDULE)), EnvConfig().decision_period_s
    turns, stops, fixed_falls = [], [], 0
    for seed in range(1000, 1000 + n_fixed):
        trace, fell = episode(fixed_env, FIXED_SCHEDULE, seed)
        fixed_falls += fell
        m = {s.label: s for s in schedule_metrics(trace, FIXED_SCHEDULE, period)}
        nan = float("nan")  # segments after a fall
        turns.append((getattr(m.get("turn left"), "yaw_rate_mean_radps", nan), getattr(m.get("turn right"), "yaw_rate_mean_radps", nan)))
        stops.append(getattr(m.get("stop"), "time_to_stop_s", nan))
    random_env, random_falls = env(20.0), []
    for seed in range(2000, 2000 + n_random):
        trace, fell = episode(random_env, random_schedule(seed, 20.0), seed)
        if fell:
            random_falls.append(fall_of(trace, seed))
    straight = (Segment("straight 1.0", 20.0, VelocityCommand(1.0, 0.0)),)
    straight_env, rp95, speeds, straight_falls = env(20.0), [], [], 0
    for seed in range(3000, 3000 + n_straight):
        trace, fell = episode(straight_env, straight, seed)
        straight_falls += fell
        settled = trace[:, 0] > SETTLE_S if trace[-1, 0] > SETTLE_S else trace[:, 0] >= 0.0  # a fall inside SETTLE_S
        rp95.append(np.percentile(np.abs(trace[settled][:, 8:10]), 95, axis=0))
        speeds.append(trace[settled][:, 3].mean())
    turns = np.array(turns)
    return {
        "random_falls": len(random_falls), "random_episodes": n_random, "random_falling_episodes": random_falls,
        "fixed_falls": fixed_falls, "fixed_episodes": n_fixed,
        "turn_left_yaw_rate_radps": float(np.nanmean(turns[:, 0])), "turn_right_yaw_rate_radps": float(np.nanmean(turns[:, 1])),
        "stop_s_mean": float(np.nanmean(stops)), "stop_s_worst": float(np.nanmax(stops)),
        "straight_1_falls": straight_falls, "straight_1_roll_p95_worst_rad": float(np.max(rp95, axis=0)[0]),
        "straight_1_pitch_p95_worst_rad": float(np.max(rp95, axis=0)[1]), "straight_1_speed_mps": float(np.mean(speeds)),
        "fixed_means_over": "the episodes that reached the segment",
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--random", type=int, default=100, help="random-schedule episodes")
    parser.add_argument("--fixed", type=int, default=20, help="fixed-schedule episodes")
    parser.add_argument("--straight", type=int, default=10, help="episodes straight at 1.0 m/s")
    parser.add_argument("--out", type=Path, default=RESULTS / "map_feedback.json")
    args = parser.parse_args(argv)
    results = {}
    for name, overrides in VARIANTS.items():
        settings = {k: v for k, v in overrides.items() if k != FLIP_ROLL}
        steering = dataclasses.replace(SteeringConfig(turn_gait="bound"), **settings)
        results[name] = {"overrides": overrides,
                         **measure(steering, args.random, args.fixed, args.straight, overrides.get(FLIP_ROLL, False))}
        r = results[name]
        print(f"{name}: random falls {r['random_falls']}/{r['random_episodes']}, fixed falls {r['fixed_falls']}/{r['fixed_episodes']},"
              f" 1.0 m/s falls {r['straight_1_falls']}/{args.straight}, turns {r['turn_left_yaw_rate_radps']:+.3f}"
              f" / {r['turn_right_yaw_rate_radps']:+.3f} rad/s, stop {r['stop_s_mean']:.2f} s (worst {r['stop_s_worst']:.2f}),"
              f" 1.0 m/s: roll p95 {r['straight_1_roll_p95_worst_rad']:.3f} rad, {r['straight_1_speed_mps']:.3f} m/s", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
