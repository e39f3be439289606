"""Fresh starts of `run_dog.sh` in realtime: does the dog fall in its first episode?

Each start is a new stack in its own DDS domain and namespace, stopped after `--seconds` of wall time from the sim's
"the realtime clock runs" line; falls and slipped steps are read from the sim's log. `--watcher-at S` also starts a
DDS participant (a node subscribing to reward_terms, joint_targets, odom and /diagnostics) S seconds after the clock
runs, as a test or a `ros2` call beside the stack would (negative: before the stack starts). Run:
.venv/bin/python bench/probes/probe_startup.py [--starts 20] [--seconds 10] [--policy shipped] [--watcher-at S]
    [--watch harness|TOPICS] [--params FILE] [--hogs N]
"""

import argparse
import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

import stack_harness  # noqa: E402
from stack_harness import cpu_hogs, kill_all, run_dog, stack_env, unique_namespace  # noqa: E402

STATUS = re.compile(r"episode (\d+) t=\s*([\d.]+) s .* rtf=(\S+)\s+slipped=(\d+)")


class Watcher:
    """A node in a private context subscribing to some of the dog's topics with the nodes' QoS, spun by spin()."""

    def __init__(self, env: dict, namespace: str, topics: list[str]) -> None:
        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from sim_bridge.ros_common import COMMAND_QOS, EVENT_QOS, STATE_QOS

        kinds = {"odom": (Odometry, STATE_QOS), "joint_states": (JointState, STATE_QOS),
                 "reward_terms": (Float64MultiArray, EVENT_QOS), "joint_targets": (Float64MultiArray, COMMAND_QOS)}
        self.rclpy, self.context = rclpy, rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = Node("watcher", namespace=namespace, context=self.context)
        for topic in topics:
            kind, qos = kinds[topic]
            self.node.create_subscription(kind, topic, lambda _msg: None, qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        deadline = time.perf_counter() + seconds
        while time.perf_counter() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


def make_watcher(env: dict, namespace: str, watch: str):
    if watch == "harness":
        return stack_harness.Watcher(env, namespace)
    return Watcher(env, namespace, [t for t in watch.split(",") if t])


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
    parser.add_argument("--watch", default="harness",
                        help="harness: the tests' Watcher (tests/stack_harness.py: reward_terms, joint_targets, odom and "
                             "/diagnostics, read in Python); or a list of topics (odom, joint_states, reward_terms, "
                             "joint_targets) taken by callbacks that do nothing")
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
        watcher = make_watcher(env, ns, args.watch) if args.watcher_at is not None and args.watcher_at < 0 else None
        dog = run_dog(env, ns, log, "--policy", args.policy, *(["--params", args.params] if args.params else []))
        try:
            if not wait_for(log, "the realtime clock runs", 60.0):
                print(f"start {i}: the clock never ran", flush=True)
                continue
            start = time.perf_counter()
            while time.perf_counter() - start < args.seconds:
                if watcher is None and args.watcher_at is not None and time.perf_counter() - start >= args.watcher_at:
                    watcher = make_watcher(env, ns, args.watch)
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
    print(f"{args.starts} starts, policy {args.policy}, params {args.params or 'bundled'}, watcher at {args.watcher_at} on {args.watch!r}, {args.hogs} hogs: "
          f"{len(fell_starts)} with a fall within {args.seconds} s: {fell_starts}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
