"""The realtime loop's delays, in-process: how often does the shipped policy fall when the PD law runs a step behind?

Each physics step's effort is computed from the previous step's state with probability P_OLD (what
`max_effort_age_steps` 1 allows when the executor lags), and each decision's targets reach the PD law L ~ U{0..LMAX}
physics steps late. Episodes of 10 s from seeds of eval_seed(300, i). Run:
.venv/bin/python bench/probes/probe_effort_age.py [POLICY] [EPISODES] [P_OLD,LMAX ...]
(e.g. shipped 20 1,0 0.25,0 0.5,0 0,3)
"""
import sys
import numpy as np
from dog_learning import checkpoint as ckpt
from dog_learning.env import BionicDogEnv
from dog_learning.evaluate import eval_seed
args = sys.argv[1:] or ["shipped", "20", "1,0", "0.25,0", "0.5,0", "0,3"]
policy = ckpt.load_policy(ckpt.named_policy_path(args[0]))
env = BionicDogEnv(ckpt.env_config_for(policy.contract, episode_s=10.0))
n = int(args[1])
for arg in args[2:]:
    p_old, lmax = float(arg.split(",")[0]), int(arg.split(",")[1])
    rng = np.random.default_rng(7)
    falls = []
    for i in range(n):
        obs, _ = env.reset(seed=eval_seed(300, i))
        ph, pd = env.physics, env.pd
        q, qd = ph.joint_positions_view, ph.joint_velocities_view
        q_prev, qd_prev = q.copy(), qd.copy()
        active = env._targets.copy()
        fell = False
        for d in range(200):
            new = pd.validate_targets(env.actions.targets(policy(obs)))
            env._prev_targets, env._targets = env._targets, new
            lat = int(rng.integers(0, lmax + 1))
            for s in range(25):
                if s == lat:
                    active = new
                if rng.random() < p_old:
                    pd.compute(active, q_prev, qd_prev, out=ph.ctrl_view)
                else:
                    pd.compute(active, q, qd, out=ph.ctrl_view)
                q_prev, qd_prev = q.copy(), qd.copy()
                ph.step()
            roll, pitch, _ = ph.rpy_rad
            if ph.torso_height_above_ground_m < env.config.fall_height_m or max(abs(roll), abs(pitch)) > env.config.fall_angle_rad:
                fell = True
                break
            obs = env._observation()
        if fell:
            falls.append((i, d))
    print(f"p_old {p_old} lmax {lmax}: {len(falls)}/{n} falls {falls}", flush=True)
