"""Digests of fixed-seed environment trajectories, for checking that a faster step computes the same bits.

    DOG_FAST_STEP=0 .venv/bin/python tests/env_digest.py --write    # record tests/data/env_trajectories.json (numpy path)
"""

from __future__ import annotations

import argparse
import hashlib
import json
import struct
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data" / "env_trajectories.json"

CASES = {
    "flat": {},
    "bumps": {"terrain": "bumps", "terrain_difficulty": 1.0},
    "steps_command": {"terrain": "steps", "task": "command", "action_set": "steering", "observation": "command"},
    "randomized_pushed": {"randomize": ("all",), "push_force_n": 60.0},
    "paper": {"observation": "paper", "action_set": "paper"},
    "go1_bumps": {"robot": "go1", "terrain": "bumps", "terrain_difficulty": 0.5},
    "go2": {"robot": "go2"},
}
"""Environment settings per case (EnvConfig.for_robot's robot, then EnvConfig fields); each steps DECISIONS random
actions from fixed seeds. The bionic_dog cases were recorded before the env had its C step; Go1's and Go2's on the
numpy path."""

DECISIONS = 120


def trajectory_digest(env, decisions: int = DECISIONS, seed: int = 11) -> str:
    """sha256 over every observation, reward, end flag and numeric info value of `decisions` random-action steps."""
    h = hashlib.sha256()
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    h.update(np.asarray(obs).tobytes())
    episode = 0
    for _ in range(decisions):
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
        h.update(np.asarray(obs).tobytes())
        h.update(struct.pack("<d??", reward, terminated, truncated))
        for key in sorted(info):
            value = info[key]
            if isinstance(value, (bool, int, float, np.floating, np.integer)):
                h.update(key.encode() + struct.pack("<d", float(value)))
        if terminated or truncated:
            episode += 1
            obs, _ = env.reset(seed=seed + 1000 * episode)
            h.update(np.asarray(obs).tobytes())
    return h.hexdigest()


def case_env(name: str):
    from dog_learning.env import BionicDogEnv, EnvConfig

    settings = dict(CASES[name])
    return BionicDogEnv(EnvConfig.for_robot(settings.pop("robot", "bionic_dog"), episode_s=2.0, **settings))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"write {DATA.relative_to(Path.cwd()) if DATA.is_relative_to(Path.cwd()) else DATA}")
    args = parser.parse_args(argv)
    digests = {name: trajectory_digest(case_env(name)) for name in CASES}
    print(json.dumps(digests, indent=2))
    if args.write:
        DATA.write_text(json.dumps(digests, indent=2) + "\n")


if __name__ == "__main__":
    main()
