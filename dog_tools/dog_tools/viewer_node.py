"""dog-view: a Foxglove WebSocket server (foxglove-sdk) with the dog's 3D scene, its topics for plots, and its attitude."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from functools import partial

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float32, Float64MultiArray, String

from dog_common.attitude import quat_to_rpy
from dog_common.flags import add_dataclass_flags
from dog_common.robots import get_robot
from dog_common.ros_common import (DESCRIPTION_QOS, JointAngles, MessageDiagnostics, MessageGuard, deserialize,
                                   float64_array, odometry, read_imu, run_node)

from .bag import message_definition
from .node_config import ViewConfig
from .scene import DogScene

FORWARDED = {"joint_states": JointState, "imu": Imu, "odom": Odometry, "reward": Float32, "reward_terms": Float64MultiArray,
             "joint_targets": Float64MultiArray, "joint_efforts": Float64MultiArray}
"""The dog's topics passed to the WebSocket as they are (CDR with their .msg schemas)."""
ATTITUDE_SCHEMA = {"type": "object", "properties": {
    "roll_rad": {"type": "number"}, "pitch_rad": {"type": "number"}, "yaw_rad": {"type": "number"},
    "forward_speed_mps": {"type": "number"}, "height_m": {"type": "number"}, "sim_time_s": {"type": "number"}}}


class ViewerNode(Node):
    """Forwards the dog's topics to a Foxglove WebSocket server and adds the 3D scene and an attitude channel."""

    def __init__(self, config: ViewConfig, **kwargs) -> None:
        import foxglove

        super().__init__("dog_view", **kwargs)
        self.config = config
        self.done = False
        ns = config.namespace.rstrip("/")
        self.fox = foxglove.Context()
        try:
            self.server = foxglove.start_server(name="bionic dog", host=config.host, port=config.port, context=self.fox)
        except Exception as exc:  # the SDK raises its own error type when the address is taken or invalid
            raise ValueError(f"cannot serve on {config.host}:{config.port} ({exc})") from None
        self.scene = DogScene(robot=config.robot)
        self.scene_channel = foxglove.channels.SceneUpdateChannel(f"{ns}/scene", context=self.fox)
        self.attitude_channel = foxglove.Channel(f"{ns}/attitude", schema=ATTITUDE_SCHEMA, context=self.fox)
        self.tf_channel = foxglove.channels.FrameTransformsChannel("/tf", context=self.fox)
        self.channels = {}
        self.guard = MessageGuard(self)
        self._joint_angles = JointAngles(get_robot(config.robot).joint_names)
        stream_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                                durability=DurabilityPolicy.VOLATILE)
        for name, cls in FORWARDED.items():
            self._forward(f"{ns}/{name}", cls, stream_qos)
        self._forward(f"{ns}/robot_description", String, DESCRIPTION_QOS)
        self.diagnostics = MessageDiagnostics(self, self.guard, config.diagnostics_period_s)
        self._latest = {}
        """Odometry: (sec, nanosec, [x, y, z, qx, qy, qz, qw, vx, ...]); JointState: the angles in the robot's order."""
        self.scenes_sent = 0
        self._next_scene = time.monotonic()
        self._next_terrain = self._next_scene
        self.get_logger().info(f"Foxglove WebSocket server on ws://{config.host}:{self.server.port}")

    def _forward(self, topic: str, cls, qos) -> None:
        import foxglove

        type_name = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
        schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())
        self.channels[topic] = foxglove.Channel(topic, message_encoding="cdr", schema=schema, context=self.fox)
        self.guard.subscribe(cls, topic, partial(self._on_message, topic, cls), qos, raw_handler=True)

    def _on_message(self, topic: str, cls, data: bytes) -> None:
        # Forwarded as it came, but only once it is known to deserialize: a client would fail on the rest.
        values = self._read(cls, data)
        self.channels[topic].log(data, log_time=time.time_ns())
        if cls in (Odometry, JointState):
            self._latest[cls] = values

    def _read(self, cls, data: bytes):
        """What the scene takes of a message (checked), or the message; MessageRejected when unusable."""
        if cls is JointState:
            return self._joint_angles.read(data)
        if cls is Odometry:
            return odometry(data)
        if cls is Imu:
            return read_imu(data) or deserialize(data, Imu)
        if cls is Float64MultiArray:
            return float64_array(data)
        return deserialize(data, cls)

    @property
    def port(self) -> int:
        return self.server.port

    def poll(self) -> float:
        """Send the scene and the attitude when due; returns the seconds until the next update."""
        now = time.monotonic()
        if now >= self._next_scene:
            self._next_scene = now + 1.0 / self.config.scene_hz
            terrain = now >= self._next_terrain
            if terrain:
                self._next_terrain = now + self.config.terrain_period_s
            self.send_scene(terrain)
        return max(0.0, min(self._next_scene - time.monotonic(), self.diagnostics.poll(now)))

    def send_scene(self, terrain: bool) -> None:
        """One scene update from the newest odometry and joint states (the home stance until they come)."""
        stamp_ns = time.time_ns()
        if Odometry in self._latest and JointState in self._latest:
            sec, nanosec, odom = self._latest[Odometry]
            x, y, z, qx, qy, qz, qw, forward_mps = (float(v) for v in odom[:8])
            norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            wxyz = (qw / norm, qx / norm, qy / norm, qz / norm)
            self.scene.set_state((x, y, z), wxyz, self._latest[JointState])
            roll, pitch, yaw = quat_to_rpy(*wxyz)
            # The odometry's twist is in its child frame (the torso), as REP 105 has it: x is forward.
            self.attitude_channel.log({
                "roll_rad": roll, "pitch_rad": pitch, "yaw_rad": yaw, "forward_speed_mps": forward_mps, "height_m": z,
                "sim_time_s": sec + nanosec * 1e-9}, log_time=stamp_ns)
        self.scene_channel.log(self.scene.update(stamp_ns, terrain=terrain), log_time=stamp_ns)
        self.tf_channel.log(self.scene.frame_transforms(stamp_ns), log_time=stamp_ns)
        self.scenes_sent += 1

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dog-view", description=__doc__)
    add_dataclass_flags(parser, ViewConfig)
    args = parser.parse_args(argv)
    try:
        config = ViewConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(ViewConfig)})
    except ValueError as exc:
        print(f"dog-view: {exc}", file=sys.stderr)
        return 2
    return run_node("dog-view", lambda: ViewerNode(config))


if __name__ == "__main__":
    sys.exit(main())
