"""Training speed: a 400-episode `tuned` dog-train run, then Stable-Baselines3's DQN on the same env, network,
hyperparameters and number of environment steps; one torch thread each. Writes bench/results/train.{json,md}.

    .venv/bin/python bench/bench_train.py [--install-sb3] [--episodes 400]

--install-sb3 runs `pip install stable-baselines3==2.9.2 torch==2.13.0` into the venv first (torch stays pinned).
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
SB3_PIN = ["stable-baselines3==2.9.2", "torch==2.13.0"]


def ours(episodes: int) -> dict:
    import torch

    from dqn_decision.agent import preset
    from dqn_decision.train import TrainConfig, train

    torch.set_num_threads(1)
    dqn = preset("tuned", episodes=episodes)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = train(TrainConfig(out=tmp, progress=False, tensorboard=False, checkpoint_every=10**9), dqn, log=lambda *a: None)
        wall = time.perf_counter() - t0
    return {"episodes": episodes, "wall_s": wall, "decisions": result.decisions, "updates": result.updates,
            "decisions_per_s": result.decisions / wall, "updates_per_s": result.updates / wall,
            "dqn": dataclasses.asdict(dqn)}


def sb3(decisions: int, episodes: int) -> dict:
    import torch
    from stable_baselines3 import DQN

    from dqn_decision.agent import preset
    from dqn_decision.env import BionicDogEnv, EnvConfig

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)  # as in dog-train: the same CPU float mode for both
    c = preset("tuned", episodes=episodes)
    env = BionicDogEnv(EnvConfig(observation=c.observation))
    steps_per_episode = decisions / episodes
    kwargs = dict(
        learning_rate=c.learning_rate, buffer_size=c.buffer_size, learning_starts=c.learning_starts, batch_size=c.batch_size,
        gamma=c.gamma, train_freq=(c.train_freq, "step"), gradient_steps=1,
        target_update_interval=max(1, int(round(c.target_update_episodes * steps_per_episode))),
        exploration_fraction=c.exploration_fraction, exploration_initial_eps=c.epsilon_start,
        exploration_final_eps=c.epsilon_end, max_grad_norm=c.max_grad_norm if c.max_grad_norm > 0 else 1e9,
        policy_kwargs=dict(net_arch=list(c.hidden_sizes)), device="cpu", seed=0, verbose=0,
    )
    if c.n_step > 1 and "n_steps" in inspect.signature(DQN.__init__).parameters:
        kwargs["n_steps"] = c.n_step
    model = DQN("MlpPolicy", env, **kwargs)
    t0 = time.perf_counter()
    model.learn(total_timesteps=decisions)
    wall = time.perf_counter() - t0
    import stable_baselines3

    return {"version": stable_baselines3.__version__, "wall_s": wall, "decisions": decisions,
            "updates": int(model._n_updates), "decisions_per_s": decisions / wall, "updates_per_s": model._n_updates / wall,
            "differences": "SB3 DQN has no Double DQN" + ("" if "n_steps" in kwargs or c.n_step == 1 else " and no n-step returns")
            + "; its target copy is every N steps (N = target_update_episodes × mean episode length of our run)",
            "kwargs": {k: v for k, v in kwargs.items() if k != "policy_kwargs"}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=400, help="training episodes (default 400)")
    parser.add_argument("--install-sb3", action="store_true", help="pip install the pinned SB3 into this venv first")
    parser.add_argument("--skip-sb3", action="store_true", help="time only our trainer")
    args = parser.parse_args()
    if args.install_sb3:
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", *SB3_PIN], check=True)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    result = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}",
              "ours": ours(args.episodes)}
    print(f"dog-train tuned, {args.episodes} episodes: {result['ours']['wall_s']:.1f} s, "
          f"{result['ours']['decisions_per_s']:.0f} decisions/s, {result['ours']['updates_per_s']:.0f} updates/s", flush=True)
    if not args.skip_sb3:
        try:
            result["sb3"] = sb3(result["ours"]["decisions"], args.episodes)
        except ImportError:
            result["sb3"] = None
            print("stable-baselines3 is not installed: rerun with --install-sb3 for the comparison")
    if result.get("sb3"):
        result["speedup_vs_sb3"] = result["sb3"]["wall_s"] / result["ours"]["wall_s"]
        print(f"SB3 {result['sb3']['version']} DQN, same {result['ours']['decisions']} steps: {result['sb3']['wall_s']:.1f} s, "
              f"{result['sb3']['decisions_per_s']:.0f} decisions/s -> ours is {result['speedup_vs_sb3']:.2f}x faster")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "train.json").write_text(json.dumps(result, indent=1) + "\n")
    o = result["ours"]
    line = (f"| {args.episodes}-episode tuned training | {o['wall_s']:.1f} s | {o['decisions_per_s']:.0f} decisions/s | "
            f"{o['updates_per_s']:.0f} updates/s |")
    if result.get("sb3"):
        line += f" SB3 DQN {result['sb3']['wall_s']:.1f} s ({result['speedup_vs_sb3']:.2f}x) |"
    (RESULTS / "train.md").write_text(line + "\n")
    print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
