"""Restarting the gait after a hold, in the Gymnasium env: how long must the dog stand before it walks again?

The shipped policy walks for k decisions (45, 52, 60, 67; seeds 21-32, or more with --seeds), the policy stops; the
targets of the last decision stay for 50 physics steps (the executor's hold_after_s), then the measured pose is latched
and settled to the stance (joint_executor.hold); then the gait restarts from the stance and the policy walks 150
decisions. Two rules for the restart: after a fixed stand of `hold_s`, and once the dog has been still (every joint
slower than 0.1 rad/s and the IMU's angular velocity below 0.05 rad/s) for 0.1 s, as the decision node does
(restart_still_s, still_joint_velocity_radps, still_angular_velocity_radps). The decision node's restart rule comes
from this run. Run: .venv/bin/python bench/probes/probe_restart_after_hold.py [--seeds 24]
"""

import argparse

import numpy as np

from dog_learning import checkpoint as ckpt
from dog_learning.env import BionicDogEnv, EnvConfig
from dqn_decision.node_config import DecisionNodeConfig
from joint_executor.hold import hold_targets
from dog_common.robots import BIONIC_DOG as robot

STALE_STEPS = 50
SETTLE_S = 0.2
STILL = DecisionNodeConfig()


def fallen(p) -> bool:
    roll, pitch, _ = p.rpy_rad
    return p.torso_height_m < 0.4 or abs(roll) > 0.7 or abs(pitch) > 0.7


def still(p) -> bool:
    return (float(np.max(np.abs(p.joint_velocities_view))) < STILL.still_joint_velocity_radps
            and float(np.max(np.abs(p.imu_angular_velocity_radps))) < STILL.still_angular_velocity_radps)


def trial(policy, seed: int, k: int, hold_s: float | None):
    """(1 fell after the restart / 0 walked on, seconds stood), or None (fell before or during the hold).

    hold_s None: restart once still for restart_still_s (at most restart_stand_s).
    """
    env = BionicDogEnv(config=EnvConfig(observation="extended", episode_s=60.0))
    obs, _ = env.reset(seed=seed)
    for _ in range(k):
        obs, _, terminated, _, _ = env.step(policy(obs))
        if terminated:
            return None
    p, pd = env.physics, env.pd
    q, qd = p.joint_positions_view, p.joint_velocities_view
    for _ in range(STALE_STEPS):
        pd.compute(env._targets, q, qd, out=p.ctrl_view)
        p.step()
    latched, home = q.copy(), p.home_joint_positions_rad
    limit_s = STILL.restart_stand_s if hold_s is None else hold_s
    i = quiet = 0
    while i * robot.physics_dt_s < limit_s - 1e-9:
        pd.compute(hold_targets(latched, home, i * robot.physics_dt_s, SETTLE_S), q, qd, out=p.ctrl_view)
        p.step()
        i += 1
        if fallen(p):
            return None
        quiet = quiet + 1 if still(p) else 0
        if hold_s is None and quiet * robot.physics_dt_s >= STILL.restart_still_s - 1e-9:
            break
    env.actions.reset()
    env._targets, env._prev_targets = home.copy(), home.copy()
    obs = env._observation()
    for _ in range(150):
        obs, _, terminated, _, _ = env.step(policy(obs))
        if terminated:
            return 1, i * robot.physics_dt_s
    return 0, i * robot.physics_dt_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=12, help="seeds 21 .. 21+N-1, four stop moments each")
    args = parser.parse_args()
    policy = ckpt.load_policy(ckpt.default_policy_path())
    for hold_s in (0.5, 1.0, 2.0, 3.0, None):
        results = [trial(policy, s, k, hold_s) for s in range(21, 21 + args.seeds) for k in (45, 52, 60, 67)]
        results = [r for r in results if r is not None]
        fell = sum(r[0] for r in results)
        if hold_s is None:
            stood = np.array([r[1] for r in results])
            print(f"standing until still for {STILL.restart_still_s} s (at most {STILL.restart_stand_s} s): fell {fell} "
                  f"of {len(results)}; stood median {np.median(stood):.2f} s, max {stood.max():.2f} s", flush=True)
        else:
            print(f"standing {hold_s} s before the restart: fell {fell} of {len(results)}", flush=True)


if __name__ == "__main__":
    main()
