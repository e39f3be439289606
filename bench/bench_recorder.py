"""Recorder overhead: the nodes with and without dog-record (realtime and lockstep, interleaved), and the bag's reward periods."""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_ros import RESULTS, ROOT, start_nodes, stop_nodes

PERIOD_STEPS = 25


def start_recorder(bag: Path, domain_id: int, nice: int) -> subprocess.Popen:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen([sys.executable, "-m", "dog_tools.record_node", "--output", str(bag), "--progress-period-s", "0",
                             "--nice", str(nice)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def clock_rate(domain_id: int, warmup_s: float, window_s: float) -> dict:
    """Sim seconds per wall second over `window_s` from /clock, summing its advances (an episode reset restarts it)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = Node("bench_probe", context=context)
    state = {"last": None, "advance_s": 0.0, "resets": 0, "count": False}

    def on_clock(msg) -> None:
        t = msg.clock.sec + msg.clock.nanosec * 1e-9
        if state["last"] is not None and state["count"]:
            if t >= state["last"]:
                state["advance_s"] += t - state["last"]
            else:
                state["resets"] += 1
        state["last"] = t

    node.create_subscription(Clock, "/clock", on_clock, 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin_for(seconds: float) -> None:
        deadline = time.perf_counter() + seconds
        while time.perf_counter() < deadline:
            executor.spin_once(timeout_sec=0.01)

    try:
        deadline = time.perf_counter() + 60.0
        while state["last"] is None and time.perf_counter() < deadline:
            spin_for(0.1)
        spin_for(warmup_s)
        state["count"], wall0 = True, time.perf_counter()
        spin_for(window_s)
        wall1 = time.perf_counter()
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return {"sim_s": state["advance_s"], "wall_s": wall1 - wall0, "real_time_factor": state["advance_s"] / (wall1 - wall0),
            "episode_resets": state["resets"]}


def bag_check(bag: Path) -> dict:
    """Counts per topic and the reward periods missing from the bag (gaps in reward_terms' step tags)."""
    from dog_tools.bag import BagReader, decoded

    counts: dict[str, int] = {}
    first_ns = last_ns = None
    for m in BagReader(bag).messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
        first_ns = m.log_time_ns if first_ns is None else first_ns
        last_ns = m.log_time_ns
    tags = [int(msg.layout.data_offset) for _, _, msg in decoded(bag, ["/dog/reward_terms"])]
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, _, m in decoded(bag, ["/dog/joint_states"])]
    step_gaps = sum((b - a) // 2_000_000 - 1 for a, b in zip(stamps, stamps[1:]) if b > a + 2_000_000)
    missing = 0
    for a, b in zip(tags, tags[1:]):
        if b > a:  # within an episode; a smaller tag starts the next one
            missing += (b - a) // PERIOD_STEPS - 1
    span_s = (last_ns - first_ns) / 1e9 if counts else 0.0
    return {"counts": counts, "span_s": span_s, "reward_terms_missing_periods": missing,
            "reward_minus_reward_terms": counts.get("/dog/reward", 0) - counts.get("/dog/reward_terms", 0),
            "joint_states_hz": counts.get("/dog/joint_states", 0) / span_s if span_s else 0.0,
            "joint_states_missing_steps": step_gaps}


def run_case(mode: str, record: bool, window_s: float, domain_id: int, bag_dir: Path, nice: int) -> dict:
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        stats_dir = Path(tmp)
        procs = start_nodes(mode, "events", stats_dir, domain_id)
        bag = bag_dir / f"{mode}_{time.time_ns()}" if record else None
        recorder = start_recorder(bag, domain_id, nice) if record else None
        started = time.monotonic()
        try:
            rate = clock_rate(domain_id, warmup_s=3.0, window_s=window_s)
        finally:
            rec_code = rec_cpu_s = None
            if recorder is not None:
                recorder.send_signal(signal.SIGINT)
                _, status, usage = os.wait4(recorder.pid, 0)  # its CPU time: the recorder's own cost, whatever the load
                rec_code, rec_cpu_s = os.waitstatus_to_exitcode(status), usage.ru_utime + usage.ru_stime
                recorder.returncode = rec_code
            codes = stop_nodes(procs)
        sim = json.loads((stats_dir / "sim.json").read_text()) if (stats_dir / "sim.json").exists() else {}
    case = {"mode": mode, "recorder": record, "recorder_nice": nice if record else None, "load_average_1min_at_start": load, **rate, "exit_codes": codes, "slipped_steps": sim.get("dropped_steps"),
            "sim_total_steps": sim.get("total_steps"), "pacing_lateness": sim.get("realtime_lateness")}
    if bag is not None:
        case["recorder_exit_code"] = rec_code
        case["recorder_cpu_s"] = rec_cpu_s
        case["recorder_wall_s"] = time.monotonic() - started
        case["bag"] = bag_check(bag)
        case["bag"]["sim_periods_total"] = (sim.get("total_steps") or 0) // PERIOD_STEPS
    return case


def markdown(results: dict) -> str:
    lines = ["# Recorder overhead (`python bench/bench_recorder.py`)", "",
             f"{results['machine']['cpus']} CPUs; window {results['window_s']:g} s per case, {results['repeats']} "
             f"interleaved repeats, recorder at nice {results['recorder_nice']}; realtime target factor 1.0, lockstep runs "
             "as fast as it can. Load (1 min) includes whatever else the machine ran.", "",
             "| mode | recorder | load (1 min) | real-time factor | slipped steps | joint_states in bag (Hz) | steps missing from joint_states | missing reward periods | recorder CPU (core fraction) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in results["cases"]:
        bag = c.get("bag", {})
        lines.append(f"| {c['mode']} | {'on' if c['recorder'] else 'off'} | {c['load_average_1min_at_start']:.2f} | {c['real_time_factor']:.3f} | {c['slipped_steps']} | "
                     f"{bag.get('joint_states_hz', float('nan')):.0f} | {bag.get('joint_states_missing_steps', '-')} | "
                     f"{bag.get('reward_terms_missing_periods', '-')} | "
                     + (f"{c['recorder_cpu_s'] / c['recorder_wall_s']:.2f} |" if c["recorder"] else "- |"))
    lines += [""]
    for mode, s in results["summary"].items():
        lines.append(f"- {mode}: real-time factor without / with the recorder: mean {s['off']:.3f} / {s['on']:.3f} "
                     f"({s['change_percent']:+.1f} %), median {s['off_median']:.3f} / {s['on_median']:.3f} "
                     f"({s['median_change_percent']:+.1f} %).")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--window", type=float, default=20.0, help="measured wall seconds per case")
    parser.add_argument("--repeats", type=int, default=2, help="off/on pairs per mode")
    parser.add_argument("--modes", nargs="+", default=["realtime", "lockstep"], choices=["realtime", "lockstep"])
    parser.add_argument("--nice", type=int, default=10, help="the recorder's --nice")
    args = parser.parse_args(argv)
    domain_id = 1 + os.getpid() % 100
    cases = []
    with tempfile.TemporaryDirectory() as bag_dir:
        for mode in args.modes:
            for _ in range(args.repeats):
                for record in (False, True):
                    print(f"-- {mode}, recorder {'on' if record else 'off'}", flush=True)
                    case = run_case(mode, record, args.window, domain_id, Path(bag_dir), args.nice)
                    cases.append(case)
                    print(json.dumps({k: v for k, v in case.items() if k != "pacing_lateness"}, indent=1), flush=True)
    summary = {}
    for mode in args.modes:
        off = [c["real_time_factor"] for c in cases if c["mode"] == mode and not c["recorder"]]
        on = [c["real_time_factor"] for c in cases if c["mode"] == mode and c["recorder"]]
        summary[mode] = {"off": statistics.mean(off), "on": statistics.mean(on),
                         "change_percent": 100.0 * (statistics.mean(on) / statistics.mean(off) - 1.0),
                         "off_median": statistics.median(off), "on_median": statistics.median(on),
                         "median_change_percent": 100.0 * (statistics.median(on) / statistics.median(off) - 1.0)}
    results = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
                           "load_average_at_end": os.getloadavg()},
               "window_s": args.window, "repeats": args.repeats, "recorder_nice": args.nice, "target": "realtime factor changes by less than 5 %",
               "summary": summary, "cases": cases}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "recorder.json").write_text(json.dumps(results, indent=2) + "\n")
    (RESULTS / "recorder.md").write_text(markdown(results))
    print(markdown(results))
    print(f"wrote {RESULTS / 'recorder.json'} and {RESULTS / 'recorder.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
