"""Patrol over DDS in realtime: run_dog.sh --patrol 2 (the dog and dog-patrol: a 4 m square, twice), watched from /dog/odom.

Per run (--runs N, each with a fresh stack): whether the patrol finished, the distance of the last odometry (the dog
stopped, the stack down) from the start pose dog-patrol logs, how far that episode's path strayed from the square,
the falls (the sim's own flags) and the wall time. Writes the paths to bench/results/patrol_<policy>.json (and a
plot, .png beside it).
Run: .venv/bin/python bench/probes/probe_patrol.py [--policy command|steering_bound|steering|PATH] [--runs N]
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402
from stack_harness import Watcher, kill_all, run_dog, stack_env, unique_namespace  # noqa: E402

from dqn_decision.patrol import PatrolConfig, square_route  # noqa: E402

RESULTS = ROOT / "bench" / "results"


# dog-patrol's log line (patrol_node._on_odom) when it takes its start pose.
START_POSE = re.compile(r"start pose x (-?[\d.]+) m, y (-?[\d.]+) m, yaw ([-+][\d.]+) rad")


def off_route_m(path, start_pose, side_m: float) -> list[float]:
    """Distance of each (x, y) of `path` from the square that starts at `start_pose` (x, y, yaw)."""
    sq = square_route(*start_pose, side_m, 1)
    out = []
    for point in np.asarray(path, dtype=float):
        best = math.inf
        for a, b in zip(sq[:-1], sq[1:]):
            ab = b - a
            t = min(max(float(np.dot(point - a, ab) / np.dot(ab, ab)), 0.0), 1.0)
            best = min(best, float(np.hypot(*(point - (a + t * ab)))))
        out.append(best)
    return out


def patrol_once(policy: str, timeout_s: float) -> dict:
    """One realtime run of run_dog.sh --patrol 2 (the dog, and dog-patrol beside it); the path from /dog/odom."""
    env, ns = stack_env(), unique_namespace()
    logs = Path("/tmp") / f"patrol_{ns}"
    logs.mkdir(exist_ok=True)
    extra = ["--policy", policy] if policy else []
    dog = run_dog(env, ns, logs / "run_dog.log", "--patrol", "2", *extra)
    watcher = Watcher(env, ns)
    try:
        if not watcher.spin_until(lambda: len(watcher.odom) > 10 and watcher.targets_wall > 0, 60.0):
            raise RuntimeError((logs / "run_dog.log").read_text()[-2000:])
        t0 = time.perf_counter()
        watcher.spin_until(lambda: dog.poll() is not None, timeout_s)
        wall = time.perf_counter() - t0
        log = (logs / "run_dog.log").read_text()
        finished = dog.poll() == 0 and "patrol done" in log
        path = [(o[1], o[2], o[3]) for o in watcher.odom]
        # The patrol's own start (its last, after a fall's new episode), and the odometry of that episode.
        starts = START_POSE.findall(log)
        start = tuple(float(v) for v in starts[-1]) if starts else (*path[0][1:], 0.0)
        first = max([0] + [i for i in range(1, len(path)) if path[i][0] < path[i - 1][0]])
        last_episode = [p[1:] for p in path[first:]]
        end = last_episode[-1]
        off = off_route_m(last_episode, start, PatrolConfig().side_m)
        return {"finished": finished, "wall_s": round(wall, 1), "falls": watcher.falls,
                "episodes_in_odom": watcher.odom_episode, "start_pose": start,
                "end_from_start_m": round(math.hypot(end[0] - start[0], end[1] - start[1]), 3),
                "off_route_max_m": round(max(off), 3), "off_route_mean_m": round(float(np.mean(off)), 3),
                "patrol_log": [line for line in log.splitlines()
                               if ".patrol]" in line and any(w in line for w in ("lap", "done", "start pose"))],
                "path_sim_s_x_y": [[round(v, 3) for v in p] for p in path[::20]]}
    finally:
        watcher.close()
        kill_all([dog])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="", help="run_dog.sh --policy (default: its --command default)")
    parser.add_argument("--runs", type=int, default=1, help="realtime runs, each with a fresh stack")
    parser.add_argument("--timeout-s", type=float, default=240.0)
    parser.add_argument("--out", type=Path, default=None, help="default: bench/results/patrol_<policy>.json")
    args = parser.parse_args(argv)
    name = Path(args.policy).stem if args.policy else "command"
    if args.out is None:
        args.out = RESULTS / f"patrol_{name}.json"
    runs = []
    for i in range(args.runs):
        runs.append(patrol_once(args.policy, args.timeout_s))
        print(json.dumps({k: v for k, v in runs[-1].items() if k != "path_sim_s_x_y"}), flush=True)
    done = [r for r in runs if r["finished"]]
    summary = {"runs": len(runs), "finished": len(done), "falls": sum(r["falls"] for r in runs),
               "end_from_start_m_max": max((r["end_from_start_m"] for r in done), default=None),
               "off_route_max_m": max(r["off_route_max_m"] for r in runs), "wall_s": [r["wall_s"] for r in runs]}
    result = {"policy": args.policy or "command", "summary": summary, "runs": runs}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(5, 5))
        for run in runs:  # each run from its patrol's start, moved to the origin
            xy = np.array([(p[1], p[2]) for p in run["path_sim_s_x_y"]])
            ax.plot(*(xy - np.array(run["start_pose"][:2])).T, lw=1)
        ax.plot([0, 4, 4, 0, 0], [0, 0, 4, 4, 0], "k--", lw=0.8)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"patrol, {result['policy']}: {summary['finished']} of {len(runs)} finished, "
                     f"{summary['falls']} falls")
        fig.savefig(args.out.with_suffix(".png"), dpi=100, bbox_inches="tight")
    except ImportError:
        pass
    print(json.dumps(summary, indent=1))
    return 0 if summary["finished"] == len(runs) and summary["falls"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
