"""Fresh starts of `run_dog.sh` in realtime: does the dog fall in its first episode?

Each start is a new stack in its own DDS domain and namespace, stopped after `--seconds` of wall time from the sim's
"the realtime clock runs" line; falls and slipped steps are read from the sim's log. `--watcher-at S` also starts the
tests' watcher node (tests/stack_harness.py: reward_terms, joint_targets, odom and /diagnostics, read in Python) S
seconds after the clock runs (negative: before the stack starts). Run:
.venv/bin/python bench/probes/probe_startup.py [--starts 20] [--seconds 10] [--policy shipped] [--watcher-at S]
    [--params FILE] [--hogs N]
"""

import argparse
import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

from stack_harness import Watcher, cpu_hogs, kill_all, run_dog, stack_env, unique_namespace  # noqa: E402

STATUS = re.compile(r"episode (\d+) t=\s*([\d.]+) s .* rtf=(\S+)\s+slipped=(\d+)")


def wait_for(path: Path, text: str, timeout_s: float) -> bool:
    deadline = time.perf_counter() + timeout_s
    while time.perf_counter() < deadline:
        if path.exists() and text in path.read_text():
            return True
        time.sleep(0.02)
    return False


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--policy", default="shipped")
    parser.add_argument("--watcher-at", type=float, default=None)
    parser.add_argument("--params", default="", help="a parameter file for run_dog.sh instead of the bundled one")
    parser.add_argument("--hogs", type=int, default=0, help="CPU-bound processes beside the stack")
    parser.add_argument("--log-dir", default="/tmp/probe_startup")
    args = parser.parse_args()
    Path(args.log_dir).mkdir(parents=True, exist_ok=True)
    fell_starts = []
    for i in range(args.starts):
        env, ns = stack_env(), unique_namespace()
        log = Path(args.log_dir) / f"start_{i}.log"
        hogs = cpu_hogs(args.hogs, args.seconds + 60.0) if args.hogs else []
        watcher = Watcher(env, ns) if args.watcher_at is not None and args.watcher_at < 0 else None
        dog = run_dog(env, ns, log, "--policy", args.policy, *(["--params", args.params] if args.params else []))
        try:
            if not wait_for(log, "the realtime clock runs", 60.0):
                print(f"start {i}: the clock never ran", flush=True)
                continue
            start = time.perf_counter()
            while time.perf_counter() - start < args.seconds:
                if watcher is None and args.watcher_at is not None and time.perf_counter() - start >= args.watcher_at:
                    watcher = Watcher(env, ns)
                if watcher is not None:
                    watcher.spin(0.05)
                else:
                    time.sleep(0.05)
            text = log.read_text()
            ended = re.findall(r"episode (\d+) ended \((fell[^)]*)\) at t=\s*([\d.]+) s", text)
            slips = [(int(e), float(t), int(s)) for e, t, _, s in STATUS.findall(text)]
            joined = "joined an episode under way" in text
            print(f"start {i}: {'FELL ' + str(ended) if ended else 'no fall'}; decision node joined late: {joined}; "
                  f"slipped steps {slips[-1][2] if slips else 0}", flush=True)
            if ended:
                fell_starts.append((i, ended))
        finally:
            if watcher is not None:
                watcher.close()
            kill_all([dog, *hogs])
    print(f"{args.starts} starts, policy {args.policy}, params {args.params or 'bundled'}, watcher at {args.watcher_at}, {args.hogs} hogs: "
          f"{len(fell_starts)} with a fall within {args.seconds} s: {fell_starts}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
