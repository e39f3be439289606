"""Helpers for tests and benchmarks of the three nodes as processes: run_dog.sh, a watcher node, load, ros2 calls."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from test_ros_harness import isolated_env, unique_namespace

ROOT = Path(__file__).resolve().parents[1]
RUN_DOG = ROOT / "ros_ws" / "run_dog.sh"
ROS2 = Path(sys.executable).with_name("ros2")
SOAK = os.environ.get("DOG_SOAK", "") not in ("", "0")
"""`make soak`: the long versions (20 kills per mode, 30 + 30 stops, 50 ros2 calls, ...)."""


def soak(short: int, long: int) -> int:
    """How many repetitions a test makes: `long` under `make soak`, else `short`."""
    return long if SOAK else short


def stack_env(udp_only: bool = True) -> dict:
    """Environment for the node processes: own DDS domain, localhost discovery (UDP only: nodes get SIGKILLed)."""
    return isolated_env(udp_only=udp_only)


def _default_sigint() -> None:
    # A test process may hold SIGINT ignored (a run started in the background, a test worker), and bash cannot trap a
    # signal ignored at its start: the Ctrl-C these tests send must reach run_dog.sh as a terminal's would.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args: list[str], env: dict, log: Path | None = None) -> subprocess.Popen:
    """A process in a session of its own (so cleanup can kill it with its children), output to `log` or a pipe."""
    out = open(log, "w") if log is not None else subprocess.PIPE
    return subprocess.Popen(args, env=env, stdout=out, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
                            start_new_session=True, preexec_fn=_default_sigint)


def run_dog(env: dict, namespace: str, log: Path, *args: str) -> subprocess.Popen:
    return start(["bash", str(RUN_DOG), "--namespace", namespace, *args], env, log)


def node(package: str, env: dict, namespace: str, *params: str, log: Path | None = None) -> subprocess.Popen:
    module = "dog_learning.train_node" if package == "dqn_decision" and "mode:=train" in params else f"{package}.node"
    args = [sys.executable, "-m", module, "--ros-args", "-r", f"__ns:=/{namespace}"]
    for p in params:
        args += ["-p", p]
    return start(args, env, log)


def child_pid(parent: subprocess.Popen, package: str) -> int | None:
    """The pid of the `package` node that `parent` (run_dog.sh) runs now."""
    out = subprocess.run(["pgrep", "-P", str(parent.pid), "-f", f"{package}.node"], capture_output=True, text=True).stdout
    pids = [int(p) for p in out.split()]
    return pids[0] if pids else None


def kill_all(procs) -> None:
    for p in procs:
        if p is None:
            continue
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass


def cpu_hogs(n: int, seconds: float) -> list[subprocess.Popen]:
    """`n` CPU-bound processes that stop by themselves after `seconds`."""
    code = f"import time\nend = time.time() + {seconds}\nwhile time.time() < end: pass\n"
    return [subprocess.Popen([sys.executable, "-c", code], start_new_session=True) for _ in range(n)]


def ros2(env: dict, *args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    """One call of the venv's `ros2` (the stand-in, or a real ros2 on PATH) with the test's DDS settings."""
    return subprocess.run([str(ROS2), *args], env=env, capture_output=True, text=True, timeout=timeout)


@dataclass
class Diagnostics:
    level: int
    message: str
    values: dict = field(default_factory=dict)


class Watcher:
    """A node in a private context that records what the running dog publishes: periods, falls, odometry, diagnostics."""

    def __init__(self, env: dict, namespace: str) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from std_msgs.msg import Float64MultiArray

        from dog_common.ros_common import COMMAND_QOS, DIAGNOSTICS_QOS, EVENT_QOS, STATE_QOS

        self.rclpy = rclpy
        self.namespace = namespace
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = Node("watcher", namespace=namespace, context=self.context)
        self.periods = 0
        self.falls = 0
        self.episodes_ended = 0
        self.odom: list[tuple[float, float, float, float, float]] = []
        """(wall s, sim s, x, y, z) of each odometry message."""
        self.diagnostics: Diagnostics | None = None
        """The sim's newest status."""
        self.statuses: dict[str, Diagnostics] = {}
        """Every node's newest status, by status name."""
        self.odom_episode = 0
        """Episodes seen in the odometry (its sim time restarts at 0 on a reset)."""
        self.targets_wall = 0.0
        """Wall time of the newest joint_targets (the decision node is publishing)."""
        self.node.create_subscription(Float64MultiArray, "reward_terms", self._on_terms, EVENT_QOS)
        self.node.create_subscription(Float64MultiArray, "joint_targets", self._on_targets, COMMAND_QOS)
        self.node.create_subscription(Odometry, "odom", self._on_odom, STATE_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, DIAGNOSTICS_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_terms(self, msg) -> None:
        if len(msg.data) < 7:
            return  # not the sim's (tests/test_hostile_messages.py sends such)
        self.periods += 1
        fell, truncated = msg.data[5], msg.data[6]
        self.falls += int(fell > 0.5)
        self.episodes_ended += int(fell > 0.5 or truncated > 0.5)

    def _on_targets(self, _msg) -> None:
        self.targets_wall = time.perf_counter()

    def _on_odom(self, msg) -> None:
        p = msg.pose.pose.position
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if self.odom and stamp < self.odom[-1][1]:
            self.odom_episode += 1
            self.odom.append((time.perf_counter(), stamp, p.x, p.y, p.z))
            return
        if not self.odom or time.perf_counter() - self.odom[-1][0] > 0.01:
            self.odom.append((time.perf_counter(), stamp, p.x, p.y, p.z))

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            diagnostics = Diagnostics(status.level[0], status.message, {kv.key: kv.value for kv in status.values})
            self.statuses[status.name] = diagnostics
            if status.name.startswith(f"/{self.namespace}/sim_bridge"):
                self.diagnostics = diagnostics

    @property
    def x(self) -> float:
        return self.odom[-1][2] if self.odom else 0.0

    @property
    def sim_s(self) -> float:
        return self.odom[-1][1] if self.odom else 0.0

    def diag(self, key: str, default: float = 0.0) -> float:
        if self.diagnostics is None or key not in self.diagnostics.values:
            return default
        value = self.diagnostics.values[key]
        if value in ("True", "False"):
            return float(value == "True")
        return float(value)

    def spin(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def spin_until(self, done, timeout_s: float) -> bool:
        deadline = time.perf_counter() + timeout_s
        while time.perf_counter() < deadline and not done():
            self.executor.spin_once(timeout_sec=0.02)
        return bool(done())

    def walking_again(self, timeout_s: float, distance_m: float = 0.3) -> float | None:
        """Wall seconds from now until a decision node publishes targets again and the dog has then walked `distance_m`.

        None when not within `timeout_s`. (The dog slides on while a hold stops it: distance alone would count that.)
        """
        start = time.perf_counter()
        if not self.spin_until(lambda: self.targets_wall > start + 0.05, timeout_s):
            return None
        x0, episode = self.x, self.odom_episode

        def moved():
            # A new episode restarts x at the origin: measure from there.
            base = x0 if self.odom_episode == episode else 0.0
            return self.x > base + distance_m

        left = timeout_s - (time.perf_counter() - start)
        return time.perf_counter() - start if self.spin_until(moved, left) else None

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


def traceback_lines(text: str) -> list[str]:
    """Lines of a log that show an uncaught exception in a node."""
    return [line for line in text.splitlines() if "Traceback" in line or "Exception in" in line or "Error:" in line]


__all__ = ["ROOT", "RUN_DOG", "SOAK", "Watcher", "child_pid", "cpu_hogs", "kill_all", "node", "ros2", "run_dog",
           "soak", "stack_env", "start", "traceback_lines", "unique_namespace"]
