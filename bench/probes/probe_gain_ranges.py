"""Where the shipped policy walks with one PD parameter changed: 3 episodes of 10 s each (seeds 100-102) per setting.

The executor's accepted gain ranges (RobotSpec kp_range_nm_per_rad, kd_range_nms_per_rad and torque_range_nm of dog_common.robots.bionic_dog, read by joint_executor.node_config.gain_ranges) come from this run.
Run: .venv/bin/python bench/probes/probe_gain_ranges.py
"""

import dataclasses

from dog_learning import checkpoint as ckpt
from dog_learning.env import BionicDogEnv, EnvConfig
from joint_executor.pd import PDGains

SETTINGS = ([(kp, 8.0, 80.0) for kp in (50, 100, 150, 200, 250, 400, 600, 700, 800, 1000, 1500)]
            + [(300.0, kd, 80.0) for kd in (0.0, 1.0, 2.0, 4.0, 10.0, 12.0, 16.0, 24.0, 32.0, 48.0)]
            + [(300.0, 8.0, tl) for tl in (40.0, 60.0)]
            + [(200.0, 2.0, 80.0), (600.0, 12.0, 80.0), (200.0, 12.0, 80.0), (600.0, 2.0, 80.0)])


def main() -> None:
    policy = ckpt.load_policy(ckpt.default_policy_path())
    for kp, kd, limit in SETTINGS:
        falls, xs = 0, []
        for seed in (100, 101, 102):
            config = dataclasses.replace(EnvConfig(observation="extended"), pd=PDGains(float(kp), float(kd), float(limit)))
            env = BionicDogEnv(config=config)
            obs, _ = env.reset(seed=seed)
            done = False
            while not done:
                obs, _, terminated, truncated, _ = env.step(policy(obs))
                done = terminated or truncated
            falls += int(terminated)
            xs.append(round(float(env.physics.torso_position_m[0]), 2))
        print(f"kp {kp:6.1f}  kd {kd:5.1f}  torque limit {limit:4.1f}: falls {falls} of 3, x {xs}", flush=True)


if __name__ == "__main__":
    main()
