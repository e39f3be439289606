"""What the dqn_decision node costs in realtime: CPU per wall second of each node, and how fast a new one starts.

Per source tree (--tree, default this checkout; e.g. a `git worktree add /tmp/old HEAD` of an older commit) and
round: sim_bridge and joint_executor start in realtime (as ros_ws/config/dog.yaml), then dqn_decision (shipped
policy) as its own process, in an own DDS domain with localhost discovery over UDP (as bench_realtime_stress.py).
Measured: the wall seconds from the decision node's process start to its "... mode" log line (imports and set-up)
and to the first joint_targets a watcher receives, and the node's CPU seconds until then; then, over --seconds, the
CPU seconds per wall second of each node (utime + stime from /proc/PID/stat) and the targets whose step is not a
decision step (a late decision: the node took that state late, or never); then --restarts SIGKILLs of the decision
node, each followed by a fresh one, timed as the first. Trees alternate round by round, so that load from elsewhere
falls on both alike. --hogs adds one CPU-bound process per core throughout.
Also, per tree: the wall time of `python -c "import dqn_decision.node"` (median of 3), and the CPU time per physics
step of the node's state callbacks (one imu and one joint_states, decisions included), fed serialized states of a
walk directly (no DDS); a tree whose node takes typed messages is charged their deserialization, as the executor
does it for such subscriptions.
Run: .venv/bin/python bench/probes/probe_decision_cpu.py --tree /tmp/old --tree . [--rounds 2] [--hogs]
"""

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
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from stack_harness import cpu_hogs, kill_all, stack_env, start, unique_namespace  # noqa: E402

from dog_common.ros_common import dds_environment  # noqa: E402

PACKAGES = ("sim_bridge", "joint_executor", "dqn_decision")
TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """utime + stime of process `pid` in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def tree_env(tree: Path) -> dict:
    """A fresh DDS domain whose node processes import the three packages from `tree`."""
    env = stack_env()
    env["PYTHONPATH"] = os.pathsep.join(str(tree / p) for p in PACKAGES)
    return env


def import_seconds(tree: Path) -> float:
    """Median wall time of a process that only imports dqn_decision.node from `tree`."""
    env = tree_env(tree)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import dqn_decision.node"], env=env, check=True, cwd="/")
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def callback_cost(steps: int) -> dict:
    """Seconds per physics step of DecisionNode's imu + joint_states callbacks, fed serialized states in order."""
    import numpy as np
    import rclpy
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu, JointState

    from dqn_decision.node import DecisionNode
    from dog_common.robots import BIONIC_DOG as robot
    from dog_common.params import step_to_stamp

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = DecisionNode(context=context)
    raw = {sub.topic_name.rsplit("/", 1)[-1]: sub.raw for sub in node.subscriptions}
    rng = np.random.default_rng(0)
    js, imu = JointState(name=list(robot.joint_names)), Imu()
    imu.header.frame_id = "imu"
    states = []
    for step in range(steps):
        sec, nanosec = step_to_stamp(step)
        js.header.stamp.sec = imu.header.stamp.sec = sec
        js.header.stamp.nanosec = imu.header.stamp.nanosec = nanosec
        js.position = (robot.joint_limits_and_home()[2] + rng.normal(0, 0.05, robot.num_joints)).tolist()
        js.velocity = rng.normal(0, 1.0, robot.num_joints).tolist()
        js.effort = rng.normal(0, 10.0, robot.num_joints).tolist()
        imu.orientation.w, imu.orientation.x, imu.orientation.y, imu.orientation.z = 1.0, *rng.normal(0, 0.02, 3)
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = rng.normal(0, 0.3, 3)
        states.append((serialize_message(imu), serialize_message(js)))
    typed_imu, typed_js = not raw["imu"], not raw["joint_states"]
    t0 = time.process_time()
    for imu_bytes, js_bytes in states:
        node._on_imu(deserialize_message(imu_bytes, Imu) if typed_imu else imu_bytes)
        node._on_joint_states(deserialize_message(js_bytes, JointState) if typed_js else js_bytes)
    seconds = (time.process_time() - t0) / steps
    result = {"us_per_step": round(seconds * 1e6, 1), "decisions": node.decisions, "raw": raw}
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return result


def tree_callback_cost(tree: Path, steps: int = 20000) -> dict:
    """callback_cost in a process that imports the packages from `tree` (best of 3)."""
    runs = []
    for _ in range(3):
        out = subprocess.run([sys.executable, __file__, "--callbacks", str(steps)], env=tree_env(tree), cwd="/",
                             check=True, capture_output=True, text=True).stdout
        runs.append(json.loads(out.strip().splitlines()[-1]))
    return min(runs, key=lambda r: r["us_per_step"])


class Watcher:
    """Counts joint_targets (and those of a step that is not a decision step: the node missed that state, or took it
    late) and falls in reward_terms."""

    def __init__(self, env: dict, namespace: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from joint_executor.node_config import ExecutorNodeConfig
        from dog_common.ros_common import COMMAND_QOS, EVENT_QOS, STATE_QOS
        from dog_common.params import decision_steps

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = Node("cpu_probe", namespace=namespace, context=self.context)
        self.targets = 0
        self.off_grid = 0
        self.period = decision_steps(ExecutorNodeConfig().decision_period_s)
        self.targets_wall = 0.0
        self.falls = 0
        self.node.create_subscription(Float64MultiArray, "joint_targets", self._on_targets, COMMAND_QOS)
        self.node.create_subscription(Float64MultiArray, "reward_terms", self._on_terms, EVENT_QOS)
        self.states = 0
        self._states = self.node.create_subscription(JointState, "joint_states", self._on_states, STATE_QOS, raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_targets(self, msg) -> None:
        self.targets += 1
        self.off_grid += int(msg.layout.data_offset % self.period != 0)
        self.targets_wall = time.perf_counter()

    def _on_states(self, _data: bytes) -> None:
        self.states += 1

    def sim_running(self, timeout_s: float) -> bool:
        """Wait for the sim's joint_states, then stop receiving them."""
        ok = self.spin_until(lambda: self.states > 0, timeout_s)
        self.node.destroy_subscription(self._states)
        return ok

    def _on_terms(self, msg) -> None:
        self.falls += int(msg.data[5] > 0.5)

    def spin_until(self, done, timeout_s: float) -> bool:
        deadline = time.perf_counter() + timeout_s
        while time.perf_counter() < deadline and not done():
            self.executor.spin_once(timeout_sec=0.02)
        return bool(done())

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


class DecisionProcess:
    """A dqn_decision process whose log is read in a thread, noting when its set-up is done."""

    def __init__(self, env: dict, namespace: str) -> None:
        self.started = time.perf_counter()
        self.path = env["PYTHONPATH"]
        self.ready = None
        self.log: list[str] = []
        self.proc = start([sys.executable, "-m", "dqn_decision.node", "--ros-args", "-r", f"__ns:=/{namespace}"], env)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            if self.ready is None and " mode, " in line:
                self.ready = time.perf_counter()
            self.log.append(line)

    def timed_start(self, watcher: Watcher, timeout_s: float = 30.0) -> tuple[float, float, float]:
        """Wall s from the process start to the set-up log line and to the first joint_targets; CPU s until then."""
        if not watcher.spin_until(lambda: watcher.targets_wall > self.started, timeout_s):
            raise RuntimeError(f"no targets from the decision node of {self.path}:\n" + "".join(self.log[-30:]))
        first, cpu = watcher.targets_wall - self.started, cpu_seconds(self.proc.pid)
        watcher.spin_until(lambda: self.ready is not None, 5.0)
        return (float("nan") if self.ready is None else self.ready - self.started), first, cpu


def run_round(tree: Path, seconds: float, restarts: int, logs: Path) -> dict:
    env, ns = tree_env(tree), unique_namespace()
    sim = start([sys.executable, "-m", "sim_bridge.node", "--ros-args", "-r", f"__ns:=/{ns}", "-p", "mode:=realtime",
                 "-p", "status_period_s:=0.0"], env, logs / f"{ns}_sim_bridge.log")
    executor = start([sys.executable, "-m", "joint_executor.node", "--ros-args", "-r", f"__ns:=/{ns}",
                      "-p", "mode:=realtime"], env, logs / f"{ns}_joint_executor.log")
    watcher = Watcher(env, ns)
    decisions: list[DecisionProcess] = []
    try:
        # The sim and executor are up before the decision node starts, as after a respawn.
        if not watcher.sim_running(60.0):
            raise RuntimeError("the sim published no joint_states")
        watcher.spin_until(lambda: False, 1.0)
        starts = []
        decisions.append(DecisionProcess(env, ns))
        starts.append(decisions[-1].timed_start(watcher))
        watcher.spin_until(lambda: False, 2.0)
        pids = {"sim_bridge": sim.pid, "joint_executor": executor.pid, "dqn_decision": decisions[-1].proc.pid}
        before = {name: cpu_seconds(pid) for name, pid in pids.items()}
        t0, targets0, off_grid0 = time.perf_counter(), watcher.targets, watcher.off_grid
        watcher.spin_until(lambda: False, seconds)
        wall = time.perf_counter() - t0
        cpu = {name: round((cpu_seconds(pid) - before[name]) / wall, 3) for name, pid in pids.items()}
        targets_hz = (watcher.targets - targets0) / wall
        off_grid = watcher.off_grid - off_grid0
        for _ in range(restarts):
            decisions[-1].proc.send_signal(signal.SIGKILL)
            decisions[-1].proc.wait(timeout=10)
            watcher.spin_until(lambda: False, 1.0)
            decisions.append(DecisionProcess(env, ns))
            starts.append(decisions[-1].timed_start(watcher))
            watcher.spin_until(lambda: False, 1.0)
        return {"tree": str(tree), "cpu_per_wall_s": cpu, "targets_hz": round(targets_hz, 1), "off_grid": off_grid,
                "falls": watcher.falls,
                "ready_s": [round(s[0], 3) for s in starts], "first_targets_s": [round(s[1], 3) for s in starts],
                "start_cpu_s": [round(s[2], 3) for s in starts]}
    finally:
        watcher.close()
        kill_all([sim, executor] + [d.proc for d in decisions])


def summary(trees, imports: dict, callbacks: dict, results: list[dict]) -> str:
    """The results per tree as a markdown table."""
    rows = ["| tree | import dqn_decision.node (s) | callbacks (µs CPU / step) | CPU per wall s: sim_bridge "
            "| joint_executor | dqn_decision | targets/s | off-grid targets | falls | set-up done (s, median) "
            "| first targets (s, median / max) | CPU s to first targets (median) | starts |", "|---" * 13 + "|"]
    for tree in trees:
        mine = [r for r in results if r["tree"] == str(tree)]
        cpu = {n: statistics.mean(r["cpu_per_wall_s"][n] for r in mine) for n in PACKAGES}
        ready, first, start_cpu = ([s for r in mine for s in r[key]]
                                   for key in ("ready_s", "first_targets_s", "start_cpu_s"))
        rows.append(f"| {tree} | {imports[str(tree)]:.3f} | {callbacks[str(tree)]['us_per_step']:.1f} "
                    f"| {cpu['sim_bridge']:.3f} | {cpu['joint_executor']:.3f} | {cpu['dqn_decision']:.3f} "
                    f"| {statistics.mean(r['targets_hz'] for r in mine):.1f} | {sum(r['off_grid'] for r in mine)} "
                    f"| {sum(r['falls'] for r in mine)} "
                    f"| {statistics.median(ready):.2f} | {statistics.median(first):.2f} / {max(first):.2f} "
                    f"| {statistics.median(start_cpu):.2f} | {len(first)} |")
    return "\n".join(rows)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", action="append", type=Path, help="source tree (repeatable); default this checkout")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--restarts", type=int, default=5)
    parser.add_argument("--hogs", action="store_true", help="one CPU-bound process per core throughout")
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument("--callbacks", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.callbacks:
        print(json.dumps(callback_cost(args.callbacks)))
        return 0
    dds_environment()
    trees = [t.resolve() for t in (args.tree or [ROOT])]
    imports = {str(t): round(import_seconds(t), 3) for t in trees}
    callbacks = {str(t): tree_callback_cost(t) for t in trees}
    hogs = cpu_hogs(os.cpu_count() or 2, 3600.0) if args.hogs else []
    results = []
    logs = Path(tempfile.mkdtemp(prefix="probe_decision_cpu_"))
    try:
        for r in range(args.rounds):
            for tree in trees:
                res = run_round(tree, args.seconds, args.restarts, logs)
                res["round"] = r
                print(json.dumps(res), flush=True)
                results.append(res)
    finally:
        kill_all(hogs)
        print(f"node logs: {logs}")
    print(f"\n{platform.node()}, {os.cpu_count()} cores, hogs: {bool(args.hogs)}, {args.seconds:g} s CPU windows, "
          f"{args.rounds} round(s)\n")
    print(summary(trees, imports, callbacks, results))
    if args.json:
        data = {"imports": imports, "callbacks": callbacks, "hogs": args.hogs, "rounds": results}
        args.json.write_text(json.dumps(data, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
