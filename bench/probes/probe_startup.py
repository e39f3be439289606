"""Fresh starts of `run_dog.sh` in realtime: does the dog fall in the first seconds of its first episode?

Each start is a new stack in its own DDS domain and namespace; a watcher counts the sim's `fell` flags for
`--seconds` of wall time after the first odometry, then the stack is stopped. Run:
.venv/bin/python bench/probes/probe_startup.py [--starts 20] [--seconds 12] [--policy shipped] [--hogs 0]
"""

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

from stack_harness import Watcher, cpu_hogs, kill_all, run_dog, stack_env, unique_namespace  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=12.0)
    parser.add_argument("--policy", default="shipped")
    parser.add_argument("--hogs", type=int, default=0, help="CPU-bound processes beside the stack")
    parser.add_argument("--log-dir", default="/tmp/probe_startup")
    args = parser.parse_args()
    Path(args.log_dir).mkdir(parents=True, exist_ok=True)
    falls, first_fall_s = 0, []
    for i in range(args.starts):
        env, ns = stack_env(), unique_namespace()
        log = Path(args.log_dir) / f"start_{i}.log"
        hogs = cpu_hogs(args.hogs, args.seconds + 30.0) if args.hogs else []
        dog = run_dog(env, ns, log, "--policy", args.policy)
        watcher = Watcher(env, ns)
        try:
            if not watcher.spin_until(lambda: watcher.odom, 60.0):
                print(f"start {i}: no odometry", flush=True)
                continue
            seen = watcher.falls
            watcher.spin_until(lambda: watcher.falls > seen, args.seconds)
            fell = watcher.falls > seen
            falls += fell
            if fell:
                first_fall_s.append(round(watcher.sim_s, 2))
            print(f"start {i}: {'FELL at sim %.2f s' % watcher.sim_s if fell else 'walked'}, x {watcher.x:.2f} m, "
                  f"sim {watcher.sim_s:.1f} s", flush=True)
        finally:
            watcher.close()
            kill_all([dog, *hogs])
    print(f"{args.starts} starts, policy {args.policy}, {args.hogs} hogs: {falls} fell within {args.seconds} s "
          f"(sim times {first_fall_s})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
