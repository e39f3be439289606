"""Run a module as `python -m MODULE ARGS...` would, writing its sys.modules to $DOG_MODULES_OUT on SIGUSR1; and a
probe that gets a decision node to decide."""

import json
import os
import runpy
import signal
import sys
import time
from pathlib import Path

WRAPPER = Path(__file__).resolve()
OURS = ("dog_common", "sim_bridge", "joint_executor", "dog_tools", "dqn_decision", "dog_learning")


def _dump(signum, frame) -> None:
    modules = dict(sys.modules)
    files = {name: getattr(m, "__file__", None) for name, m in modules.items() if name.split(".")[0] in OURS}
    path = os.environ["DOG_MODULES_OUT"]
    with open(path + ".tmp", "w") as f:
        json.dump({"modules": sorted(modules), "files": files}, f)
    # Renamed so that a reader never sees half a dump.
    os.replace(path + ".tmp", path)


def read_dump(path: Path, timeout_s: float) -> dict | None:
    """The dump a process signalled with SIGUSR1 writes to `path`, once there (None after `timeout_s`)."""
    deadline = time.perf_counter() + timeout_s
    while time.perf_counter() < deadline and not path.exists():
        time.sleep(0.01)
    return json.loads(path.read_text()) if path.exists() else None


class StanceProbe:
    """Sends one stance state (imu, then joint_states, at step 0) on NS/ and notes when NS/joint_targets first come."""

    def __init__(self, context, namespace: str) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64MultiArray

        from dog_common.robots import BIONIC_DOG as robot
        from dog_common.ros_common import COMMAND_QOS, STATE_QOS

        self.node = Node("stance_probe", namespace=namespace, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.first_targets: float | None = None
        """time.perf_counter() when the first joint_targets came."""
        self.node.create_subscription(Float64MultiArray, "joint_targets", self._on_targets, COMMAND_QOS)
        self._imu_pub = self.node.create_publisher(Imu, "imu", STATE_QOS)
        self._js_pub = self.node.create_publisher(JointState, "joint_states", STATE_QOS)
        self.imu = Imu()
        self.imu.header.frame_id = "imu"
        self.imu.orientation.w = 1.0
        self.imu.linear_acceleration.z = 9.81
        _, _, home = robot.joint_limits_and_home()
        self.joint_state = JointState(name=list(robot.joint_names), position=[float(v) for v in home],
                                      velocity=[0.0] * robot.num_joints, effort=[0.0] * robot.num_joints)

    def _on_targets(self, msg) -> None:
        if self.first_targets is None:
            self.first_targets = time.perf_counter()

    def send_until_targets(self, proc, timeout_s: float, period_s: float = 0.02) -> bool:
        """Send the state every `period_s` until joint_targets come, `proc` (a Popen) exits or `timeout_s` passes."""
        deadline = time.perf_counter() + timeout_s
        next_send = 0.0
        while self.first_targets is None and time.perf_counter() < deadline and proc.poll() is None:
            now = time.perf_counter()
            if now >= next_send:
                self._imu_pub.publish(self.imu)
                self._js_pub.publish(self.joint_state)
                next_send = now + period_s
            self.executor.spin_once(timeout_sec=0.005)
        return self.first_targets is not None

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()


if __name__ == "__main__":
    signal.signal(signal.SIGUSR1, _dump)
    # As under `python -m`: the working folder first on the path, not this script's.
    sys.path[0] = os.getcwd()
    module, sys.argv = sys.argv[1], sys.argv[1:]
    runpy.run_module(module, run_name="__main__", alter_sys=True)
