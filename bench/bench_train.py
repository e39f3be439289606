"""Training speed: 400-episode `tuned` dog-train runs with 1 and N environments (N = CPU cores; and 1 stepped in
the learner's process, as before the worker processes), each beside Stable-Baselines3's DQN on the same env, network,
hyperparameters and number of environment steps (its own SubprocVecEnv at N); one torch thread each. Writes
bench/results/train.{json,md}. It also times the environment alone (BionicDogEnv stepped the same number of
decisions with random actions, no learner; those fall more often, so it holds more resets than training): a 1-env
trainer steps its environment at least that long, so SB3's 1-env wall over it is about the most any 1-env trainer can
gain on SB3 with this environment. Likewise the in-process run does on one core all the work a decision takes, so
N environments can at most be min(N, cores) times its decisions/s: that over 1 env's is the most N can gain on 1.

    .venv/bin/python bench/bench_train.py [--install-sb3] [--episodes 400] [--num-envs 1 2] [--render]

--install-sb3 runs `pip install stable-baselines3==2.9.2 torch==2.13.0` into the venv first (torch stays pinned).
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
SB3_PIN = ["stable-baselines3==2.9.2", "torch==2.13.0"]


class LoadMeter:
    """CPU time the rest of the machine used while a run went on (Linux /proc/stat), in cores."""

    def __enter__(self) -> "LoadMeter":
        self.busy0, self.own0, self.t0 = _busy_s(), _own_cpu_s(), time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        wall = time.perf_counter() - self.t0
        busy = _busy_s()
        self.other_cores = None if busy is None else max(0.0, (busy - self.busy0) - (_own_cpu_s() - self.own0)) / wall


def _busy_s() -> float | None:
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except OSError:
        return None
    idle = fields[3] + fields[4]  # idle + iowait
    return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def _own_cpu_s() -> float:
    """CPU time of this process and of its children that have been waited for (the env workers)."""
    return sum(resource.getrusage(who).ru_utime + resource.getrusage(who).ru_stime
               for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))


def ours(episodes: int, num_envs: int, env_workers: bool = True) -> dict:
    import torch

    from dog_learning.agent import preset
    from dog_learning.train import TrainConfig, train

    torch.set_num_threads(1)
    dqn = preset("tuned", episodes=episodes)
    with tempfile.TemporaryDirectory() as tmp, LoadMeter() as load:
        t0 = time.perf_counter()
        config = TrainConfig(out=tmp, progress=False, tensorboard=False, checkpoint_every=10**9, num_envs=num_envs,
                             env_workers=env_workers)
        result = train(config, dqn, log=lambda *a: None)
        wall = time.perf_counter() - t0
    return {"num_envs": num_envs, "env_workers": env_workers, "episodes": episodes, "wall_s": wall, "decisions": result.decisions,
            "updates": result.updates, "decisions_per_s": result.decisions / wall, "updates_per_s": result.updates / wall,
            "other_load_cores": load.other_cores, "dqn": dataclasses.asdict(dqn)}


def sb3_schedule(train_freq: int, num_envs: int) -> tuple[int, int]:
    """SB3 (train_freq in vector steps, gradient_steps) that keep one update per `train_freq` transitions."""
    if train_freq % num_envs == 0:
        return train_freq // num_envs, 1
    if num_envs % train_freq == 0:
        return 1, num_envs // train_freq
    raise ValueError(f"train_freq {train_freq} and {num_envs} environments: no whole SB3 schedule")


def env_alone(decisions: int) -> dict:
    """Wall time of BionicDogEnv (the extended observation, as in both trainers) stepped `decisions` times at random."""
    import numpy as np
    import torch

    from dog_learning.env import BionicDogEnv, EnvConfig
    from dog_learning.train import episode_seed

    torch.set_flush_denormal(True)
    env = BionicDogEnv(EnvConfig(observation="extended"))
    rng = np.random.default_rng(0)
    done, episodes = decisions, 0
    with LoadMeter() as load:
        t0 = time.perf_counter()
        while done > 0:
            env.reset(seed=episode_seed(0, episodes))
            episodes += 1
            while done > 0:
                done -= 1
                _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
                if terminated or truncated:
                    break
        wall = time.perf_counter() - t0
    env.close()
    return {"wall_s": wall, "decisions": decisions, "episodes": episodes, "decisions_per_s": decisions / wall,
            "other_load_cores": load.other_cores}


def sb3(decisions: int, episodes: int, num_envs: int) -> dict:
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from dog_learning.agent import preset
    from dog_learning.env import BionicDogEnv, EnvConfig

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)  # as in dog-train: the same CPU float mode for both
    c = preset("tuned", episodes=episodes)
    env_config = EnvConfig(observation=c.observation)
    if num_envs == 1:
        env = BionicDogEnv(env_config)
    else:
        # fork, as our trainer's workers: their CPU time then counts as this process's children's
        env = make_vec_env(BionicDogEnv, n_envs=num_envs, seed=0, env_kwargs={"config": env_config}, vec_env_cls=SubprocVecEnv,
                           vec_env_kwargs={"start_method": "fork"})
    steps_per_episode = decisions / episodes
    train_freq, gradient_steps = sb3_schedule(c.train_freq, num_envs)
    kwargs = dict(
        learning_rate=c.learning_rate, buffer_size=c.buffer_size, learning_starts=c.learning_starts, batch_size=c.batch_size,
        gamma=c.gamma, train_freq=(train_freq, "step"), gradient_steps=gradient_steps,
        target_update_interval=max(1, int(round(c.target_update_episodes * steps_per_episode))),
        exploration_fraction=c.exploration_fraction, exploration_initial_eps=c.epsilon_start,
        exploration_final_eps=c.epsilon_end, max_grad_norm=c.max_grad_norm if c.max_grad_norm > 0 else 1e9,
        policy_kwargs=dict(net_arch=list(c.hidden_sizes)), device="cpu", seed=0, verbose=0,
    )
    if c.n_step > 1 and "n_steps" in inspect.signature(DQN.__init__).parameters:
        kwargs["n_steps"] = c.n_step
    model = DQN("MlpPolicy", env, **kwargs)
    with LoadMeter() as load:
        t0 = time.perf_counter()
        model.learn(total_timesteps=decisions)
        wall = time.perf_counter() - t0
        env.close()  # its workers' CPU time counts as this run's
    import stable_baselines3

    return {"num_envs": num_envs, "version": stable_baselines3.__version__, "wall_s": wall, "decisions": int(model.num_timesteps),
            "updates": int(model._n_updates), "decisions_per_s": model.num_timesteps / wall,
            "updates_per_s": model._n_updates / wall, "other_load_cores": load.other_cores,
            "differences": "SB3 DQN has no Double DQN" + ("" if "n_steps" in kwargs or c.n_step == 1 else " and no n-step returns")
            + "; its target copy is every N steps (N = target_update_episodes × mean episode length of our run)",
            "kwargs": {k: v for k, v in kwargs.items() if k != "policy_kwargs"}}


def _cell(run: dict, what: str) -> str:
    return f"{run['wall_s']:.1f} s ({run['decisions']} {what}, {run['decisions_per_s']:.0f}/s)"


def markdown(result: dict) -> str:
    """The table of train.md."""
    ns, ours_, sb3_, serial = result["num_envs"], result["ours"], result["sb3"], result["ours_in_process"]
    lines = ["| | " + " | ".join(f"{n} env{'s' if n > 1 else ''}" for n in ns) + " |", "|---" * (len(ns) + 1) + "|",
             f"| dog-train tuned, {result['episodes']} episodes | " + " | ".join(_cell(ours_[str(n)], "decisions") for n in ns) + " |"]
    if serial:
        lines.append("| same, environment in the learner's process (`--no-env-workers`) | " + _cell(serial, "decisions")
                     + " |" + " — |" * (len(ns) - 1))
    alone = result.get("env_alone")
    if alone:
        lines.append("| the environment alone, random actions, no learner | " + _cell(alone, "decisions")
                     + " |" + " — |" * (len(ns) - 1))
    if sb3_:
        lines.append(f"| Stable-Baselines3 {next(iter(sb3_.values()))['version']} DQN, same steps | "
                     + " | ".join(_cell(sb3_[str(n)], "steps") for n in ns) + " |")
        lines.append("| ours vs SB3, wall-clock | " + " | ".join(
            f"**{result['ratios'][f'vs_sb3_{n}']:.2f}×**" for n in ns) + " |")
        if "sb3_1_vs_env_alone" in result["ratios"]:
            lines.append("| most a 1-env trainer can gain on SB3 here (SB3's wall / the environment alone) | "
                         f"{result['ratios']['sb3_1_vs_env_alone']:.2f}× |" + " — |" * (len(ns) - 1))
    if "1" in ours_:
        lines.append("| ours vs 1 env, decisions/s | " + " | ".join(
            "—" if n == 1 else f"**{result['ratios'][f'envs_{n}_vs_1']:.2f}×**"
            + (f" ({result['ratios'][f'envs_{n}_vs_in_process']:.2f}× vs `--no-env-workers`)" if serial else "")
            for n in ns) + " |")
        if any(f"envs_{n}_ceiling" in result["ratios"] for n in ns):
            lines.append("| most N envs can gain on 1 here (min(N, cores) × the decisions/s in one process / 1 env's) | "
                         + " | ".join("—" if n == 1 else f"{result['ratios'].get(f'envs_{n}_ceiling', math.nan):.2f}×" for n in ns)
                         + " |")
    loads = [r["other_load_cores"] for r in (*ours_.values(), *sb3_.values(), *([serial] if serial else []),
                                             *([alone] if alone else []))
             if r.get("other_load_cores") is not None]
    note = f"\nOne run of `bench/bench_train.py` on {result['machine']}"
    if loads:
        note += f"; other processes used {min(loads):.2f}–{max(loads):.2f} cores on average during its parts"
    return "\n".join(lines) + "\n" + note + ".\n"


def ratios(result: dict) -> dict[str, float]:
    """The ratios between the runs of `result` (SB3's against ours are added as each SB3 run ends)."""
    out, one, serial = {}, result["ours"].get("1"), result["ours_in_process"]
    cores = int(result.get("cores") or os.cpu_count() or 1)
    for n in result["num_envs"]:
        if one is not None and n != 1:
            rate = result["ours"][str(n)]["decisions_per_s"]
            out[f"envs_{n}_vs_1"] = rate / one["decisions_per_s"]
            if serial:
                out[f"envs_{n}_vs_in_process"] = rate / serial["decisions_per_s"]
                # The in-process run does all the work one decision takes on one core; N environments can at most
                # spread that work over min(N, cores) cores.
                out[f"envs_{n}_ceiling"] = min(n, cores) * serial["decisions_per_s"] / one["decisions_per_s"]
    if result.get("env_alone") and "1" in result["sb3"]:
        out["sb3_1_vs_env_alone"] = result["sb3"]["1"]["wall_s"] / result["env_alone"]["wall_s"]
    if serial and "1" in result["sb3"]:
        out["in_process_vs_sb3_1"] = result["sb3"]["1"]["wall_s"] / serial["wall_s"]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=400, help="training episodes (default 400)")
    parser.add_argument("--num-envs", type=int, nargs="+", default=sorted({1, os.cpu_count() or 1}),
                        help="environment counts to time (default: 1 and the number of CPU cores)")
    parser.add_argument("--install-sb3", action="store_true", help="pip install the pinned SB3 into this venv first")
    parser.add_argument("--skip-sb3", action="store_true", help="time only our trainer")
    parser.add_argument("--render", action="store_true", help="time nothing: recompute the ratios and train.md from train.json")
    args = parser.parse_args()
    if args.render:
        result = json.loads((RESULTS / "train.json").read_text())
        result["ratios"].update(ratios(result))
        (RESULTS / "train.json").write_text(json.dumps(result, indent=1) + "\n")
        (RESULTS / "train.md").write_text(markdown(result))
        print(markdown(result))
        return 0
    if args.install_sb3:
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", *SB3_PIN], check=True)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    result = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}", "cores": os.cpu_count(),
              "episodes": args.episodes, "num_envs": args.num_envs, "ours": {}, "ours_in_process": None, "sb3": {},
              "ratios": {}}

    def report(name: str, run: dict) -> None:
        print(f"{name}: {run['wall_s']:.1f} s, {run['decisions']} steps, {run['decisions_per_s']:.0f}/s, "
              f"{run['updates_per_s']:.0f} updates/s; other processes {run['other_load_cores'] or 0:.2f} cores", flush=True)

    have_sb3 = not args.skip_sb3
    for n in args.num_envs:
        if n == 1:
            result["ours_in_process"] = serial = ours(args.episodes, 1, env_workers=False)
            report("dog-train, 1 env in the learner's process", serial)
        result["ours"][str(n)] = run = ours(args.episodes, n)
        report(f"dog-train, {n} env(s)", run)
        if n == 1:
            result["env_alone"] = alone = env_alone(run["decisions"])
            print(f"the environment alone: {alone['wall_s']:.1f} s, {alone['decisions_per_s']:.0f} decisions/s", flush=True)
        if have_sb3:
            try:
                result["sb3"][str(n)] = sb = sb3(run["decisions"], args.episodes, n)
            except ImportError:
                have_sb3 = False
                print("stable-baselines3 is not installed: rerun with --install-sb3 for the comparison")
                continue
            result["ratios"][f"vs_sb3_{n}"] = sb["wall_s"] / run["wall_s"]
            report(f"SB3 {sb['version']} DQN, {n} env(s)", sb)
    if not have_sb3:
        result["sb3"] = {}
    result["ratios"].update(ratios(result))
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "train.json").write_text(json.dumps(result, indent=1) + "\n")
    table = markdown(result)
    (RESULTS / "train.md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
