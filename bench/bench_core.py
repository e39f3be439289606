"""Core benchmark: raw mj_step rate on the dog model versus physics steps/s through the Gymnasium env."""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np

from dog_learning.env import BionicDogEnv
from dqn_decision.policies import OpenLoopTrot

RESULTS = Path(__file__).resolve().parent / "results"


def trot_controls(seconds: float) -> np.ndarray:
    """The efforts the open-loop trot applies at every physics step, recorded once."""
    env = BionicDogEnv(episode_s=seconds)
    env.reset(seed=0)
    policy = OpenLoopTrot(env)
    controls = []
    for _ in range(env.max_decisions):
        targets = env.pd.validate_targets(env.actions.targets(policy(None)))
        env._decision += 1
        for _ in range(env.n_substeps):
            env.pd.compute(targets, env.physics.joint_positions_view, env.physics.joint_velocities_view, out=env.physics.ctrl_view)
            controls.append(env.physics.ctrl_view.copy())
            mujoco.mj_step(env.physics.model, env.physics.data)
    return np.array(controls)


def raw_rate(controls: np.ndarray) -> float:
    """mj_step steps/s replaying recorded efforts (the same trajectory as the env run)."""
    env = BionicDogEnv()
    env.reset(seed=0)
    model, data = env.physics.model, env.physics.data
    start = time.perf_counter()
    for ctrl in controls:
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
    return len(controls) / (time.perf_counter() - start)


def env_rate(seconds: float) -> float:
    """Physics steps/s through BionicDogEnv.step (PD every physics step, reward every decision)."""
    env = BionicDogEnv(episode_s=seconds)
    policy = OpenLoopTrot(env)
    obs, _ = env.reset(seed=0)
    start = time.perf_counter()
    steps = 0
    while True:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        steps += env.n_substeps
        if terminated or truncated:
            break
    return steps / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per measurement")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved repeats; the median is reported")
    parser.add_argument("--out", type=Path, default=RESULTS / "core.json", help="where to write the figures")
    args = parser.parse_args(argv)
    controls = trot_controls(args.seconds)
    raws, envs = [], []
    for _ in range(args.repeats):
        raws.append(raw_rate(controls))
        envs.append(env_rate(args.seconds))
    raw, env = statistics.median(raws), statistics.median(envs)
    result = {
        "raw_mj_step_steps_per_s": round(raw),
        "env_physics_steps_per_s": round(env),
        "env_over_raw": round(env / raw, 3),
        "target_env_over_raw": 0.70,
        "ratios_per_repeat": [round(e / r, 3) for e, r in zip(envs, raws)],
        "simulated_s": args.seconds,
        "repeats": args.repeats,
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "date": time.strftime("%Y-%m-%d"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
