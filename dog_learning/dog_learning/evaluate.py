"""`dog-eval`: the greedy DQN policy's gait metrics beside the open-loop trot's, on the same episode seeds."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dog_common import strict_json
from dog_common.command import VelocityCommand
from dog_common.flags import add_dataclass_flags
from dqn_decision.command import FIXED_SCHEDULE, Segment, random_schedule, schedule_duration_s
from dqn_decision.policies import OpenLoopTrot
from sim_bridge.terrain import TERRAINS

from . import checkpoint as ckpt
from .command_eval import schedule_metrics, summarize_segments, trace_row
from .env import BionicDogEnv, EnvConfig
from .metrics import GaitMetrics, gait_metrics


@dataclass(frozen=True)
class EvalConfig:
    """Settings of dog-eval."""

    policy: str = ""
    """Policy file (.safetensors), a run folder to evaluate each of its policy snapshots, or a shipped policy's name (shipped, robust, careful, command); empty = the shipped policy."""
    robot: str = ""
    """Robot the policy drives: a name in dog_common.robots.ROBOTS or a robot spec file (.yaml); empty = the one its contract names (another is refused)."""
    episodes: int = 20
    """Evaluation episodes per policy."""
    seed: int = 0
    """Seed of the evaluation episodes (the same seeds for the DQN and the trot)."""
    episode_s: float = 20.0
    """Length of one evaluation episode (s)."""
    push: bool = False
    """Apply random horizontal pushes to the torso during each episode."""
    push_force_n: float = 50.0
    """Peak push force (N) with --push."""
    push_duration_s: float = EnvConfig.push_duration_s
    """Duration of each push (s)."""
    push_interval_s: float = EnvConfig.push_interval_s
    """Mean time between pushes (s)."""
    terrain: str = "flat"
    """Ground of the episodes: flat, bumps, slope, steps or mixed (sim_bridge.terrain)."""
    terrain_difficulty: float = 1.0
    """Scale of the terrain's features, 0–3 (1 = bumps up to 4 cm, ±8° slopes, 4 cm steps)."""
    randomize: bool = False
    """Randomize the dynamics of every episode (friction, payload, motor strength, gains, sensor noise, latency;
    sim_bridge.randomization), the same draws for the DQN and the baseline."""
    baseline: bool = True
    """Also run the open-loop baseline on the same seeds (the trot; for --commands, the command's open-loop strides)."""
    commands: str = ""
    """Command-following policies: fixed (the documented 40 s schedule), random (schedules drawn like the training commands, episode_s long) or straight (the largest forward command, straight, episode_s long); empty = forward walking."""
    matrix: bool = False
    """Evaluate over the whole matrix instead: matrix_terrains × matrix_difficulties × nominal/randomized dynamics
    (flat also with randomized dynamics and push_force_n pushes), the baseline beside on the same seeds."""
    matrix_terrains: tuple[str, ...] = TERRAINS
    """--matrix: the terrains (flat, bumps, slope, steps, mixed)."""
    matrix_difficulties: tuple[float, ...] = (1.0,)
    """--matrix: the difficulties of each rough terrain."""
    json: bool = False
    """Print the results as JSON instead of a table."""


SHOWN = (
    ("falls", "falls", "{:.0f}"), ("forward_speed_mps", "speed (m/s)", "{:.3f}"), ("distance_m", "distance (m)", "{:.2f}"),
    ("lateral_drift_m", "lateral drift (m)", "{:+.3f}"),
    ("roll_mean_rad", "|roll| mean (rad)", "{:.4f}"), ("roll_max_rad", "|roll| max (rad)", "{:.4f}"),
    ("roll_p95_rad", "|roll| p95 (rad)", "{:.4f}"), ("pitch_mean_rad", "|pitch| mean (rad)", "{:.4f}"),
    ("pitch_max_rad", "|pitch| max (rad)", "{:.4f}"), ("pitch_p95_rad", "|pitch| p95 (rad)", "{:.4f}"),
    ("height_mean_m", "height mean (m)", "{:.3f}"), ("height_std_m", "height std (m)", "{:.4f}"),
    ("stride_length_m", "stride (m)", "{:.3f}"), ("foot_clearance_m", "clearance (m)", "{:.3f}"),
    ("foot_x_min_m", "foot x min (m)", "{:+.3f}"), ("foot_x_max_m", "foot x max (m)", "{:+.3f}"),
    ("touchdown_rate_hz", "touchdowns (1/s/leg)", "{:.2f}"), ("stance_slip_mps", "stance slip (m/s)", "{:.3f}"),
    ("slip_ratio", "slip ratio", "{:.3f}"), ("return", "return", "{:.1f}"),
)


def eval_seed(seed: int, episode: int) -> int:
    """Reset seed of evaluation episode `episode` (disjoint from the training seeds' construction)."""
    return int(np.random.SeedSequence([seed, episode, 0xE7A1]).generate_state(1)[0])


def run_episodes(make_policy, env_config, episodes: int, seed: int, keep_recordings: bool = False) -> list[dict]:
    """Per-episode gait metrics (+ return) of the policy `make_policy(env)` returns."""
    env = BionicDogEnv(env_config, record=True)
    policy = make_policy(env)
    results = []
    for i in range(episodes):
        obs, info = env.reset(seed=eval_seed(seed, i))
        policy.reset()
        total = 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += reward
            if terminated or truncated:
                break
        rec = env.recorder.arrays()
        row = gait_metrics(rec, info["fell"], foot_radius_m=env.physics.geometry.foot_radius_m).as_dict()
        row["return"] = total
        if keep_recordings:
            row["recording"] = rec
        results.append(row)
    env.close()
    return results


def summarize(rows: list[dict]) -> dict:
    """Means over episodes, the number of falls, and the worst episode's p95 / max angles."""
    out = {"episodes": len(rows), "falls": int(sum(r["fell"] for r in rows))}
    for key in GaitMetrics.__dataclass_fields__:
        if key == "fell":
            continue
        values = np.array([r[key] for r in rows], dtype=np.float64)
        finite = values[np.isfinite(values)]
        out[key] = float(finite.mean()) if len(finite) else math.nan
    out["return"] = float(np.mean([r["return"] for r in rows]))
    for key in ("roll_p95_rad", "pitch_p95_rad", "roll_max_rad", "pitch_max_rad"):
        out[key + "_worst"] = float(max(r[key] for r in rows))
    out["height_mean_min_m"] = float(min(r["height_mean_m"] for r in rows))
    out["height_mean_max_m"] = float(max(r["height_mean_m"] for r in rows))
    return out


def env_config(policy, config: EvalConfig):
    return ckpt.env_config_for(policy.contract, config.robot, episode_s=config.episode_s, terrain=config.terrain,
                               terrain_difficulty=config.terrain_difficulty, randomize=("all",) if config.randomize else (),
                               **_push(config))


def evaluate(policy, config: EvalConfig) -> dict:
    """{"dqn": summary, "trot": summary or None} for one greedy policy."""
    env_cfg = env_config(policy, config)
    dqn = summarize(run_episodes(lambda env: policy, env_cfg, config.episodes, config.seed))
    trot = summarize(run_episodes(OpenLoopTrot, env_cfg, config.episodes, config.seed)) if config.baseline else None
    return {"dqn": dqn, "trot": trot}


COMMAND_MODES = ("fixed", "random", "straight")
"""dog-eval --commands: the documented schedule, random schedules, or straight at the largest forward command."""


def command_schedule(commands: str, seed: int, episode_s: float, limits) -> tuple:
    """The schedule of one evaluation episode under --commands `commands`."""
    if commands == "fixed":
        return FIXED_SCHEDULE
    if commands == "straight":
        return (Segment(f"straight {limits.max_forward_mps:.1f}", episode_s, VelocityCommand(limits.max_forward_mps, 0.0)),)
    return random_schedule(seed, episode_s)


def run_command_episodes(make_policy, env_config, config: EvalConfig) -> dict:
    """Falls and per-segment tracking of the policy `make_policy(env)` on the command schedules."""
    env = BionicDogEnv(env_config)
    policy = make_policy(env)
    per_episode, falls, traces = [], 0, []
    for i in range(config.episodes):
        seed = eval_seed(config.seed, i)
        schedule = command_schedule(config.commands, seed, config.episode_s, env_config.command_limits)
        obs, _ = env.reset(seed=seed, options={"schedule": schedule})
        policy.reset()
        rows = []
        while True:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            rows.append(trace_row(info))
            if terminated or truncated:
                break
        falls += int(bool(info["fell"]))
        trace = np.array(rows)
        traces.append(trace)
        per_episode.append(schedule_metrics(trace, schedule, env_config.decision_period_s))
    env.close()
    out = {"episodes": config.episodes, "falls": falls}
    if config.commands != "random":
        out["segments"] = summarize_segments(per_episode)
    else:
        all_rows = np.concatenate(traces)
        out["speed_rmse_mps"] = float(np.sqrt(np.mean((all_rows[:, 3] - all_rows[:, 1]) ** 2)))
        out["yaw_rate_rmse_radps"] = float(np.sqrt(np.mean((all_rows[:, 4] - all_rows[:, 2]) ** 2)))
    out["trace_first_episode"] = traces[0].tolist()
    return out


def evaluate_commands(policy, config: EvalConfig) -> dict:
    """{"dqn": ..., "baseline": ... or None} on the command schedules."""
    if policy.contract.task != "command":
        raise SystemExit("dog-eval: --commands needs a command-following policy (task command); this one walks forward only")
    duration = schedule_duration_s(FIXED_SCHEDULE) if config.commands == "fixed" else config.episode_s
    env_cfg = ckpt.env_config_for(policy.contract, config.robot, **{**_push(config), "episode_s": duration})
    dqn = run_command_episodes(lambda env: policy, env_cfg, config)
    base = run_command_episodes(OpenLoopTrot, env_cfg, config) if config.baseline else None
    return {"dqn": dqn, "baseline": base}


def _push(config: EvalConfig) -> dict:
    return dict(push_force_n=config.push_force_n, push_duration_s=config.push_duration_s,
                push_interval_s=config.push_interval_s) if config.push else {}


COMMAND_SHOWN = (("speed_mean_mps", "speed", "{:.3f}"), ("speed_error_mean_mps", "err", "{:+.3f}"),
                 ("speed_rmse_mps", "rmse", "{:.3f}"), ("yaw_rate_mean_radps", "yaw", "{:+.3f}"),
                 ("yaw_rate_error_mean_radps", "err", "{:+.3f}"), ("yaw_rate_rmse_radps", "rmse", "{:.3f}"),
                 ("drift_per_10m_m", "drift/10m", "{:.3f}"), ("time_to_stop_s", "stop s", "{:.2f}"),
                 ("roll_p95_rad", "roll p95", "{:.3f}"), ("pitch_p95_rad", "pitch p95", "{:.3f}"))


def format_command_table(result: dict, title: str) -> str:
    lines = [title]
    for who in ("dqn", "baseline"):
        r = result[who]
        if r is None:
            continue
        lines.append(f"  {'DQN' if who == 'dqn' else 'command map'}: falls {r['falls']} of {r['episodes']}")
        if "segments" in r:
            lines.append(f"    {'segment':14s} {'cmd v':>6s} {'cmd w':>6s} " + " ".join(f"{h:>9s}" for _, h, _ in COMMAND_SHOWN))
            for seg in r["segments"]:
                cells = " ".join(f"{fmt.format(seg[k]) if math.isfinite(seg[k]) else '-':>9s}" for k, _, fmt in COMMAND_SHOWN)
                lines.append(f"    {seg['label']:14s} {seg['command_forward_mps']:6.2f} {seg['command_yaw_rate_radps']:+6.2f} {cells}")
        else:
            lines.append(f"    speed RMSE {r['speed_rmse_mps']:.3f} m/s, yaw-rate RMSE {r['yaw_rate_rmse_radps']:.3f} rad/s")
    return "\n".join(lines)


def policy_files(target: str) -> list[Path]:
    """The policy file itself, or a run folder's snapshots (by episode) and its final policy."""
    if not target:
        return [ckpt.default_policy_path()]
    if ckpt.named_policy_path(target) is not None and not Path(target).exists():
        return [ckpt.named_policy_path(target)]
    path = Path(target)
    if path.is_dir():
        files = sorted((path / "policies").glob("policy_ep*.safetensors"))
        if (path / ckpt.POLICY_FILE).exists():
            files.append(path / ckpt.POLICY_FILE)
        if not files:
            raise SystemExit(f"dog-eval: no policy files in {path}")
        return files
    return [path]


def format_table(result: dict, title: str) -> str:
    dqn, trot = result["dqn"], result["trot"]
    lines = [title, f"  {'metric':22s} {'DQN':>10s} {'open-loop trot':>15s}"]
    for key, label, fmt in SHOWN:
        other = fmt.format(trot[key]) if trot else "-"
        lines.append(f"  {label:22s} {fmt.format(dqn[key]):>10s} {other:>15s}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dog-eval", description=__doc__)
    add_dataclass_flags(parser, EvalConfig)
    args = parser.parse_args(argv)
    config = EvalConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(EvalConfig)})
    if config.commands not in ("",) + COMMAND_MODES:
        parser.error(f"--commands must be one of {', '.join(COMMAND_MODES)}, got {config.commands!r}")
    if config.matrix:
        return _main_matrix(config)
    files = policy_files(config.policy)
    results = {}
    trot = None
    for i, path in enumerate(files):
        try:
            policy = ckpt.load_policy(path)
            ckpt.check_robot(policy.contract, config.robot, _display(path))
        except ckpt.CheckpointError as exc:
            print(f"dog-eval: {exc}", file=sys.stderr)
            return 2
        if config.commands:
            result = evaluate_commands(policy, config)
            results[_display(path)] = result
            if not config.json:
                print(format_command_table(result, f"{_display(path)} ({config.episodes} episodes, {config.commands} "
                                                   f"commands, seed {config.seed})"))
            continue
        # The trot baseline is the same for every snapshot of one run: run it once.
        one = dataclasses.replace(config, baseline=config.baseline and trot is None)
        result = evaluate(policy, one)
        trot = result["trot"] if trot is None else trot
        result["trot"] = trot
        results[_display(path)] = result
        if not config.json:
            where = f"{config.episodes} episodes of {config.episode_s:g} s, seed {config.seed}" + (
                f", pushes up to {config.push_force_n:g} N" if config.push else "")
            if len(files) == 1:
                print(format_table(result, f"{_display(path)} ({where})"))
            else:
                if i == 0:
                    print(f"{where}\n  {'policy':40s} falls  speed  roll_p95 pitch_p95 height  stride  slip")
                    if trot:
                        print(_row("open-loop trot", trot))
                print(_row(path.name, result["dqn"]))
    if config.json:
        strict_json.dump({"config": dataclasses.asdict(config), "results": results}, sys.stdout, indent=1)
        print()
    return 0


def _main_matrix(config: EvalConfig) -> int:
    from . import matrix

    files = policy_files(config.policy)
    if len(files) != 1:
        print("dog-eval --matrix takes one policy file", file=sys.stderr)
        return 2
    try:
        policy = ckpt.load_policy(files[0])
        matrix_cells = matrix.cells(config.matrix_terrains, config.matrix_difficulties, config.push_force_n)
        base = ckpt.env_config_for(policy.contract, config.robot, episode_s=config.episode_s,
                                   push_duration_s=config.push_duration_s, push_interval_s=config.push_interval_s)
    except (ckpt.CheckpointError, ValueError) as exc:
        print(f"dog-eval: {exc}", file=sys.stderr)
        return 2
    title = (f"{_display(files[0])}: {config.episodes} episodes of {config.episode_s:g} s per cell, seed {config.seed}; "
             "baseline = the policy's gait generator played open-loop")
    if not config.json:
        print(f"{title}\n\n{matrix.HEADER}", flush=True)
    rows = matrix.evaluate_matrix(policy, base, config.episodes, lambda i: eval_seed(config.seed, i), matrix_cells,
                                  config.baseline, log=None if config.json else lambda line: print(line, flush=True))
    if config.json:
        strict_json.dump({"config": dataclasses.asdict(config), "title": title, "matrix": rows}, sys.stdout, indent=1)
        print()
    return 0


def _display(path: Path) -> str:
    """`path` relative to the working folder when it lies inside it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _row(name: str, s: dict) -> str:
    return (f"  {name:40s} {s['falls']:5d} {s['forward_speed_mps']:6.3f} {s['roll_p95_rad']:8.4f} {s['pitch_p95_rad']:9.4f} "
            f"{s['height_mean_m']:6.3f} {s['stride_length_m']:6.3f} {s['slip_ratio']:5.3f}")


if __name__ == "__main__":
    raise SystemExit(main())
