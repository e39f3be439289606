"""Restarting the gait after a hold, in the Gymnasium env: how long must the dog stand before it walks again?

The shipped policy walks for k decisions (45, 52, 60, 67; seeds 21-32), the policy stops; the targets of the last
decision stay for 50 physics steps (the executor's hold_after_s), then the measured pose is latched and settled to the
stance (joint_executor.hold) for `hold_s`; then the gait restarts from the stance and the policy walks 150 decisions.
The decision node's restart_stand_s comes from this run. Run: .venv/bin/python bench/probes/probe_restart_after_hold.py
"""

from dqn_decision import checkpoint as ckpt
from dqn_decision.env import BionicDogEnv, EnvConfig
from joint_executor.hold import hold_targets
from sim_bridge import robot

STALE_STEPS = 50
SETTLE_S = 0.2


def fallen(p) -> bool:
    roll, pitch, _ = p.rpy_rad
    return p.torso_height_m < 0.4 or abs(roll) > 0.7 or abs(pitch) > 0.7


def trial(policy, seed: int, k: int, hold_s: float):
    """1 (fell after the restart), 0 (walked on), or None (fell before or during the hold: not counted)."""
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
    for i in range(round(hold_s / robot.PHYSICS_DT_S)):
        pd.compute(hold_targets(latched, home, i * robot.PHYSICS_DT_S, SETTLE_S), q, qd, out=p.ctrl_view)
        p.step()
        if fallen(p):
            return None
    env.actions.reset()
    env._targets, env._prev_targets = home.copy(), home.copy()
    obs = env._observation()
    for _ in range(150):
        obs, _, terminated, _, _ = env.step(policy(obs))
        if terminated:
            return 1
    return 0


def main() -> None:
    policy = ckpt.load_policy(ckpt.default_policy_path())
    for hold_s in (0.5, 1.0, 2.0, 3.0):
        results = [trial(policy, s, k, hold_s) for s in range(21, 33) for k in (45, 52, 60, 67)]
        results = [r for r in results if r is not None]
        print(f"standing {hold_s} s before the restart: fell {sum(results)} of {len(results)}", flush=True)


if __name__ == "__main__":
    main()
