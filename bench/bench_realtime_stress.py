"""Realtime stress benchmark: run_dog.sh with the shipped policy under load, DDS newcomers and SIGKILLs.

Conditions (each a fresh run_dog.sh in realtime, `--episodes` episodes of 10 s):
  a  nothing else
  b  one CPU-bound process per core
  c  a fresh DDS participant every 2 s (`ros2 topic echo --once /NS/reward`, `ros2 topic list`, in turn)
  d  b and c together
  e  5 SIGKILLs of the decision node (run_dog.sh respawns it), spread over the run
  f  b, c and e together (what tests/test_realtime_stack.py's under-load test does, for longer)
Per condition: falls (policy, and in the drives' damping state), achieved real-time factor (mean, min over 1 s
windows), slipped steps, the largest effort age applied, restarts, and (e) the seconds from each kill until the
respawned node's targets have the dog walking again (0.3 m; target 5 s). Figures go to bench/results/realtime_stress.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from stack_harness import Watcher, child_pid, cpu_hogs, kill_all, run_dog, stack_env, unique_namespace  # noqa: E402

RESULTS = ROOT / "bench" / "results"
CONDITIONS = {"a": "nothing", "b": "CPU hog per core", "c": "DDS newcomer every 2 s", "d": "b + c",
              "e": "5 SIGKILLs of the decision node", "f": "b + c + e"}
KILLS = 5


def params_file(max_target_age_steps: int | None, workdir: Path) -> list[str]:
    """run_dog.sh arguments for the bundled parameters, with the executor's max_target_age_steps overridden if given."""
    if max_target_age_steps is None:
        return []
    path = workdir / "dog.yaml"
    head = "/**/joint_executor:\n  ros__parameters:\n"
    text = (ROOT / "ros_ws" / "config" / "dog.yaml").read_text()
    if head not in text:
        raise RuntimeError("ros_ws/config/dog.yaml has no joint_executor block to override")
    path.write_text(text.replace(head, f"{head}    max_target_age_steps: {max_target_age_steps}\n"))
    return ["--params", str(path)]


def run_condition(key: str, episodes: int, workdir: Path, max_target_age_steps: int | None = None) -> dict:
    env, ns = stack_env(), unique_namespace()
    log = workdir / f"run_dog_{key}.log"
    dog = run_dog(env, ns, log, "--max-restarts", "100", *params_file(max_target_age_steps, workdir))
    watcher = Watcher(env, ns)
    hogs: list[subprocess.Popen] = []
    cli: subprocess.Popen | None = None
    cli_calls = kills = 0
    walk_again: list[float] = []
    started = time.perf_counter()
    try:
        if not watcher.spin_until(lambda: watcher.periods > 0, 60.0):
            raise RuntimeError(f"condition {key}: the dog did not start: {log.read_text()[-2000:]}")
        wall_limit = episodes * 10.0 * 3 + 60.0
        if key in "bdf":
            hogs = cpu_hogs(os.cpu_count() or 2, wall_limit)
        next_cli = time.perf_counter() + 2.0
        kill_every = episodes / (KILLS + 1)
        t0 = time.perf_counter()
        while watcher.episodes_ended < episodes and time.perf_counter() - t0 < wall_limit:
            watcher.spin(0.05)
            now = time.perf_counter()
            if key in "cdf" and now >= next_cli and (cli is None or cli.poll() is not None):
                args = ["topic", "echo", "--once", f"/{ns}/reward"] if cli_calls % 2 == 0 else ["topic", "list"]
                cli = subprocess.Popen([str(Path(sys.executable).with_name("ros2")), *args], env=env,
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                cli_calls += 1
                next_cli = now + 2.0
            if key in "ef" and kills < KILLS and watcher.episodes_ended >= (kills + 1) * kill_every - 0.5:
                pid = child_pid(dog, "dqn_decision")
                if pid is not None:
                    os.kill(pid, signal.SIGKILL)
                    kills += 1
                    took = watcher.walking_again(30.0)  # the next kill comes after this one's restart
                    walk_again.append(float("nan") if took is None else round(took, 2))
        watcher.spin(1.2)  # one more diagnostics message
        d = watcher.diag
        text = log.read_text()
        return {"condition": key, "what": CONDITIONS[key], "episodes": watcher.episodes_ended, "falls": watcher.falls,
                "falls_in_damping": int(d("damping_falls")), "rtf_mean": d("realtime_factor_mean", float("nan")),
                "rtf_min_1s": d("realtime_factor_min_window", float("nan")), "slipped_steps": int(d("slipped_steps")),
                "max_effort_age_steps": int(d("max_effort_age_steps")), "watchdog_trips": int(d("watchdog_trips")),
                "restarts": text.count("restarted (pid"), "kills": kills, "walking_again_s": walk_again,
                "cli_calls": cli_calls,
                "wall_s": round(time.perf_counter() - started, 1),
                "stale_target_waits": max((int(n) for n in re.findall(r"\((\d+) waits so far\)", text)), default=0),
                "tracebacks": sum("Traceback" in line for line in text.splitlines())}
    finally:
        if cli is not None and cli.poll() is None:
            cli.kill()
        kill_all(hogs)
        watcher.close()
        kill_all([dog])


def markdown(rows: list[dict], cores: int) -> str:
    lines = [f"Realtime stress, shipped policy, `ros_ws/run_dog.sh`, {cores} cores; episodes of 10 s.", "",
             "| condition | episodes | falls | falls in damping | RTF mean | RTF min (1 s) | slipped steps | max effort age (steps) | restarts | stale-target waits (at least) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| ({r['condition']}) {r['what']} | {r['episodes']} | {r['falls']} | {r['falls_in_damping']} | "
                     f"{r['rtf_mean']:.3f} | {r['rtf_min_1s']:.3f} | {r['slipped_steps']} | {r['max_effort_age_steps']} | "
                     f"{r['restarts']} | {r.get('stale_target_waits', '-')} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=30, help="episodes of 10 s per condition (default 30)")
    parser.add_argument("--conditions", default="abcdef", help="which conditions, e.g. 'ac' (default abcdef)")
    parser.add_argument("--max-target-age-steps", type=int, default=None,
                        help="the executor's max_target_age_steps for every condition (default: the bundled parameters')")
    parser.add_argument("--out", type=Path, default=RESULTS / "realtime_stress.json")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for key in args.conditions:
            row = run_condition(key, args.episodes, Path(tmp), args.max_target_age_steps)
            rows.append(row)
            print(json.dumps(row), flush=True)
    cores = os.cpu_count() or 0
    result = {"machine": {"cores": cores, "platform": platform.platform(), "python": platform.python_version()},
              "episodes_per_condition": args.episodes, "max_target_age_steps": args.max_target_age_steps or "bundled",
              "rows": rows,
              "targets": {"falls": 0, "rtf_mean_a_c": ">= 0.9"}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    table = markdown(rows, cores)
    args.out.with_suffix(".md").write_text(table)
    print(table)
    ok = all(r["falls"] - r["falls_in_damping"] == 0 for r in rows)
    ok = ok and all(r["rtf_mean"] >= 0.9 for r in rows if r["condition"] in "ac")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
