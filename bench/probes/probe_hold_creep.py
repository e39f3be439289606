"""How far does a held dog creep? The shipped policy walks 30-119 decisions (seeds 100-159), then the executor's hold
(joint_executor.hold: the measured pose latched, settled to the stance over 0.2 s) takes over; the torso's x
change between 1 and 2 s into the hold. Run: .venv/bin/python bench/probes/probe_hold_creep.py
"""
import numpy as np
from dog_learning import checkpoint as ckpt
from dog_learning.env import BionicDogEnv, EnvConfig
from joint_executor.hold import hold_targets
from dog_common.robots import BIONIC_DOG as robot

policy = ckpt.load_policy(ckpt.named_policy_path("shipped"))
env = BionicDogEnv(config=EnvConfig(observation="extended", episode_s=60.0))
rng = np.random.default_rng(0)
out = []
for trial in range(60):
    obs, _ = env.reset(seed=100 + trial)
    k = int(rng.integers(30, 120))
    ok = True
    for _ in range(k):
        obs, _, term, _, _ = env.step(policy(obs))
        if term:
            ok = False
            break
    if not ok:
        continue
    p, pd = env.physics, env.pd
    q, qd = p.joint_positions_view, p.joint_velocities_view
    latched, home = q.copy(), p.home_joint_positions_rad
    xs = []
    for i in range(int(2.5 / robot.physics_dt_s)):
        pd.compute(hold_targets(latched, home, i * robot.physics_dt_s, 0.2), q, qd, out=p.ctrl_view)
        p.step()
        xs.append(float(p.data.qpos[0]))
    x1, x2, x25 = xs[int(1.0/robot.physics_dt_s)], xs[int(2.0/robot.physics_dt_s)-1], xs[-1]
    out.append((k, x2 - x1, x25 - x2, float(p.data.qpos[2])))
d = np.array([o[1] for o in out])
print("trials", len(out), "|dx 1..2 s| max %.3f p95 %.3f; over 0.05: %d" % (np.abs(d).max(), np.percentile(np.abs(d), 95), (np.abs(d) > 0.05).sum()))
for o in sorted(out, key=lambda o: -abs(o[1]))[:5]:
    print(o)
