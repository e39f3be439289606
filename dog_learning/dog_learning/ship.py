"""Pick the policy snapshot of a run to ship, on validation episodes only, and copy it into the package data.

Greedy DQN snapshots flip between walking and falling, so every snapshot is scored on validation seeds (never the
seeds of the reported evaluation): flat and pushed. A snapshot qualifies with no falls in either, flat speed at
least the open-loop trot's and a worst flat |roll| and |pitch| p95 ≤ 0.05 rad; of those, the one with the lowest
mean pushed |roll| p95 is shipped (latest snapshot on a tie).

    python -m dog_learning.ship runs/tuned_s0 --seed 1 --episodes 5
    python -m dog_learning.ship runs/robust_s0 --robust --seed 1 --episodes 5
    python -m dog_learning.ship runs/robust_slow --robust --min-speed-mps 0.35 --seed 1 --episodes 5 --dest careful
    python -m dog_learning.ship runs/CMDB --command --seed 1 --episodes 5
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

from . import checkpoint as ckpt
from .evaluate import EvalConfig, evaluate, policy_files

ANGLE_LIMIT_RAD = 0.05
ROBUST_MIN_SPEED_MPS = 0.5
SPEED_TOLERANCE_MPS, YAW_TOLERANCE_RADPS = 0.08, 0.05
DRIFT_TOLERANCE_M, STOP_TOLERANCE_S, FAST_SPEED_TOLERANCE_MPS = 0.1, 1.5, 0.05
COMMAND_RULE = ("--command: every snapshot follows the fixed schedule, a random one and the straight walk at the "
                "largest forward command on the validation seed; a snapshot qualifies with no falls in any; of those, "
                "the one whose worst error is smallest, in units of the targets, is shipped: fixed-schedule segment means "
                f"(speed {SPEED_TOLERANCE_MPS} m/s on the straights, yaw rate {YAW_TOLERANCE_RADPS} rad/s on the turns), "
                f"the worst drift ({DRIFT_TOLERANCE_M} m per 10 m), the worst time to stop ({STOP_TOLERANCE_S} s), and "
                f"on the fast straight the worst speed error ({FAST_SPEED_TOLERANCE_MPS} m/s) and |roll|, |pitch| p95 "
                f"({ANGLE_LIMIT_RAD} rad).")
ROBUST_RULE = ("--robust: every snapshot runs the randomized cells of the matrix (flat with pushes, bumps, slope, steps; "
               "difficulty 1) on the validation seed; of those with a mean speed of at least --min-speed-mps "
               f"(default {ROBUST_MIN_SPEED_MPS} m/s; a dog that barely walks falls least), the fewest falls in all wins, "
               "then the higher mean speed.")


def score_snapshots(run: Path, seed: int, episodes: int, episode_s: float, push_force_n: float, log=print) -> list[dict]:
    """Validation results (flat and pushed) of every policy snapshot of `run`."""
    flat_cfg = EvalConfig(episodes=episodes, seed=seed, episode_s=episode_s)
    push_cfg = dataclasses.replace(flat_cfg, push=True, push_force_n=push_force_n)
    rows, trot = [], {}
    for path in policy_files(str(run)):
        if path.name == ckpt.POLICY_FILE:
            continue  # the final policy is also the last snapshot
        policy = ckpt.load_policy(path)
        flat = evaluate(policy, dataclasses.replace(flat_cfg, baseline="flat" not in trot))
        pushed = evaluate(policy, dataclasses.replace(push_cfg, baseline="push" not in trot))
        trot.setdefault("flat", flat["trot"])
        trot.setdefault("push", pushed["trot"])
        f, p = flat["dqn"], pushed["dqn"]
        ok = (f["falls"] == 0 and p["falls"] == 0 and f["forward_speed_mps"] >= trot["flat"]["forward_speed_mps"]
              and f["roll_p95_rad_worst"] <= ANGLE_LIMIT_RAD and f["pitch_p95_rad_worst"] <= ANGLE_LIMIT_RAD)
        rows.append({"policy": str(path), "qualifies": ok, "flat_falls": f["falls"], "push_falls": p["falls"],
                     "flat_speed_mps": f["forward_speed_mps"], "flat_roll_p95_worst_rad": f["roll_p95_rad_worst"],
                     "flat_pitch_p95_worst_rad": f["pitch_p95_rad_worst"], "push_roll_p95_rad": p["roll_p95_rad"]})
        log(f"  {path.name:32s} flat falls {f['falls']} speed {f['forward_speed_mps']:.3f} roll p95 worst "
            f"{f['roll_p95_rad_worst']:.4f} | pushed falls {p['falls']} roll p95 {p['roll_p95_rad']:.4f} | "
            f"{'qualifies' if ok else '-'}")
    log(f"  trot: flat speed {trot['flat']['forward_speed_mps']:.3f}, pushed falls {trot['push']['falls']}/{episodes}")
    return rows, trot


def score_robust(run: Path, seed: int, episodes: int, episode_s: float, push_force_n: float, log=print) -> list[dict]:
    """Validation results of every snapshot of `run` on the randomized rough-ground cells (see ROBUST_RULE)."""
    from . import matrix
    from .evaluate import eval_seed

    cells = [matrix.Cell("flat", 1.0, True, push_force_n)] + [matrix.Cell(t, 1.0, True) for t in ("bumps", "slope", "steps")]
    rows = []
    for path in policy_files(str(run)):
        if path.name == ckpt.POLICY_FILE:
            continue
        policy = ckpt.load_policy(path)
        base = ckpt.env_config_for(policy.contract, episode_s=episode_s)
        result = matrix.evaluate_matrix(policy, base, episodes, lambda i: eval_seed(seed, i), cells, baseline=False)
        falls = {r["label"]: r["dqn"]["falls"] for r in result}
        speed = sum(r["dqn"]["forward_speed_mps"] for r in result) / len(result)
        rows.append({"policy": str(path), "falls": falls, "total_falls": sum(falls.values()), "mean_speed_mps": speed})
        log(f"  {path.name:32s} falls {list(falls.values())} (total {sum(falls.values())}), mean speed {speed:.3f}")
    return rows


def _ratio(value, tolerance: float) -> float:
    return 0.0 if value is None or value != value else abs(value) / tolerance


def command_error(segments: list[dict], fast: list[dict] = ()) -> float:
    """Worst error of a fixed-schedule result (and of the fast straight's), in units of the targets (COMMAND_RULE)."""
    worst = 0.0
    for seg in segments:
        if seg["command_forward_mps"] == 0.0 or seg["speed_error_mean_mps"] is None:
            never = seg.get("never_stopped", 0) > 0
            worst = max(worst, float("inf") if never else _ratio(seg.get("time_to_stop_s_worst"), STOP_TOLERANCE_S))
            continue
        if seg["command_yaw_rate_radps"] != 0.0:
            worst = max(worst, abs(seg["yaw_rate_error_mean_radps"]) / YAW_TOLERANCE_RADPS)
        else:
            worst = max(worst, abs(seg["speed_error_mean_mps"]) / SPEED_TOLERANCE_MPS,
                        _ratio(seg.get("drift_per_10m_m_worst"), DRIFT_TOLERANCE_M))
    for seg in fast:
        worst = max(worst, _ratio(seg.get("speed_error_mean_mps_worst"), FAST_SPEED_TOLERANCE_MPS),
                    _ratio(seg.get("roll_p95_rad_worst"), ANGLE_LIMIT_RAD), _ratio(seg.get("pitch_p95_rad_worst"), ANGLE_LIMIT_RAD))
    return worst


def score_command(run: Path, seed: int, episodes: int, episode_s: float, log=print) -> list[dict]:
    """Validation results of every snapshot of `run` on the fixed and a random command schedule (COMMAND_RULE)."""
    from .evaluate import evaluate_commands

    rows = []
    for path in policy_files(str(run)):
        if path.name == ckpt.POLICY_FILE:
            continue
        policy = ckpt.load_policy(path)
        cfg = EvalConfig(episodes=episodes, seed=seed, episode_s=episode_s, baseline=False)
        fixed = evaluate_commands(policy, dataclasses.replace(cfg, commands="fixed"))["dqn"]
        random = evaluate_commands(policy, dataclasses.replace(cfg, commands="random"))["dqn"]
        fast = evaluate_commands(policy, dataclasses.replace(cfg, commands="straight"))["dqn"]
        falls = (fixed["falls"], random["falls"], fast["falls"])
        error = command_error(fixed["segments"], fast["segments"]) if not any(falls) else float("inf")
        rows.append({"policy": str(path), "qualifies": not any(falls), "fixed_falls": falls[0], "random_falls": falls[1],
                     "straight_falls": falls[2], "worst_error": error})
        log(f"  {path.name:32s} falls fixed {falls[0]} random {falls[1]} straight {falls[2]}; worst error "
            f"{error:.2f} of the target")
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", help="run folder written by dog-train")
    parser.add_argument("--seed", type=int, default=1, help="validation seed (the reported evaluation uses seed 0)")
    parser.add_argument("--episodes", type=int, default=5, help="validation episodes per snapshot and condition")
    parser.add_argument("--episode-s", type=float, default=20.0, help="validation episode length (s)")
    parser.add_argument("--push-force-n", type=float, default=EvalConfig.push_force_n, help="peak push force (N)")
    parser.add_argument("--dest", default="", help="where the chosen policy is copied, a path or a shipped policy's name "
                        "(default: data/'s policy, or data/'s robust policy with --robust)")
    parser.add_argument("--min-speed-mps", type=float, default=ROBUST_MIN_SPEED_MPS,
                        help=f"--robust: the least mean validation speed of a snapshot that may be shipped (default {ROBUST_MIN_SPEED_MPS})")
    parser.add_argument("--robust", action="store_true", help=ROBUST_RULE.removeprefix("--robust: "))
    parser.add_argument("--command", action="store_true", help=COMMAND_RULE.removeprefix("--command: ")
                        + " Default --dest: data/'s command policy.")
    args = parser.parse_args(argv)
    if args.robust and args.command:
        parser.error("--robust and --command exclude each other")
    if not (math.isfinite(args.min_speed_mps) and args.min_speed_mps >= 0):
        parser.error(f"--min-speed-mps must be a finite number >= 0, got {args.min_speed_mps}")
    name = "robust" if args.robust else "command" if args.command else "shipped"
    if args.command:
        rows = score_command(Path(args.run_dir), args.seed, args.episodes, args.episode_s)
        good = [r for r in rows if r["qualifies"]]
        if not good:
            print("no snapshot qualifies; nothing shipped")
            return 1
        best, trot, rule = min(reversed(good), key=lambda r: r["worst_error"]), None, COMMAND_RULE
    elif args.robust:
        rows = score_robust(Path(args.run_dir), args.seed, args.episodes, args.episode_s, args.push_force_n)
        walking = [r for r in rows if r["mean_speed_mps"] >= args.min_speed_mps]
        if not walking:
            print(f"no snapshot walks at {args.min_speed_mps} m/s or more; nothing shipped")
            return 1
        best = min(walking, key=lambda r: (r["total_falls"], -r["mean_speed_mps"]))
        trot, rule = None, f"{ROBUST_RULE} Minimum mean speed: {args.min_speed_mps} m/s."
    else:
        rows, trot = score_snapshots(Path(args.run_dir), args.seed, args.episodes, args.episode_s, args.push_force_n)
        good = [r for r in rows if r["qualifies"]]
        if not good:
            print("no snapshot qualifies; nothing shipped")
            return 1
        best, rule = min(reversed(good), key=lambda r: r["push_roll_p95_rad"]), __doc__.split("\n\n")[1].replace("\n", " ")
    dest = ckpt.tensors_path(ckpt.named_policy_path(args.dest) or args.dest or ckpt.named_policy_path(name))
    dest.parent.mkdir(parents=True, exist_ok=True)
    src = Path(best["policy"])
    ckpt.load_policy(src)  # validates before copying
    ckpt.write_atomic(dest, src.read_bytes())
    meta = json.loads(ckpt.sidecar_path(src).read_text())
    meta["tensors_file"] = dest.name
    meta["extra"] = {**meta.get("extra", {}), "run": str(args.run_dir), "snapshot": src.name,
                     "selection": {"seed": args.seed, "episodes": args.episodes, "episode_s": args.episode_s,
                                   "push_force_n": args.push_force_n, "rule": rule}}
    ckpt.write_atomic(ckpt.sidecar_path(dest), (json.dumps(meta, indent=1) + "\n").encode())
    table = {"chosen": best, "snapshots": rows, "trot": trot}
    ckpt.write_atomic(dest.with_name(dest.stem + "_selection.json"), (json.dumps(table, indent=1) + "\n").encode())
    ckpt.load_policy(dest)
    print(f"shipped {src} -> {dest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
