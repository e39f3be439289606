"""`make demo`: the dog under the open-loop trot for 10 s in simulation, with its gait metrics."""

from __future__ import annotations

import argparse

from dqn_decision.policies import OpenLoopTrot

from .env import BionicDogEnv
from .metrics import gait_metrics


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=10.0, help="episode length (s)")
    parser.add_argument("--seed", type=int, default=0, help="reset seed")
    args = parser.parse_args(argv)
    env = BionicDogEnv(record=True, episode_s=args.seconds)
    policy = OpenLoopTrot(env)
    obs, info = env.reset(seed=args.seed)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        if env.decision % 20 == 0:
            print(f"t={info['time_s']:5.2f} s  x={info['x_m']:6.3f} m  reward={reward:6.3f}  height={info['torso_height_m']:.3f} m")
        if terminated or truncated:
            break
    metrics = gait_metrics(env.unwrapped.recorder.arrays(), info["fell"], foot_radius_m=env.unwrapped.physics.geometry.foot_radius_m)
    print(f"\nopen-loop trot, {metrics.duration_s:.1f} s, return {total:.2f}")
    for key, value in metrics.as_dict().items():
        print(f"  {key:20s} {value:.4f}" if isinstance(value, float) else f"  {key:20s} {value}")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
