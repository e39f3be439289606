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
from typing import NamedTuple

import numpy as np
import torch

from dog_common.flags import add_dataclass_flags, format_config, overrides_from_args
from dqn_decision.actions import ActionSetConfig, SteeringConfig
from dqn_decision.gait import TrotConfig
from sim_bridge.reward import TASKS, RewardConfig

from . import checkpoint as ckpt
from .agent import DEFAULT_PRESET, PRESETS, DQNAgent, DQNConfig, LearnerState, PreparedStep, preset
from .curriculum import CurriculumConfig, TerrainCurriculum
from .env import EnvConfig
from .vector import SUM_FIELDS, TERM_COLUMNS, EnvPool, Step  # noqa: F401 (TERM_COLUMNS: re-exported)

METRIC_FIELDS = ("episode", "return", "r_forward", "r_roll", "r_pitch", "r_step", "mean_loss", "epsilon", "steps",
                 "fell", "distance_m")
"""Columns of metrics.csv: the reward terms are per-episode sums of the unweighted terms; mean_loss is the mean TD
loss of the gradient steps taken while the episode ran (with several environments, those after any of their steps)."""


@dataclass(frozen=True)
class TrainConfig:
    """Run settings of dog-train (the DQN hyperparameters come from the preset)."""

    preset: str = DEFAULT_PRESET
    """Hyperparameter preset: paper (the paper's table) or tuned (what learns on this robot)."""
    robot: str = EnvConfig.robot
    """Robot trained: a name in dog_common.robots.ROBOTS (bionic_dog: the paper's dog) or a robot spec file (.yaml)."""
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
    gait: str = "trot"
    """Gait generator of the phase_stride actions: trot (the shipped policy's) or walk (one leg at a time, duty factor 0.75, phase rates 1.0/1.25/1.5: WALK_TROT, WALK_ACTIONS)."""
    turn_gait: str = "trot"
    """Command task: the gait of turn commands, trot or bound (SteeringConfig.turn_gait)."""
    roll_reflex_m_per_rad: float = 0.0
    """phase_stride actions: the roll reflex's gain (ActionSetConfig.roll_gain_m_per_rad; 0 = off, as the forward and robust policies were trained)."""
    phase_rates: tuple[float, ...] = ()
    """phase_stride actions: the three gait-phase rates, as multiples of 2 Hz (empty: the gait's own, trot 0.75 1.0 1.25, walk 1.0 1.25 1.5; must include 1.0)."""
    stride_band_m: tuple[float, ...] = ()
    """Forward task: the rewarded band of toe travel per decision, MIN MAX (m; empty: the paper's 0.08 0.15, RewardConfig.stride_min_m/stride_max_m)."""
    terrain: str = EnvConfig.terrain
    """Ground of the training episodes: flat, bumps, slope, steps or mixed (sim_bridge.terrain)."""
    terrain_difficulty: float = EnvConfig.terrain_difficulty
    """Scale of the terrain's features (with --curriculum: the top level's)."""
    curriculum: bool = False
    """Terrain curriculum (dog_learning.curriculum): start on level ground, one level up after an episode walked well, one down after a fall."""
    randomize: tuple[str, ...] = ()
    """Dynamics randomized per episode: friction, payload, motor_strength, gains, sensor_noise, latency, or all."""
    checkpoint_every: int = 50
    """Save a training checkpoint and a policy snapshot every this many episodes (and at the end)."""
    keep_checkpoints: int = 2
    """Training checkpoints (with the replay buffer) kept; policy snapshots are all kept."""
    resume: bool = False
    """Continue from the newest valid checkpoint in the run folder."""
    stop_after_episodes: int = 0
    """Stop after this many episodes of this invocation, as if killed (0 = run to the end)."""
    num_envs: int = 1
    """Environments stepped side by side; each step's transitions are stored and learned from one after another, and all of them wait at every checkpoint so that resume stays exact."""
    env_workers: bool = True
    """Step the environments in worker processes while this one does the gradient updates, whenever other work leaves the cores free (off: always here, one after another; the same results either way)."""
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


WALK_TROT = TrotConfig(gait="walk", duty_factor=0.75)
"""The walk generator of --gait walk: one foot in the air at a time (steadier on rough ground than the trot)."""
WALK_ACTIONS = ActionSetConfig(phase_rates=(1.0, 1.25, 1.5))
"""Faster phase rates for the walk, whose stance takes longer of each cycle."""


def env_config_for_training(config: TrainConfig, dqn: DQNConfig) -> EnvConfig:
    ground = {"robot": config.robot, "terrain": config.terrain, "terrain_difficulty": config.terrain_difficulty,
              "randomize": tuple(config.randomize)}
    if config.task == "command" and config.stride_band_m:
        raise ValueError("stride_band_m belongs to the forward task's reward; the command task has its own")
    if config.task == "command":
        return EnvConfig.for_robot(task="command", action_set="steering", observation="command", episode_s=config.episode_s,
                                   steering=SteeringConfig(turn_gait=config.turn_gait), **ground)
    if config.gait not in ("trot", "walk"):
        raise ValueError(f"gait must be trot or walk, got {config.gait!r}")
    gait = {"trot": WALK_TROT, "actions": WALK_ACTIONS} if config.gait == "walk" else {}
    if config.roll_reflex_m_per_rad != 0.0:
        gait["actions"] = dataclasses.replace(gait.get("actions", ActionSetConfig()), roll_gain_m_per_rad=config.roll_reflex_m_per_rad)
    if config.phase_rates:
        gait["actions"] = dataclasses.replace(gait.get("actions", ActionSetConfig()), phase_rates=tuple(config.phase_rates))
    if config.stride_band_m:
        if len(config.stride_band_m) != 2:
            raise ValueError(f"stride_band_m must be MIN MAX, got {config.stride_band_m!r}")
        gait["reward"] = RewardConfig(stride_min_m=config.stride_band_m[0], stride_max_m=config.stride_band_m[1])
    return EnvConfig.for_robot(action_set=config.action_set, observation=dqn.observation, episode_s=config.episode_s,
                               **ground, **gait)


def train(config: TrainConfig, dqn: DQNConfig | None = None, log=print) -> TrainResult:
    """Train (or resume) a run as set out by `config` and the hyperparameters `dqn` (default: the preset)."""
    dqn = dqn or preset(config.preset)
    if config.num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {config.num_envs}")
    torch.set_num_threads(config.torch_threads)
    torch.set_flush_denormal(config.flush_denormal)
    out = Path(config.out)
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    (out / "policies").mkdir(exist_ok=True)
    env_config = env_config_for_training(config, dqn)
    contract = ckpt.policy_contract(env_config, config.preset)
    # The workers are forked first, before this process holds open files or threads (tensorboard's writer).
    with EnvPool(env_config, config.num_envs, config.env_workers, config.flush_denormal) as pool:
        return _train(config, dqn, contract, pool, out, log)


@dataclass
class _Episode:
    """A training episode under way in one of the environments."""

    index: int
    epsilon: float
    obs: np.ndarray
    terrain_difficulty: float = math.nan
    action: int = 0
    loss_sum: float = 0.0
    loss_n: int = 0


class _Lookahead(NamedTuple):
    """A gradient step taken while the environments step, on the guess that none of them ends its episode."""

    replay_size: int
    idx: np.ndarray
    loss: float
    before: LearnerState

    def holds(self, replay_size: int, pos0: int, written: int, capacity: int) -> bool:
        """Whether the guess drew over the replay size there is, from rows that the `written` slots from `pos0` on
        (the transitions stored since) leave as they were."""
        return self.replay_size == replay_size and not _overwritten(self.idx, pos0, written, capacity)


class _Prepared(NamedTuple):
    """The forward half of the gradient step due after the step after the coming one, taken while the coming one
    (after which none is due) steps: on the guess that the episode goes on and the minibatch is the one foreseen."""

    steps: int
    replay_size: int
    written: int
    updates: int
    episodes: int
    step: PreparedStep


def _train(config: TrainConfig, dqn: DQNConfig, contract, pool: EnvPool, out: Path, log) -> TrainResult:
    agent = DQNAgent(contract.observation_size, contract.n_actions, dqn, seed=config.seed, device=config.device)
    curriculum = TerrainCurriculum(CurriculumConfig(), config.terrain_difficulty) if config.curriculum else None
    start = 0
    if config.resume:
        path = ckpt.latest_valid_checkpoint(out / "checkpoints")
        if path is not None:
            extra = agent.load(path, contract)
            start = agent.episodes
            if curriculum is not None and "curriculum" in extra:
                curriculum.load_state_dict(extra["curriculum"])
            log(f"resumed from {path} at episode {start}")
            if extra.get("num_envs", 1) != config.num_envs:
                log(f"note: that run stepped {extra.get('num_envs', 1)} environments, this one {config.num_envs}: "
                    "the rest of the run differs from an uninterrupted one")
        else:
            log("no valid checkpoint to resume from; starting afresh")
    log(f"preset {config.preset!r}:\n{format_config(dqn)}")
    log(f"run:\n{format_config(config)}\ndevice {agent.device}, torch threads {torch.get_num_threads()}")
    run_info = {"train": {**dataclasses.asdict(config), "out": str(config.out)}, "dqn": dataclasses.asdict(dqn), "contract": contract.to_json()}
    ckpt.write_atomic(out / "config.json", (json.dumps(run_info, indent=1) + "\n").encode())

    metrics = MetricsWriter(out / "metrics.csv", start)
    tb = _tensorboard(out / "tb", config.tensorboard)
    progress = Progress(dqn.episodes, config.progress)
    falls = int(read_metrics(out / "metrics.csv")["fell"].sum()) if start else 0
    t0, steps0, updates0 = time.perf_counter(), agent.steps, agent.updates
    every = config.checkpoint_every

    def boundary_after(episode: int) -> int:
        return min(dqn.episodes, (episode // every + 1) * every)

    running: dict[int, _Episode] = {}
    prepared: _Prepared | None = None
    deferred: tuple | None = None  # a transition to store once the next action is sent (_store_later)
    rows: dict[int, dict] = {}
    next_episode = next_row = start
    boundary = boundary_after(start)
    stop = False
    while not stop:
        # Episodes go to the idle environments in order; none starts past the next checkpoint until it is taken.
        seeds, difficulty = {}, {}
        for i in range(pool.n):
            if i not in running and next_episode < boundary:
                running[i] = _Episode(next_episode, agent.epsilon_at(next_episode), None)
                seeds[i] = episode_seed(config.seed, next_episode)
                if curriculum is not None:
                    difficulty[i] = running[i].terrain_difficulty = curriculum.difficulty
                next_episode += 1
        if seeds:
            for i, obs in pool.reset(seeds, difficulty or None).items():
                running[i].obs = obs
        if not running:
            break
        envs = sorted(running)
        episodes = [running[i] for i in envs]
        actions = agent.act_batch([e.obs for e in episodes], [e.epsilon for e in episodes])
        for e, action in zip(episodes, actions):
            e.action = action
        pool.step_async(envs, actions)
        if deferred is not None:
            agent.remember(*deferred)
            deferred = None
        ahead = _look_ahead(agent, envs, prepared) if pool.overlaps else {}
        prepared = _prepare(agent, envs[0], episodes[0].epsilon) if pool.overlaps and not ahead and len(envs) == 1 else None
        steps = pool.step_wait()
        if len(envs) == 1 and pool.overlaps and _store_later(agent, envs[0], steps[0], ahead):
            e, step = episodes[0], steps[0]
            if ahead:
                e.loss_sum += ahead[0].loss
                e.loss_n += 1
            deferred = (e.obs, e.action, step.reward, step.obs, False, False, envs[0])
            e.obs = step.obs
            continue
        _store_and_learn(agent, envs, episodes, steps, ahead)
        for i, e, step in zip(envs, episodes, steps):
            if step.episode is None:
                e.obs = step.obs
                continue
            del running[i]
            agent.end_episode(i)
            rows[e.index] = {"episode": e.index, **{k: float(step.episode[k]) for k in SUM_FIELDS},
                             "mean_loss": e.loss_sum / e.loss_n if e.loss_n else math.nan, "epsilon": float(e.epsilon),
                             "steps": step.episode["steps"], "fell": int(step.episode["fell"]),
                             "distance_m": step.episode["distance_m"], "terrain_difficulty": e.terrain_difficulty}
        while next_row in rows:
            row = rows.pop(next_row)
            next_row += 1
            falls += row["fell"]
            if curriculum is not None:
                # Levels move in episode order, so the run is the same however the environments interleave.
                curriculum.update(bool(row["fell"]), row["distance_m"], config.episode_s)
            metrics.write(row)
            progress.update(row, falls)
            if tb is not None:
                for key in ("return", "r_forward", "r_roll", "r_pitch", "r_step", "mean_loss", "epsilon", "distance_m", "fell",
                            "terrain_difficulty"):
                    tb.add_scalar(f"episode/{key}", row[key], row["episode"])
            if config.stop_after_episodes and next_row - start >= config.stop_after_episodes and next_row < dqn.episodes:
                stop = True
                break
        if not running and next_episode == boundary:
            _save_checkpoint(agent, out, contract, boundary, config.keep_checkpoints, config.num_envs,
                             curriculum.state_dict() if curriculum is not None else None)
            boundary = boundary_after(boundary)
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
               "updates_per_s": updates / wall if wall > 0 else math.nan, "finished": finished,
               "num_envs": config.num_envs, "curriculum_level": curriculum.level if curriculum is not None else None}
    ckpt.write_atomic(out / "summary.json", (json.dumps(summary, indent=1) + "\n").encode())
    log(f"{summary['episodes']} episodes in {wall:.1f} s: {summary['decisions_per_s']:.0f} decisions/s, "
        f"{summary['updates_per_s']:.0f} updates/s; falls {falls}; out {out}")
    return TrainResult(out, agent, agent.episodes, wall, decisions, updates, finished)


def _look_ahead(agent: DQNAgent, envs: list[int], prepared: _Prepared | None = None) -> dict[int, _Lookahead]:
    """Take now the gradient steps that will follow the coming steps of `envs` if none of them ends its episode.

    Keyed by position in `envs`. _store_and_learn keeps each one whose minibatch is what it would have drawn
    then, and undoes the rest, so the result is the same as stepping first and learning after. A `prepared`
    forward half (_prepare) stands in for the first one's when the run went as it foresaw.
    """
    c, replay = agent.config, agent.replay
    steps, size, ahead = agent.steps, replay.size, {}
    for k, i in enumerate(envs):
        steps += 1
        size = min(replay.capacity, size + agent.stored_by_step(i))
        if agent.update_due(steps, size):
            before = agent.snapshot()
            idx = replay.draw(c.batch_size, agent.rng, size)
            if (k == 0 and prepared is not None and np.array_equal(prepared.step.idx, idx)
                    and prepared[:5] == (steps, size, replay.written, agent.updates, agent.episodes)):
                loss = agent.finish_learn(prepared.step)
            else:
                loss = agent.learn(idx)
            ahead[k] = _Lookahead(size, idx, loss, before)
    return ahead


def _prepare(agent: DQNAgent, env: int, epsilon: float) -> _Prepared | None:
    """While the coming step of `env` steps and no gradient step is due after it, the forward half of the one due
    after the step after it, if one is: it reads weights that do not change before then and replay rows that the
    two steps do not overwrite, and draws the minibatch that act() and the draw will have drawn by then."""
    c, replay = agent.config, agent.replay
    first, second = agent.stored_by_step(env, 1), agent.stored_by_step(env, 2)
    if agent.update_due(agent.steps + 1, min(replay.capacity, replay.size + first)):
        return None
    size = min(replay.capacity, replay.size + first + second)
    if not agent.update_due(agent.steps + 2, size):
        return None
    idx = replay.draw(c.batch_size, agent.rng_after_act([epsilon]), size)
    if _overwritten(idx, replay.pos, first + second, replay.capacity):
        return None
    return _Prepared(agent.steps + 2, size, replay.written + first, agent.updates, agent.episodes, agent.prepare_learn(idx))


def _store_later(agent: DQNAgent, env: int, step: Step, ahead: dict[int, _Lookahead]) -> bool:
    """Whether the one environment's transition can be stored after the next action is sent: the step does not end
    the episode, and the gradient step due after it, if one is, was taken ahead on the minibatch it draws (so the
    weights the next action reads are final). The transition then goes where _store_and_learn would put it."""
    if step.episode is not None or step.terminated or step.truncated:
        return False
    if not (math.isfinite(step.reward) and np.all(np.isfinite(step.obs))):
        return False  # stored as terminal: more than the usual one transition
    replay, stored = agent.replay, agent.stored_by_step(env)
    size = min(replay.capacity, replay.size + stored)
    guess = ahead.get(0)
    if not agent.update_due(agent.steps + 1, size):
        return guess is None
    return guess is not None and guess.holds(size, replay.pos, stored, replay.capacity)


def _store_and_learn(agent: DQNAgent, envs: list[int], episodes: list[_Episode], steps: list[Step],
                     ahead: dict[int, _Lookahead]) -> None:
    """Store each environment's transition in turn, each followed by its gradient step when one is due."""
    replay = agent.replay
    pos0, written0 = replay.pos, replay.written
    for k, (i, e, step) in enumerate(zip(envs, episodes, steps)):
        agent.remember(e.obs, e.action, step.reward, step.obs, step.terminated, step.truncated, env=i)
        due = agent.update_due(agent.steps, len(replay))
        guess = ahead.pop(k, None)
        if guess is not None and not (due and guess.holds(replay.size, pos0, replay.written - written0, replay.capacity)):
            agent.restore(guess.before)  # a wrong guess: undo it and the steps taken after it
            ahead.clear()
            guess = None
        elif due and guess is None and ahead:
            agent.restore(ahead[min(ahead)].before)  # a step nobody foresaw: undo the later ones first
            ahead.clear()
        if due:
            loss = guess.loss if guess is not None else agent.learn(replay.draw(agent.config.batch_size, agent.rng))
            for other in episodes:  # each episode's mean_loss: the gradient steps taken while it ran
                other.loss_sum += loss
                other.loss_n += 1


def _overwritten(idx: np.ndarray, pos0: int, written: int, capacity: int) -> bool:
    """Whether any slot of `idx` is among the `written` slots from `pos0` on (the ring buffer's latest writes)."""
    if written == 0:
        return False
    return written >= capacity or bool(((idx - pos0) % capacity < written).any())


def _save_checkpoint(agent: DQNAgent, out: Path, contract, episodes: int, keep: int, num_envs: int,
                     curriculum: dict | None = None) -> None:
    extra = {"episodes": episodes, "num_envs": num_envs, **({"curriculum": curriculum} if curriculum is not None else {})}
    agent.save(out / "checkpoints" / ckpt.checkpoint_name(episodes), contract, extra)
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
        raise SystemExit(f"dog-train: unknown task {config.task!r}; choose one of {tuple(TASKS)}")
    dqn = preset(config.preset, **overrides_from_args(args, DQNConfig))
    result = train(config, dqn)
    return 0 if result.finished or config.stop_after_episodes else 1


if __name__ == "__main__":
    raise SystemExit(main())
