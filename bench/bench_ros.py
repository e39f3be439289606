"""ROS 2 benchmark: the three nodes as separate processes; lockstep real-time factor, latencies, realtime pacing."""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"


def start_nodes(mode: str, executor: str, stats_dir: Path, domain_id: int) -> list[subprocess.Popen]:
    """sim_bridge, joint_executor and dqn_decision as three processes on their own DDS domain."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    common = ["-p", f"executor:={executor}"]
    commands = [
        ["sim_bridge", "-p", f"mode:={mode}", "-p", "episode_s:=100000.0", "-p", "status_period_s:=0.0",
         "-p", f"stats_path:={stats_dir / 'sim.json'}"],
        ["joint_executor", "-p", f"mode:={mode}", "-p", f"stats_path:={stats_dir / 'executor.json'}"],
        ["dqn_decision"],
    ]
    procs = []
    for package, *params in commands:
        args = [sys.executable, "-m", f"{package}.node", "--ros-args", *params, *common]
        procs.append(subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT))
    return procs


def stop_nodes(procs: list[subprocess.Popen]) -> list[int]:
    for p in procs:
        p.send_signal(signal.SIGTERM)
    codes = []
    for p in procs:
        try:
            codes.append(p.wait(timeout=5))
        except subprocess.TimeoutExpired:
            p.kill()
            codes.append(p.wait())
    return codes


def clock_rate(domain_id: int, warmup_s: float, window_s: float) -> dict:
    """Sim seconds per wall second over `window_s`, read from /clock by a probe after `warmup_s`."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = Node("bench_probe", context=context)
    latest = {"sim_s": 0.0}
    node.create_subscription(Clock, "/clock", lambda m: latest.__setitem__("sim_s", m.clock.sec + m.clock.nanosec * 1e-9), 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin_for(seconds: float) -> None:
        deadline = time.perf_counter() + seconds
        while time.perf_counter() < deadline:
            executor.spin_once(timeout_sec=0.01)

    try:
        deadline = time.perf_counter() + 60.0
        while latest["sim_s"] <= 0.0 and time.perf_counter() < deadline:
            spin_for(0.1)
        spin_for(warmup_s)
        sim0, wall0 = latest["sim_s"], time.perf_counter()
        spin_for(window_s)
        sim1, wall1 = latest["sim_s"], time.perf_counter()
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return {"sim_s": sim1 - sim0, "wall_s": wall1 - wall0, "real_time_factor": (sim1 - sim0) / (wall1 - wall0)}


def run_case(mode: str, executor: str, window_s: float, domain_id: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        stats_dir = Path(tmp)
        procs = start_nodes(mode, executor, stats_dir, domain_id)
        try:
            rate = clock_rate(domain_id, warmup_s=2.0, window_s=window_s)
        finally:
            codes = stop_nodes(procs)
        sim = json.loads((stats_dir / "sim.json").read_text()) if (stats_dir / "sim.json").exists() else {}
        ex = json.loads((stats_dir / "executor.json").read_text()) if (stats_dir / "executor.json").exists() else {}
    case = {"mode": mode, "executor": executor, **rate, "exit_codes": codes,
            "effort_round_trip": sim.get("round_trip"), "decision_round_trip": sim.get("decision_round_trip"),
            "decision_latency_at_executor": ex.get("decision_latency"), "dropped_steps": sim.get("dropped_steps")}
    if mode == "realtime":
        case["pacing_lateness"] = sim.get("realtime_lateness")
        case["rate_error_percent"] = (rate["real_time_factor"] - 1.0) * 100.0
    return case


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--window", type=float, default=8.0, help="measured wall seconds per case")
    parser.add_argument("--executors", nargs="+", default=["events", "single"], choices=["events", "single"])
    args = parser.parse_args(argv)
    domain_id = 1 + os.getpid() % 100
    cases = []
    for executor in args.executors:
        for mode in ("lockstep", "realtime"):
            print(f"-- {mode}, {executor} executor", flush=True)
            case = run_case(mode, executor, args.window, domain_id)
            cases.append(case)
            print(json.dumps(case, indent=1), flush=True)
    results = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()},
               "physics_rate_hz": 500, "pd_every_step": True,
               "targets": {"lockstep_real_time_factor_min": 2.0, "effort_round_trip_p99_ms_max": 2.0,
                           "decision_latency_p99_ms_max": 5.0},
               "cases": cases}
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / "ros.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
