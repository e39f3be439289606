"""`dog-report RUN_DIR`: the paper's figures for a training run, and a summary beside the paper's reported values."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dog_common import strict_json
from dog_common.flags import add_dataclass_flags
from dog_common.robots import BIONIC_DOG as robot
from dqn_decision.policies import OpenLoopTrot

from . import checkpoint as ckpt
from .evaluate import run_episodes, summarize
from .figures import LEG, foot_relative, save_figure
from .train import read_metrics

PAPER = {
    "loss_settle_episode": 80, "reward_plateau_episode": 100, "height_m": 0.7, "stride_m": 0.3,
    "clearance_m": 0.05, "foot_x_range_m": (-0.15, 0.15),
}
"""What the paper reports for its run (read off its text)."""

@dataclass(frozen=True)
class ReportConfig:
    """Settings of dog-report."""

    policy: str = ""
    """Policy for the gait figures: a file or a shipped policy's name (shipped, robust, careful, command); default: the run's final policy.safetensors."""
    robot: str = ""
    """Robot the policy drives: a name in dog_common.robots.ROBOTS or a robot spec file (.yaml); empty = the one its contract names (another is refused)."""
    episode_s: float = 10.0
    """Length of the greedy episode drawn in the gait figures (s)."""
    seed: int = 0
    """Seed of that episode."""
    window: int = 20
    """Episodes in the rolling mean of the learning curves."""
    out: str = ""
    """Folder for the figures and summary.md (default: RUN_DIR/report)."""


def rolling_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over up to `window` finite values (NaN-aware)."""
    out = np.full(len(values), np.nan)
    for i in range(len(values)):
        chunk = values[max(0, i - window + 1): i + 1]
        chunk = chunk[np.isfinite(chunk)]
        if len(chunk):
            out[i] = chunk.mean()
    return out


def settle_episode(values: np.ndarray, window: int, tolerance: float = 0.25) -> int | None:
    """First episode from which the rolling mean stays within ±tolerance of its final value."""
    smooth = rolling_mean(values, window)
    finite = np.isfinite(smooth)
    if not finite.any():
        return None
    final = smooth[finite][-1]
    inside = ~finite | (np.abs(smooth - final) <= tolerance * abs(final))
    outside = np.flatnonzero(~inside)
    return int(outside[-1] + 1) if len(outside) else 0


def plateau_episode(values: np.ndarray, window: int, fraction: float = 0.9) -> int | None:
    """First episode at which the rolling mean reaches `fraction` of the way from its start to its last-50 mean."""
    smooth = rolling_mean(values, window)
    if not np.isfinite(smooth).any():
        return None
    start, final = smooth[min(window, len(smooth) - 1)], np.nanmean(smooth[-50:])
    if final <= start:
        return None
    hit = np.flatnonzero(smooth[window:] >= start + fraction * (final - start))
    return int(hit[0]) + window if len(hit) else None


def learning_figures(metrics: dict, out: Path, window: int) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = metrics["episode"]
    paths = []
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(ep, metrics["mean_loss"], lw=0.6, alpha=0.5, label="mean loss per episode")
    ax.plot(ep, rolling_mean(metrics["mean_loss"], window), lw=1.8, label=f"rolling mean ({window})")
    ax.set(xlabel="episode", ylabel="TD loss", title="Loss per episode", yscale="log")
    ax.legend()
    paths.append(out / "loss.png")
    save_figure(plt, paths[-1], fig)

    terms = (("return", "total reward"), ("r_forward", "r_forward (sum)"), ("r_roll", "r_roll (sum)"),
             ("r_pitch", "r_pitch (sum)"), ("r_step", "r_step (sum)"))
    fig, axes = plt.subplots(len(terms), 1, figsize=(7, 9), sharex=True)
    for ax, (key, label) in zip(axes, terms):
        ax.plot(ep, metrics[key], lw=0.6, alpha=0.5)
        ax.plot(ep, rolling_mean(metrics[key], window), lw=1.8)
        ax.set_ylabel(label, fontsize=8)
    axes[0].set_title("Reward per episode (total and each term, unweighted sums)")
    axes[-1].set_xlabel("episode")
    paths.append(out / "reward.png")
    save_figure(plt, paths[-1], fig)
    return paths


def gait_figures(dqn_rec: dict, trot_rec: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    t, tt = dqn_rec["time_s"], trot_rec["time_s"]
    for name, title, ylabel, get in (
        ("displacement.png", "Forward displacement", "x (m)", lambda r: r["torso_m"][:, 0] - r["torso_m"][0, 0]),
        ("height.png", "Torso height", "z (m)", lambda r: r["torso_m"][:, 2]),
    ):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(t, get(dqn_rec), label="DQN (greedy)")
        ax.plot(tt, get(trot_rec), "--", lw=1, label="open-loop trot")
        if name == "height.png":
            ax.axhline(robot.geometry.home_torso_height_m, color="k", lw=0.6, ls=":", label="home height")
        ax.set(xlabel="time (s)", ylabel=ylabel, title=title)
        ax.legend()
        paths.append(out / name)
        save_figure(plt, paths[-1], fig)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for rec, label, style in ((dqn_rec, "DQN (greedy)", "-"), (trot_rec, "open-loop trot", "--")):
        x, z = foot_relative(rec, LEG)
        ax.plot(x, z, style, lw=0.8, label=label)
    ax.set(xlabel="toe x relative to hip (m)", ylabel="toe height (m)",
           title=f"Foot trajectory ({robot.leg_names[LEG]} leg, x–z)")
    ax.legend()
    paths.append(out / "foot_trajectory.png")
    save_figure(plt, paths[-1], fig)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, dqn_rec["rpy_rad"][:, 0], label="roll (DQN)")
    ax.plot(t, dqn_rec["rpy_rad"][:, 1], label="pitch (DQN)")
    ax.plot(tt, trot_rec["rpy_rad"][:, 0], "--", lw=0.8, label="roll (trot)")
    ax.plot(tt, trot_rec["rpy_rad"][:, 1], "--", lw=0.8, label="pitch (trot)")
    ax.set(xlabel="time (s)", ylabel="angle (rad)", title="Roll and pitch")
    ax.legend(ncol=2, fontsize=8)
    paths.append(out / "attitude.png")
    save_figure(plt, paths[-1], fig)
    return paths


def _fmt(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def summary_markdown(run: Path, metrics: dict, gait: dict, trot: dict, foot_x: tuple[float, float], window: int,
                     policy: str = "") -> str:
    n = len(metrics["episode"])
    loss_settle = settle_episode(metrics["mean_loss"], window)
    plateau = plateau_episode(metrics["return"], window)
    falls_last = int(metrics["fell"][-50:].sum())
    home = robot.geometry.home_torso_height_m
    rows = [
        ("loss settles (episode)", _fmt(loss_settle), "~80", _verdict(loss_settle, 80, 40)),
        ("total reward plateaus (episode)", _fmt(plateau), "~100", _verdict(plateau, 100, 50)),
        ("torso height (m)", _fmt(gait["height_mean_m"]), "~0.7", _verdict(gait["height_mean_m"], 0.7, 0.035)),
        ("stride, lift-off to touchdown (m)", _fmt(gait["stride_length_m"]), "~0.3", _verdict(gait["stride_length_m"], 0.3, 0.05)),
        ("foot x range rel. hip, p5..p95 (m)", f"{foot_x[0]:+.3f} .. {foot_x[1]:+.3f}", "−0.15 .. +0.15",
         _verdict(foot_x[1] - foot_x[0], 0.3, 0.05)),
        ("foot clearance (m)", _fmt(gait["foot_clearance_m"]), "~0.05", _verdict(gait["foot_clearance_m"], 0.05, 0.015)),
        ("|roll| p95 / max (rad)", f"{gait['roll_p95_rad']:.3f} / {gait['roll_max_rad']:.3f}", "small band", _band(gait["roll_p95_rad"])),
        ("|pitch| p95 / max (rad)", f"{gait['pitch_p95_rad']:.3f} / {gait['pitch_max_rad']:.3f}", "small band", _band(gait["pitch_p95_rad"])),
        ("forward speed (m/s)", _fmt(gait["forward_speed_mps"]), "not reported", f"trot {trot['forward_speed_mps']:.3f}"),
        ("falls in the drawn episode", str(gait["falls"]), "none implied", ""),
        ("training falls, last 50 episodes", f"{falls_last}/{min(50, n)}", "not reported", "with exploration ε"),
    ]
    lines = [f"# Run report: `{run}`", "",
             f"{n} episodes. Gait figures: one greedy episode of `{policy}` beside the open-loop trot (same seed).",
             f"Loss 'settles' = first episode after which the {window}-episode rolling mean stays within ±25 % of its last value;",
             "reward 'plateau' = first episode where the rolling mean covers 90 % of its rise to the last-50-episode mean.", "",
             "| quantity | this run | paper | comparison |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    lines += ["", "Height relative to home " f"({home:.2f} m): {100 * (gait['height_mean_m'] / home - 1):+.1f} %.", "",
              "Figures: loss.png, reward.png, displacement.png, height.png, foot_trajectory.png, attitude.png."]
    return "\n".join(lines) + "\n"


def _verdict(value, paper: float, tolerance: float) -> str:
    if value is None or not math.isfinite(value):
        return "**differs**: not reached in this run"
    if abs(value - paper) <= tolerance:
        return "close"
    return f"**differs** ({'higher' if value > paper else 'lower'})"


def _band(p95: float) -> str:
    return "small (p95 ≤ 0.05)" if p95 <= 0.05 else "**differs**: p95 > 0.05 rad"


def command_figure(dqn_trace: np.ndarray, map_trace: np.ndarray, out: Path) -> Path:
    """Commanded vs achieved forward speed and yaw rate over the fixed command schedule (command_tracking.png)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for ax, cmd, got, unit in ((axes[0], 1, 3, "forward speed (m/s)"), (axes[1], 2, 4, "yaw rate (rad/s)")):
        ax.plot(dqn_trace[:, 0], dqn_trace[:, cmd], "k--", lw=1.5, label="commanded")
        ax.plot(dqn_trace[:, 0], dqn_trace[:, got], lw=1, label="DQN")
        ax.plot(map_trace[:, 0], map_trace[:, got], lw=1, alpha=0.7, label="command map (action 4)")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[1].set_xlabel("time (s)")
    axes[0].set_title("Command following on the fixed schedule (per decision period)")
    path = out / "command_tracking.png"
    save_figure(plt, path, fig)
    return path


def report(run_dir, config: ReportConfig = ReportConfig()) -> Path:
    """Write the figures and summary.md of `run_dir`; returns the report folder."""
    run = Path(run_dir)
    out = Path(config.out) if config.out else run / "report"
    out.mkdir(parents=True, exist_ok=True)
    metrics = read_metrics(run / "metrics.csv")
    if len(metrics["episode"]) == 0:
        raise SystemExit(f"dog-report: {run / 'metrics.csv'} has no complete episode")
    learning_figures(metrics, out, config.window)
    policy = ckpt.load_policy(ckpt.named_policy_path(config.policy) or config.policy or run / ckpt.POLICY_FILE)
    env_cfg = ckpt.env_config_for(policy.contract, config.robot, episode_s=config.episode_s)
    dqn_row = run_episodes(lambda env: policy, env_cfg, 1, config.seed, keep_recordings=True)[0]
    trot_row = run_episodes(OpenLoopTrot, env_cfg, 1, config.seed, keep_recordings=True)[0]
    gait_figures(dqn_row["recording"], trot_row["recording"], out)
    if policy.contract.task == "command":
        from .evaluate import EvalConfig, evaluate_commands

        tracked = evaluate_commands(policy, EvalConfig(episodes=1, seed=config.seed, commands="fixed"))
        command_figure(np.array(tracked["dqn"]["trace_first_episode"]), np.array(tracked["baseline"]["trace_first_episode"]),
                       out)
    gait = summarize([{k: v for k, v in dqn_row.items() if k != "recording"}])
    trot = summarize([{k: v for k, v in trot_row.items() if k != "recording"}])
    x, _ = foot_relative(dqn_row["recording"], LEG)
    foot_x = (float(np.percentile(x, 5)), float(np.percentile(x, 95)))
    (out / "summary.md").write_text(summary_markdown(run, metrics, gait, trot, foot_x, config.window,
                                                        config.policy or str(run / ckpt.POLICY_FILE)))
    (out / "summary.json").write_text(strict_json.dumps({"dqn": gait, "trot": trot, "foot_x_range_m": foot_x,
                                                  "loss_settle_episode": settle_episode(metrics["mean_loss"], config.window),
                                                  "reward_plateau_episode": plateau_episode(metrics["return"], config.window)},
                                                 indent=1) + "\n")
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if any(a == "--bag" or a.startswith("--bag=") for a in argv):
        from .bag_report import main as bag_main

        return bag_main(argv)
    parser = argparse.ArgumentParser(prog="dog-report", description=__doc__,
                                     epilog="dog-report --bag BAG [--episode N] [--out DIR]: the gait figures of a recorded bag")
    parser.add_argument("run_dir", help="run folder written by dog-train")
    add_dataclass_flags(parser, ReportConfig)
    args = parser.parse_args(argv)
    config = ReportConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(ReportConfig)})
    try:
        out = report(args.run_dir, config)
    except ckpt.CheckpointError as exc:
        print(f"dog-report: {exc}", file=sys.stderr)
        return 2
    print((out / "summary.md").read_text())
    print(f"figures in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
