"""ROS helpers every node shares: QoS profiles, message vectors, parameter declaration, diagnostics, the Jazzy main()."""

from __future__ import annotations

import array
import os
import signal
import struct
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .params import ParamSpec

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""joint_states, imu, odom: reliable so that lockstep loses no state; best-effort subscribers match it too."""
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""joint_efforts, joint_targets: reliable, only the newest command matters."""
EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""reward, reward_terms: reliable with a deep queue so that a learner misses no period."""
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""/clock: newest only; rclpy's best-effort time source matches it."""
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
"""/diagnostics: as diagnostic_updater publishes it."""
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""robot_description: latched as robot_state_publisher does, so a subscriber that joins later still gets it."""
CMD_VEL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)
"""cmd_vel subscriptions: newest only; best effort, so that both reliable (ros2 topic pub, teleop, Nav2) and
best-effort publishers match."""
DIAGNOSTICS_TOPIC = "/diagnostics"
HARDWARE_ID = "bionic_dog"
FASTDDS_PROFILES = Path(__file__).resolve().parent / "dds" / "fastdds_profiles.xml"
"""Fast DDS participant profile of the nodes: announcements every 0.1 s, so late joiners discover them quickly."""


def dds_environment(environ=os.environ) -> None:
    """Defaults for DDS that a user's own settings override: localhost discovery, the nodes' Fast DDS profile."""
    environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_PROFILES))


def as_doubles(values: np.ndarray) -> array.array:
    """A float64 numpy vector as the array.array rclpy stores double sequences in (no per-element checks)."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def as_vector(data) -> np.ndarray:
    """A message's double sequence as a float64 numpy array (no copy when it is an array.array)."""
    if isinstance(data, array.array) and data.typecode == "d":
        return np.frombuffer(data, dtype=np.float64)
    return np.asarray(data, dtype=np.float64)


CDR_LE = b"\x00\x01"
"""Encapsulation of little-endian plain CDR (XCDR1), as Fast DDS and Cyclone DDS serialize ROS messages."""
_HEADER = struct.Struct("<iII")
"""std_msgs/Header at the start of a CDR message: stamp.sec, stamp.nanosec, then frame_id's length (with its NUL)."""
_COUNT = struct.Struct("<I")


def _aligned(offset: int, size: int) -> int:
    """`offset` in a serialized message moved on to a multiple of `size` (CDR aligns from after the encapsulation)."""
    return offset + (-(offset - 4) % size)


def cdr_string_sequence(strings) -> tuple[int, list[tuple[int, bytes]]]:
    """A sequence<string> in little-endian CDR from a 4-aligned offset: its length and its [(offset, bytes)] runs."""
    # The runs leave the alignment padding out: a serializer may leave those bytes uninitialised.
    runs = [[0, _COUNT.pack(len(strings))]]
    length = 4
    for text in strings:
        pad = -length % 4
        raw = text.encode() + b"\0"
        if pad:
            runs.append([length + pad, b""])
        runs[-1][1] += _COUNT.pack(len(raw)) + raw
        length += pad + 4 + len(raw)
    return length, [(offset, bytes(run)) for offset, run in runs]


class JointStateReader:
    """Stamp, positions and velocities of a serialized sensor_msgs/JointState naming `names`, not deserialized."""

    def __init__(self, names) -> None:
        self.n = len(names)
        self._names_length, self._names = cdr_string_sequence(names)

    def read(self, data: bytes):
        """(sec, nanosec, positions, velocities), views into `data`; None for any other layout (deserialize it then)."""
        if not data.startswith(CDR_LE) or len(data) < 16:
            return None
        sec, nanosec, frame_len = _HEADER.unpack_from(data, 4)
        at = _aligned(16 + frame_len, 4)
        for offset, run in self._names:
            if not data.startswith(run, at + offset):
                return None
        at = _aligned(at + self._names_length, 4)
        n, size = self.n, 8 * self.n
        if len(data) < at + 4 or _COUNT.unpack_from(data, at)[0] != n:
            return None
        positions = _aligned(at + 4, 8)
        at = positions + size
        if len(data) < at + 4 or _COUNT.unpack_from(data, at)[0] != n:
            return None
        velocities = _aligned(at + 4, 8)
        if len(data) < velocities + size:
            return None
        return (sec, nanosec, np.frombuffer(data, np.float64, n, positions),
                np.frombuffer(data, np.float64, n, velocities))


_IMU_DOUBLES = 4 + 9 + 3 + 9 + 3 + 9
_IMU_WXYZ_GYRO = np.array([3, 0, 1, 2, 13, 14, 15])
"""Orientation as w, x, y, z and the angular velocity, among an Imu's doubles (orientation is stored x, y, z, w)."""


def read_imu(data: bytes):
    """(sec, nanosec, [w, x, y, z, wx, wy, wz]) of a serialized sensor_msgs/Imu; None for any other layout."""
    if not data.startswith(CDR_LE) or len(data) < 16:
        return None
    sec, nanosec, frame_len = _HEADER.unpack_from(data, 4)
    at = _aligned(16 + frame_len, 8)
    if len(data) < at + 8 * _IMU_DOUBLES:
        return None
    return sec, nanosec, np.frombuffer(data, np.float64, _IMU_DOUBLES, at)[_IMU_WXYZ_GYRO]


def declare_parameters(node: Node, specs: list[ParamSpec]) -> dict:
    """Declare every spec with its description; return {name: value}.

    A spec whose field takes one value or a list (e.g. per-joint gains) is dynamically typed, so that a double
    and a double array are both accepted from a parameter file and from `ros2 param set`.
    """
    values = {}
    for spec in specs:
        descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                                         dynamic_typing=spec.scalar_or_list)
        values.update(parameter_values([node.declare_parameter(spec.name, spec.default, descriptor)]))
    return values


def parameter_values(params) -> dict:
    """{name: value} of rclpy Parameters, with arrays as lists."""
    values = {}
    for p in params:
        value = p.value
        if isinstance(value, (array.array, np.ndarray)):
            value = list(value)
        values[p.name] = value
    return values


def diagnostic_status(name: str, level: int, message: str, values: dict) -> DiagnosticStatus:
    """One DiagnosticStatus; `level` is 0 (OK), 1 (WARN) or 2 (ERROR), values are shown as strings."""
    status = DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id=HARDWARE_ID)
    status.values = [KeyValue(key=k, value=f"{v:.4g}" if isinstance(v, float) else str(v)) for k, v in values.items()]
    return status


def diagnostic_array(node: Node, *statuses: DiagnosticStatus) -> DiagnosticArray:
    """A DiagnosticArray stamped with the node's clock."""
    msg = DiagnosticArray(status=list(statuses))
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


class ResubscribingSubscription:
    """A subscription made anew when it hears nothing for `after_s` wall seconds while its topic has a publisher.

    A node respawned beside running ones can come up with a reader that discovery never matches to the publisher
    it should hear; a new reader is matched afresh. The topic's own publishers resend (the sim publishes every step,
    and resends in lockstep), so silence with a publisher in the graph is such a reader, not a quiet topic.
    """

    def __init__(self, node: Node, msg_type, topic: str, callback, qos, after_s: float, **kwargs) -> None:
        def heard(msg) -> None:
            self.heard = True
            callback(msg)

        self.node, self.after_s = node, after_s
        self._create = lambda: node.create_subscription(msg_type, topic, heard, qos, **kwargs)
        self.subscription = self._create()
        self.heard = False
        self.silent_since_s = time.monotonic()
        self.recreated = 0
        """Times the subscription was made anew."""

    def check(self, now_s: float) -> bool:
        """Make the subscription anew if it is due (see the class); whether it was."""
        if self.heard:
            self.heard, self.silent_since_s = False, now_s
            return False
        if self.after_s <= 0 or now_s - self.silent_since_s < self.after_s:
            return False
        self.silent_since_s = now_s
        topic = self.subscription.topic_name
        publishers = self.node.count_publishers(topic)
        if publishers == 0:
            return False
        matched = self.subscription.get_publisher_count()
        self.node.destroy_subscription(self.subscription)
        self.subscription = self._create()
        self.recreated += 1
        self.node.get_logger().warning(f"no {topic} for {self.after_s} s though {publishers} publisher(s) are in the "
                                       f"graph ({matched} matched to this node): subscribed anew")
        return True


def make_executor(kind: str, context=None):
    """The executor `kind` names (events or single), for driving with spin_once."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


class _StopFlag:
    """Set by SIGINT/SIGTERM; the spin loop ends at the next turn, with the context still valid."""

    def __init__(self) -> None:
        self.signal = None

    def __call__(self, signum, _frame) -> None:
        self.signal = signum


def run_node(name: str, make_node, on_exit=None, args=None) -> int:
    """Jazzy main(): init, spin `make_node()` with spin_once until a signal or `node.done`, exit 0 on Ctrl-C/SIGTERM, 2 on bad parameters.

    rclpy's own signal handler would shut the context down while a callback may be publishing (a traceback on
    Ctrl-C); here a signal only ends the loop, and the node is destroyed before the context is shut down.
    """
    dds_environment()
    stop = _StopFlag()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = None
    code = 0
    try:
        node = make_node()
        executor = make_executor(node.config.executor)
        executor.add_node(node)
        while stop.signal is None and rclpy.ok() and not getattr(node, "done", False):
            executor.spin_once(timeout_sec=min(node.poll(), 0.1))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        code = 2
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        try:
            if node is not None:
                if on_exit is not None:
                    on_exit(node)
                if executor is not None:
                    executor.remove_node(node)
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            # Restored whatever happens: an ignored SIGINT would be inherited by every process started later.
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    return code


def take_cmd_vel(logger, command_input, msg) -> None:
    """Hand a geometry_msgs/Twist to `command_input` (dog_common.command.CommandInput), logging rejections and clamps."""
    from .command import InvalidCommand

    try:
        command = command_input.receive(msg.linear.x, msg.angular.z, time.perf_counter())
    except InvalidCommand as exc:
        logger.warning(f"rejected cmd_vel: {exc}; the previous command stays ({command_input.rejected} rejected so far)",
                       throttle_duration_sec=1.0)
        return
    if command != (msg.linear.x, msg.angular.z):
        limits = command_input.limits
        logger.warning(f"cmd_vel clamped to {command.forward_mps:.2f} m/s, {command.yaw_rate_radps:+.2f} rad/s (linear.x in "
                       f"[0, {limits.max_forward_mps}], angular.z within ±{limits.max_yaw_rate_radps}; "
                       f"{command_input.clamped} clamped so far)", throttle_duration_sec=1.0)
