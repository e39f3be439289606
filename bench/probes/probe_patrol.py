"""Patrol over DDS in realtime: run_dog.sh --command beside dog-patrol (a 4 m square, twice), watched from /dog/odom.

Reports whether the patrol finished, the distance from the start at its end, the falls (the sim's own flags), the
wall time, and writes the path to bench/results/patrol_<policy>.json (and a plot, .png beside it).
Run: .venv/bin/python bench/probes/probe_patrol.py [--policy steering_bound|steering|command|PATH] [--timeout-s 240]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from stack_harness import Watcher, kill_all, run_dog, stack_env, start, unique_namespace  # noqa: E402

RESULTS = ROOT / "bench" / "results"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="", help="run_dog.sh --policy (default: its --command default)")
    parser.add_argument("--timeout-s", type=float, default=240.0)
    parser.add_argument("--out", type=Path, default=None, help="default: bench/results/patrol_<policy>.json")
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = RESULTS / f"patrol_{Path(args.policy).stem if args.policy else 'steering_bound'}.json"
    env, ns = stack_env(), unique_namespace()
    logs = Path("/tmp") / f"patrol_{ns}"
    logs.mkdir(exist_ok=True)
    extra = ["--policy", args.policy] if args.policy else []
    dog = run_dog(env, ns, logs / "run_dog.log", "--command", *extra)
    watcher = Watcher(env, ns)
    patrol = None
    try:
        if not watcher.spin_until(lambda: len(watcher.odom) > 10 and watcher.targets_wall > 0, 60.0):
            raise RuntimeError((logs / "run_dog.log").read_text()[-2000:])
        watcher.spin(1.0)
        patrol = start([str(Path(sys.executable).with_name("dog-patrol")), "--ros-args", "-r", f"__ns:=/{ns}"], env,
                       logs / "patrol.log")
        t0 = time.perf_counter()
        first = len(watcher.odom)
        watcher.spin_until(lambda: patrol.poll() is not None, args.timeout_s)
        wall = time.perf_counter() - t0
        finished = patrol.poll() == 0
        path = [(o[1], o[2], o[3]) for o in watcher.odom[first:]]
        start_xy = path[0][1:]
        end = path[-1][1:]
        log = (logs / "patrol.log").read_text()
        result = {"policy": args.policy or "steering_bound", "finished": finished, "wall_s": round(wall, 1),
                  "falls": watcher.falls, "episodes_in_odom": watcher.odom_episode,
                  "end_from_start_m": round(math.hypot(end[0] - start_xy[0], end[1] - start_xy[1]), 3),
                  "patrol_log": [line for line in log.splitlines() if "lap" in line or "done" in line],
                  "path_sim_s_x_y": [[round(v, 3) for v in p] for p in path[::20]]}
    finally:
        kill_all([patrol])
        watcher.close()
        kill_all([dog])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        xy = [(p[1], p[2]) for p in result["path_sim_s_x_y"]]
        fig, ax = plt.subplots(figsize=(5, 5))
        ax.plot(*zip(*xy), lw=1)
        sx, sy = xy[0]
        ax.plot([sx, sx + 4, sx + 4, sx, sx], [sy, sy, sy + 4, sy + 4, sy], "k--", lw=0.8)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"patrol, {result['policy']}: falls {result['falls']}, end {result['end_from_start_m']} m")
        fig.savefig(args.out.with_suffix(".png"), dpi=100, bbox_inches="tight")
    except ImportError:
        pass
    print(json.dumps({k: v for k, v in result.items() if k != "path_sim_s_x_y"}, indent=1))
    return 0 if result["finished"] and result["falls"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
