"""`dog-train`: train the DQN on the Bionic Dog env, with metrics, checkpoints and exact resume after a kill."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from . import checkpoint as ckpt
from .agent import DEFAULT_PRESET, PRESETS, DQNAgent, DQNConfig, preset
from .env import TASKS, BionicDogEnv, EnvConfig
from .flags import add_dataclass_flags, format_config, overrides_from_args

METRIC_FIELDS = ("episode", "return", "r_forward", "r_roll", "r_pitch", "r_step", "mean_loss", "epsilon", "steps",
                 "fell", "distance_m")
"""Columns of metrics.csv: the reward terms are per-episode sums of the unweighted terms."""


@dataclass(frozen=True)
class TrainConfig:
    """Run settings of dog-train (the DQN hyperparameters come from the preset)."""

    preset: str = DEFAULT_PRESET
    """Hyperparameter preset: paper (the paper's table) or tuned (what learns on this robot)."""
    task: str = "forward"
    """forward (walk ahead, the paper's reward) or command (follow random velocity commands: steering actions, command observation, tracking reward)."""
    seed: int = 0
    """Seed of the network initialisation, exploration, replay sampling and episode resets."""
    out: str = "runs/dqn"
    """Run folder for metrics, checkpoints and the final policy."""
    action_set: str = EnvConfig.action_set
    """Discrete action set: phase_stride or paper (12 poses)."""
    episode_s: float = EnvConfig.episode_s
    """Length of one training episode (s)."""
    checkpoint_every: int = 50
    """Save a training checkpoint and a policy snapshot every this many episodes (and at the end)."""
    keep_checkpoints: int = 2
    """Training checkpoints (with the replay buffer) kept; policy snapshots are all kept."""
    resume: bool = False
    """Continue from the newest valid checkpoint in the run folder."""
    stop_after_episodes: int = 0
    """Stop after this many episodes of this invocation, as if killed (0 = run to the end)."""
    device: str = "cpu"
    """Torch device: cpu, cuda, or auto (CUDA when present)."""
    torch_threads: int = 1
    """Torch intra-op threads (one is fastest end to end for this small network)."""
    flush_denormal: bool = True
    """Flush denormal floats to zero on the CPU (Adam's moments of idle weights otherwise slow each update several-fold)."""
    progress: bool = True
    """Show a progress bar on stderr."""
    tensorboard: bool = True
    """Log to <out>/tb when the tensorboard package is installed."""


def episode_seed(seed: int, episode: int) -> int:
    """Reset seed of training episode `episode` of a run seeded `seed`."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


# --------------------------------------------------------------------- metrics file
def read_metrics(path) -> dict[str, np.ndarray]:
    """metrics.csv as columns; a last line cut short by a kill is ignored."""
    text = Path(path).read_text()
    lines = text.split("\n")
    if lines and lines[-1] != "":
        lines = lines[:-1]  # no newline at the end: the last row may be incomplete
    rows = []
    for row in csv.reader(lines[1:]):
        if len(row) != len(METRIC_FIELDS):
            continue
        try:
            rows.append([float(v) for v in row])
        except ValueError:
            continue
    data = np.array(rows, dtype=np.float64).reshape(-1, len(METRIC_FIELDS))
    return {name: data[:, i] for i, name in enumerate(METRIC_FIELDS)}


def _format_row(row: dict) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([repr(row[k]) if isinstance(row[k], float) else row[k] for k in METRIC_FIELDS])
    return buf.getvalue()


class MetricsWriter:
    """Appends one flushed line per episode to metrics.csv; on resume, keeps only the rows before `start`."""

    def __init__(self, path: Path, start_episode: int) -> None:
        kept = ""
        if start_episode > 0 and path.exists():
            data = read_metrics(path)
            keep = data["episode"] < start_episode
            kept = "".join(_format_row({k: _typed(k, data[k][i]) for k in METRIC_FIELDS}) for i in np.flatnonzero(keep))
        ckpt.write_atomic(path, (",".join(METRIC_FIELDS) + "\n" + kept).encode())
        self.file = open(path, "a", buffering=1)

    def write(self, row: dict) -> None:
        self.file.write(_format_row(row))
        self.file.flush()

    def close(self) -> None:
        self.file.close()


def _typed(name: str, value: float):
    return int(value) if name in ("episode", "steps", "fell") else float(value)


class Progress:
    """One-line progress bar on stderr (a plain line every 10 episodes when stderr is not a terminal)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled = total, enabled
        self.tty = sys.stderr.isatty()
        self.start = time.perf_counter()

    def update(self, row: dict, falls: int) -> None:
        if not self.enabled:
            return
        done = row["episode"] + 1
        if not self.tty and done % 10 and done != self.total:
            return
        width = 24
        filled = int(width * done / self.total)
        loss = row["mean_loss"]
        text = (f"[{'#' * filled}{'.' * (width - filled)}] ep {done}/{self.total} | return {row['return']:7.2f} | "
                f"loss {loss:.4f} | eps {row['epsilon']:.2f} | dist {row['distance_m']:5.2f} m | falls {falls} | "
                f"{time.perf_counter() - self.start:5.0f} s")
        sys.stderr.write(("\r" + text) if self.tty else (text + "\n"))
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")


def _tensorboard(folder: Path, enabled: bool):
    if not enabled:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except Exception:  # tensorboard not installed
        return None
    return SummaryWriter(str(folder))


# --------------------------------------------------------------------- training
@dataclass
class TrainResult:
    """What a finished (or stopped) training run left behind."""

    out: Path
    agent: DQNAgent
    episodes_done: int
    wall_s: float
    decisions: int
    updates: int
    finished: bool


def env_config_for_training(config: TrainConfig, dqn: DQNConfig) -> EnvConfig:
    if config.task == "command":
        return EnvConfig(task="command", action_set="steering", observation="command", episode_s=config.episode_s)
    return EnvConfig(action_set=config.action_set, observation=dqn.observation, episode_s=config.episode_s)


TERM_COLUMNS = {"forward": {t: t for t in ("r_forward", "r_roll", "r_pitch", "r_step")},
                "command": {"r_forward": "r_track_forward", "r_roll": "r_roll", "r_pitch": "r_pitch", "r_step": "r_step"}}
"""metrics.csv column → info term; in the command task the r_forward column sums the forward-tracking term."""


def train(config: TrainConfig, dqn: DQNConfig | None = None, log=print) -> TrainResult:
    """Train (or resume) a run as set out by `config` and the hyperparameters `dqn` (default: the preset)."""
    dqn = dqn or preset(config.preset)
    torch.set_num_threads(config.torch_threads)
    torch.set_flush_denormal(config.flush_denormal)
    out = Path(config.out)
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    (out / "policies").mkdir(exist_ok=True)
    env_config = env_config_for_training(config, dqn)
    contract = ckpt.policy_contract(env_config, config.preset)
    env = BionicDogEnv(env_config)
    agent = DQNAgent(env.observation_space.shape[0], env.action_space.n, dqn, seed=config.seed, device=config.device)

    start = 0
    if config.resume:
        path = ckpt.latest_valid_checkpoint(out / "checkpoints")
        if path is not None:
            agent.load(path, contract)
            start = agent.episodes
            log(f"resumed from {path} at episode {start}")
        else:
            log("no valid checkpoint to resume from; starting afresh")
    log(f"preset {config.preset!r}:\n{format_config(dqn)}")
    log(f"run:\n{format_config(config)}\ndevice {agent.device}, torch threads {torch.get_num_threads()}")
    run_info = {"train": dataclasses.asdict(config), "dqn": dataclasses.asdict(dqn), "contract": contract.to_json()}
    ckpt.write_atomic(out / "config.json", (json.dumps(run_info, indent=1) + "\n").encode())

    metrics = MetricsWriter(out / "metrics.csv", start)
    tb = _tensorboard(out / "tb", config.tensorboard)
    progress = Progress(dqn.episodes, config.progress)
    falls = int(read_metrics(out / "metrics.csv")["fell"].sum()) if start else 0
    t0, steps0, updates0 = time.perf_counter(), agent.steps, agent.updates
    columns = TERM_COLUMNS[env_config.task]
    for episode in range(start, dqn.episodes):
        obs, info = env.reset(seed=episode_seed(config.seed, episode))
        x0 = info["x_m"]
        epsilon = agent.epsilon
        sums = dict.fromkeys(("return", "r_forward", "r_roll", "r_pitch", "r_step"), 0.0)
        loss_sum, loss_n, steps = 0.0, 0, 0
        while True:
            action = agent.act(obs, epsilon)
            next_obs, reward, terminated, truncated, info = env.step(action)
            agent.remember(obs, action, reward, next_obs, terminated, truncated)
            loss = agent.update()
            if loss is not None:
                loss_sum += loss
                loss_n += 1
            sums["return"] += reward
            for column, term in columns.items():
                sums[column] += info.get(term, 0.0)
            steps += 1
            obs = next_obs
            if terminated or truncated:
                break
        agent.end_episode()
        fell = bool(info["fell"])
        falls += fell
        row = {"episode": episode, **{k: float(v) for k, v in sums.items()},
               "mean_loss": loss_sum / loss_n if loss_n else math.nan, "epsilon": float(epsilon), "steps": steps,
               "fell": int(fell), "distance_m": float(info["x_m"] - x0)}
        metrics.write(row)
        progress.update(row, falls)
        if tb is not None:
            for key in ("return", "r_forward", "r_roll", "r_pitch", "r_step", "mean_loss", "epsilon", "distance_m", "fell"):
                tb.add_scalar(f"episode/{key}", row[key], episode)
        done = episode + 1
        if done % config.checkpoint_every == 0 or done == dqn.episodes:
            _save_checkpoint(agent, out, contract, done, config.keep_checkpoints)
        if config.stop_after_episodes and done - start >= config.stop_after_episodes and done < dqn.episodes:
            break
    wall = time.perf_counter() - t0
    progress.close()
    metrics.close()
    if tb is not None:
        tb.close()
    finished = agent.episodes >= dqn.episodes
    if finished:
        ckpt.save_policy(agent, out / ckpt.POLICY_FILE, contract, {"episodes": agent.episodes, "seed": config.seed})
    decisions, updates = agent.steps - steps0, agent.updates - updates0
    summary = {"episodes": agent.episodes - start, "wall_s": wall, "decisions": decisions, "updates": updates,
               "decisions_per_s": decisions / wall if wall > 0 else math.nan,
               "updates_per_s": updates / wall if wall > 0 else math.nan, "finished": finished}
    ckpt.write_atomic(out / "summary.json", (json.dumps(summary, indent=1) + "\n").encode())
    log(f"{summary['episodes']} episodes in {wall:.1f} s: {summary['decisions_per_s']:.0f} decisions/s, "
        f"{summary['updates_per_s']:.0f} updates/s; falls {falls}; out {out}")
    env.close()
    return TrainResult(out, agent, agent.episodes, wall, decisions, updates, finished)


def _save_checkpoint(agent: DQNAgent, out: Path, contract, episodes: int, keep: int) -> None:
    agent.save(out / "checkpoints" / ckpt.checkpoint_name(episodes), contract, {"episodes": episodes})
    ckpt.save_policy(agent, out / "policies" / f"policy_ep{episodes:06d}.safetensors", contract, {"episodes": episodes})
    ckpt.prune_checkpoints(out / "checkpoints", keep)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dog-train", description=__doc__)
    add_dataclass_flags(parser, TrainConfig, "run")
    add_dataclass_flags(parser, DQNConfig, "hyperparameters (override the preset's)", override_only=True)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    config = TrainConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)})
    if config.preset not in PRESETS:
        raise SystemExit(f"dog-train: unknown preset {config.preset!r}; choose one of {tuple(PRESETS)}")
    if config.task not in TASKS:
        raise SystemExit(f"dog-train: unknown task {config.task!r}; choose one of {TASKS}")
    dqn = preset(config.preset, **overrides_from_args(args, DQNConfig))
    result = train(config, dqn)
    return 0 if result.finished or config.stop_after_episodes else 1


if __name__ == "__main__":
    raise SystemExit(main())
