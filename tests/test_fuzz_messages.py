"""Property tests (hypothesis) of every node's message handlers, called as the executor calls them: each subscription's
callback with the message's bytes. Random bytes, valid CDR cut short, extended or with bytes changed, wrong lengths,
NaN/inf and huge values, reordered, missing, extra and repeated joint names: the callback never raises, and it counts
exactly the messages that are not a usable one (a few hundred cases per handler in make test, 10,000 in make fuzz).
The readers that take values straight from the bytes agree with the deserializer wherever they answer."""

from __future__ import annotations

import math
import struct
from functools import partial

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from dog_common.params import step_to_stamp
from dog_common.robots import BIONIC_DOG as robot
from test_ros_harness import next_domain_id, unique_namespace

pytestmark = pytest.mark.fuzz

NAMES = robot.joint_names
SPECIAL = (math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -0.0)
values = st.one_of(st.floats(-3.0, 3.0), st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True))
"""Doubles: mostly plausible, often not finite or huge."""
plausible = st.floats(-1.0, 1.0)
text = st.text(max_size=12)


def _msgs():
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float32, Float64MultiArray, MultiArrayDimension, String

    return Twist, Odometry, Imu, JointState, Float32, Float64MultiArray, MultiArrayDimension, String


def serialize(msg) -> bytes:
    from rclpy.serialization import serialize_message

    return serialize_message(msg)


def deserializes(data: bytes, msg_type):
    """The message, when `data` is a whole serialized `msg_type` (the deserializer takes it and no field runs past
    the end; see test_the_cdr_walk_agrees_with_the_deserializer); else None."""
    from rclpy.serialization import deserialize_message

    from dog_common.ros_common import cdr_complete

    if cdr_complete(data, msg_type) is False:
        return None
    try:
        return deserialize_message(data, msg_type)
    except RuntimeError:
        return None


# --------------------------------------------------------------------- message strategies
@st.composite
def joint_state_names(draw):
    """The robot's names in order (often), another order, some missing, extra or repeated."""
    kind = draw(st.sampled_from(["order", "order", "permuted", "missing", "extra", "repeated", "text"]))
    names = list(NAMES)
    if kind == "permuted":
        names = draw(st.permutations(names))
    elif kind == "missing":
        names = draw(st.permutations(names))[:draw(st.integers(0, len(names) - 1))]
    elif kind == "extra":
        names = draw(st.permutations(names + draw(st.lists(text, min_size=1, max_size=3))))
    elif kind == "repeated":
        names = draw(st.permutations(names + [draw(st.sampled_from(names))]))
    elif kind == "text":
        names = draw(st.lists(text, max_size=14))
    return list(names)


@st.composite
def joint_states(draw):
    """A serialized JointState: names as above, arrays of the names' length or another, values plausible or not."""
    _, _, _, JointState, *_ = _msgs()
    names = draw(joint_state_names())

    def array():
        n = draw(st.one_of(st.just(len(names)), st.just(len(names)), st.integers(0, 14)))
        return draw(st.lists(st.one_of(plausible, plausible, values), min_size=n, max_size=n))

    msg = JointState(name=names, position=array(), velocity=array(), effort=array())
    msg.header.stamp.sec = draw(st.one_of(st.integers(0, 100), st.integers(-2**31, 2**31 - 1)))
    msg.header.stamp.nanosec = draw(st.integers(0, 999_999_999))
    msg.header.frame_id = draw(text)
    return serialize(msg)


@st.composite
def imus(draw):
    _, _, Imu, *_ = _msgs()
    msg = Imu()
    msg.header.stamp.sec = draw(st.integers(0, 100))
    msg.header.frame_id = draw(text)
    o, w = msg.orientation, msg.angular_velocity
    if draw(st.booleans()):
        q = np.array(draw(st.lists(plausible, min_size=4, max_size=4))) + [1.0, 0, 0, 0]
        o.w, o.x, o.y, o.z = (q / np.linalg.norm(q)).tolist()
    else:
        o.w, o.x, o.y, o.z = draw(st.lists(values, min_size=4, max_size=4))
    w.x, w.y, w.z = draw(st.lists(st.one_of(plausible, values), min_size=3, max_size=3))
    msg.linear_acceleration.z = draw(values)
    return serialize(msg)


@st.composite
def odometries(draw):
    _, Odometry, *_ = _msgs()
    msg = Odometry()
    msg.header.stamp.sec = draw(st.integers(0, 100))
    msg.header.frame_id, msg.child_frame_id = draw(text), draw(text)
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = draw(st.lists(st.one_of(plausible, values), min_size=3, max_size=3))
    if draw(st.booleans()):
        q = np.array(draw(st.lists(plausible, min_size=4, max_size=4))) + [1.0, 0, 0, 0]
        o.w, o.x, o.y, o.z = (q / np.linalg.norm(q)).tolist()
    else:
        o.w, o.x, o.y, o.z = draw(st.lists(values, min_size=4, max_size=4))
    msg.twist.twist.linear.x = draw(st.one_of(plausible, values))
    msg.twist.twist.angular.z = draw(values)
    msg.pose.covariance = draw(st.lists(values, min_size=36, max_size=36))
    return serialize(msg)


@st.composite
def float64_arrays(draw, plausible_values=plausible):
    *_, Float64MultiArray, MultiArrayDimension, _ = _msgs()
    n = draw(st.one_of(st.just(12), st.just(7), st.integers(0, 14)))
    msg = Float64MultiArray(data=draw(st.lists(st.one_of(plausible_values, plausible_values, values), min_size=n, max_size=n)))
    msg.layout.dim = [MultiArrayDimension(label=draw(text), size=draw(st.integers(0, 2**32 - 1)), stride=n)
                      for _ in range(draw(st.integers(0, 2)))]
    msg.layout.data_offset = draw(st.integers(0, 2**32 - 1))
    return serialize(msg)


@st.composite
def twists(draw):
    Twist, *_ = _msgs()
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = draw(st.lists(st.one_of(plausible, values), min_size=3, max_size=3))
    return serialize(msg)


@st.composite
def damaged(draw, valid):
    """Any of: random bytes (with or without a CDR header), a valid message cut short, extended, or with bytes changed."""
    kind = draw(st.sampled_from(["random", "cdr", "cut", "extended", "changed", "valid"]))
    if kind == "random":
        return draw(st.binary(max_size=400))
    if kind == "cdr":
        return b"\x00\x01\x00\x00" + draw(st.binary(max_size=400))
    data = draw(valid)
    if kind == "cut":
        return data[:draw(st.integers(0, len(data)))]
    if kind == "extended":
        return data + draw(st.binary(min_size=1, max_size=64))
    if kind == "changed":
        out = bytearray(data)
        for _ in range(draw(st.integers(1, 4))):
            at = draw(st.integers(0, len(out) - 1))
            out[at] = draw(st.sampled_from([0, 1, 0x7F, 0x80, 0xFF, draw(st.integers(0, 255))]))
        return bytes(out)
    return data


# --------------------------------------------------------------------- what a usable message is
def _finite_sum(*arrays) -> bool:
    return math.isfinite(float(sum(np.asarray(a, dtype=np.float64).sum() for a in arrays)))


def _joint_values(*arrays) -> bool:
    """Finite, with a root sum of squares of at most 1e6 (ros_common.JOINT_VALUE_LIMIT)."""
    arrays = [np.asarray(a, dtype=np.float64) for a in arrays]
    return all(np.all(np.isfinite(a)) for a in arrays) and sum(float(a @ a) for a in arrays) <= 1e12


def _stamped(stamp) -> bool:
    from dog_common.params import stamp_to_step

    return stamp.nanosec < 1_000_000_000 and 0 <= stamp_to_step(stamp.sec, stamp.nanosec) < 2**32


def usable_joint_state(data: bytes, need_velocities: bool = True) -> bool:
    """A JointState naming each of its joints once, the robot's among them, with one value per name and usable values
    (with velocities: a stamp of a step too)."""
    msg = deserializes(data, _msgs()[3])
    if msg is None or len(set(msg.name)) != len(msg.name) or not set(NAMES) <= set(msg.name):
        return False
    if need_velocities and not _stamped(msg.header.stamp):
        return False
    index = [list(msg.name).index(n) for n in NAMES]
    arrays = [msg.position] + ([msg.velocity] if need_velocities else [])
    if any(len(a) != len(msg.name) for a in arrays):
        return False
    return _joint_values(*(np.asarray(a)[index] for a in arrays))


def usable_imu(data: bytes) -> bool:
    msg = deserializes(data, _msgs()[2])
    if msg is None:
        return False
    o, w = msg.orientation, msg.angular_velocity
    q = np.array([o.w, o.x, o.y, o.z])
    return bool(np.all(np.isfinite([*q, w.x, w.y, w.z])) and 0.25 < q @ q < 2.25 and _joint_values([w.x, w.y, w.z])
                and _stamped(msg.header.stamp))


def usable_odometry(data: bytes) -> bool:
    msg = deserializes(data, _msgs()[1])
    if msg is None:
        return False
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    pose = np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w, msg.twist.twist.linear.x])
    return bool(np.all(np.isfinite(pose)) and np.all(np.abs(pose[:3]) <= 1e6) and 0.5 < np.linalg.norm(pose[3:7]) < 1.5)


def usable_patrol_odometry(data: bytes) -> bool:
    msg = deserializes(data, _msgs()[1])
    if msg is None:
        return False
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    return bool(all(map(math.isfinite, (p.x, p.y, o.w, o.x, o.y, o.z))) and abs(p.x) <= 1e6 and abs(p.y) <= 1e6
                and 0.5 < math.hypot(o.w, o.x, o.y, o.z) < 1.5)


def usable_array(data: bytes, n: int, check=_finite_sum) -> bool:
    """A Float64MultiArray of `n` values that pass `check` (the 12-vectors: a finite sum, as the PD law's checks have it)."""
    msg = deserializes(data, _msgs()[5])
    return msg is not None and len(msg.data) == n and bool(check(np.asarray(msg.data)))


def usable_twist(data: bytes) -> bool:
    msg = deserializes(data, _msgs()[0])
    return msg is not None and math.isfinite(msg.linear.x) and math.isfinite(msg.angular.z)


def deserializable(msg_type):
    return lambda data: deserializes(data, msg_type) is not None


# --------------------------------------------------------------------- the nodes
@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    """Every node of the stack and the tools in one private context, not spun: the tests call their callbacks."""
    import rclpy
    from rclpy.parameter import Parameter

    from dog_learning.train_node import TrainingDecisionNode
    from dog_tools.record_node import RecordConfig, RecorderNode
    from dog_tools.viewer_node import ViewConfig, ViewerNode
    from dqn_decision.node import DecisionNode
    from dqn_decision.patrol_node import PatrolNode
    from joint_executor.node import JointExecutorNode
    from sim_bridge.node import SimBridgeNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    made = {}

    def make(name, cls, *args, **params):
        made[name] = cls(*args, namespace=unique_namespace(), context=context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        return made[name]

    try:
        make("sim", SimBridgeNode, task="command", status_period_s=0.0)
        make("sim_realtime", SimBridgeNode, mode="realtime", status_period_s=0.0)
        make("executor", JointExecutorNode)
        make("executor_realtime", JointExecutorNode, mode="realtime")
        make("decision", DecisionNode, policy="steering")
        make("decision_shipped", DecisionNode)
        make("train", TrainingDecisionNode, mode="train", train_output_dir=str(tmp_path_factory.mktemp("train")))
        make("patrol", PatrolNode)
        made["viewer"] = ViewerNode(ViewConfig(port=0, namespace="/dog"), context=context)
        made["recorder"] = RecorderNode(RecordConfig(output=str(tmp_path_factory.mktemp("bag") / "bag"), scene_hz=10.0,
                                                     progress_period_s=0.0), context=context)
        made["recorder"].bag.add_topic("/dog/odom", "nav_msgs/msg/Odometry")
        made["recorder"].bag.add_topic("/dog/joint_states", "sensor_msgs/msg/JointState")
        yield made
    finally:
        made.get("recorder") and made["recorder"].close()
        for node in made.values():
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def callback(node, topic: str):
    """What the executor calls with the bytes of each message on `topic` (the node's subscription callback)."""
    found = [s.callback for s in node.subscriptions if s.topic_name.split("/")[-1] == topic.split("/")[-1]]
    assert len(found) == 1, f"{node.get_name()} subscribes {len(found)} times to {topic}"
    return found[0]


def check_handler(node, topic: str, call, data: bytes, usable: bool) -> None:
    """The callback takes `data` without raising and counts it exactly when it is not usable."""
    before = node.guard.topic_total(topic)
    took = call(data)
    counted = node.guard.topic_total(topic) - before
    assert counted == (0 if usable else 1), f"{topic}: {'refused' if counted else 'took'} {data.hex()}"
    assert took is not False or counted == 1


def targets_in_range(node):
    def check(values: np.ndarray) -> bool:
        if not _finite_sum(values):
            return False
        lower, upper = node.lower_rad - node.config.target_tolerance_rad, node.upper_rad + node.config.target_tolerance_rad
        return bool(np.all((values >= lower) & (values <= upper)))

    return check


# --------------------------------------------------------------------- the handlers
@given(damaged(joint_states()))
def test_executor_joint_states(nodes, data):
    for name in ("executor", "executor_realtime"):
        node = nodes[name]
        check_handler(node, "joint_states", callback(node, "joint_states"), data, usable_joint_state(data))
        assert np.all(np.isfinite(node._efforts))


@given(damaged(float64_arrays(plausible_values=st.floats(-0.5, 1.5))))
def test_executor_joint_targets(nodes, data):
    node = nodes["executor"]
    check_handler(node, "joint_targets", callback(node, "joint_targets"), data, usable_array(data, 12, targets_in_range(node)))
    assert np.all(np.isfinite(node.targets_rad))


@given(damaged(float64_arrays(plausible_values=st.floats(-50.0, 50.0))))
def test_sim_joint_efforts(nodes, data):
    for name in ("sim", "sim_realtime"):
        node = nodes[name]
        check_handler(node, "joint_efforts", callback(node, "joint_efforts"), data, usable_array(data, 12))
        assert np.all(np.isfinite(node.physics.applied_efforts_nm))


@given(damaged(twists()))
def test_sim_cmd_vel(nodes, data):
    for name in ("sim", "sim_realtime"):
        node = nodes[name]
        check_handler(node, "cmd_vel", callback(node, "cmd_vel"), data, usable_twist(data))
        command = node.command_input.command
        assert math.isfinite(command.forward_mps) and math.isfinite(command.yaw_rate_radps)


@st.composite
def period_commands(draw):
    from geometry_msgs.msg import TwistStamped

    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = step_to_stamp(draw(st.one_of(
        st.integers(0, 100).map(lambda k: 25 * k), st.integers(-10, 3000))))
    msg.twist.linear.x, msg.twist.angular.z = draw(st.lists(st.one_of(plausible, values), min_size=2, max_size=2))
    return serialize(msg)


def usable_period_command(data: bytes) -> bool:
    from geometry_msgs.msg import TwistStamped

    from dog_common.params import stamp_to_step

    msg = deserializes(data, TwistStamped)
    return (msg is not None and math.isfinite(msg.twist.linear.x) and math.isfinite(msg.twist.angular.z)
            and _stamped(msg.header.stamp) and stamp_to_step(msg.header.stamp.sec, msg.header.stamp.nanosec) % 25 == 0)


@given(damaged(period_commands()))
def test_decision_period_command(nodes, data):
    for name in ("decision", "decision_shipped"):
        node = nodes[name]
        check_handler(node, "period_command", callback(node, "period_command"), data, usable_period_command(data))
        assert all(math.isfinite(c.forward_mps) and math.isfinite(c.yaw_rate_radps) for c in node._commands.values())


@given(st.lists(st.tuples(st.sampled_from(["joint_states", "imu"]),
                          st.one_of(damaged(joint_states()), damaged(imus()))), min_size=1, max_size=6))
def test_decision_joint_states_and_imu(nodes, messages):
    for name in ("decision", "decision_shipped", "train"):
        node = nodes[name]
        for topic, data in messages:
            usable = usable_joint_state(data) if topic == "joint_states" else usable_imu(data)
            check_handler(node, topic, callback(node, topic), data, usable)
        assert np.all(np.isfinite(node.targets_now))


@given(damaged(float64_arrays()))
def test_train_reward_terms(nodes, data):
    node = nodes["train"]
    check_handler(node, "reward_terms", callback(node, "reward_terms"), data,
                  usable_array(data, 7, lambda v: np.all(np.isfinite(v))))


@given(damaged(odometries()))
def test_patrol_odom(nodes, data):
    node = nodes["patrol"]
    check_handler(node, "odom", callback(node, "odom"), data, usable_patrol_odometry(data))
    sent = []
    node._pub.publish = sent.append
    try:
        node._tick()
    finally:
        del node._pub.publish
    assert all(math.isfinite(m.linear.x) and math.isfinite(m.angular.z) for m in sent), "the pursuit of a usable pose"


def viewed(topic: str):
    """(strategy of valid messages, what the viewer finds usable) for one forwarded topic."""
    Twist, Odometry, Imu, JointState, Float32, Float64MultiArray, MultiArrayDimension, String = _msgs()
    return {"joint_states": (joint_states(), lambda data: usable_joint_state(data, need_velocities=False)),
            "imu": (imus(), deserializable(Imu)), "odom": (odometries(), usable_odometry),
            "reward": (st.builds(lambda v: serialize(Float32(data=v)), values), deserializable(Float32)),
            "reward_terms": (float64_arrays(), deserializable(Float64MultiArray)),
            "joint_targets": (float64_arrays(), deserializable(Float64MultiArray)),
            "joint_efforts": (float64_arrays(), deserializable(Float64MultiArray)),
            "robot_description": (st.builds(lambda t: serialize(String(data=t)), text), deserializable(String))}[topic]


@pytest.mark.parametrize("topic", ["joint_states", "imu", "odom", "reward", "reward_terms", "joint_targets",
                                   "joint_efforts", "robot_description"])
@given(data=st.data())
def test_viewer(nodes, topic, data):
    node = nodes["viewer"]
    strategy, usable = viewed(topic)
    raw = data.draw(damaged(strategy))
    check_handler(node, f"/dog/{topic}", callback(node, f"/dog/{topic}"), raw, usable(raw))
    node.send_scene(terrain=False)


def usable_scene_input(topic: str, data: bytes) -> bool:
    """What dog-record's scene draws (dog_tools.scene's joint_positions and odometry_pose)."""
    if topic == "joint_states":
        msg = deserializes(data, _msgs()[3])
        if msg is None or len(set(msg.name)) != len(msg.name) or not set(NAMES) <= set(msg.name):
            return False
        return len(msg.position) == len(msg.name) and bool(np.all(np.isfinite([msg.position[list(msg.name).index(n)]
                                                                                 for n in NAMES])))
    msg = deserializes(data, _msgs()[1])
    if msg is None:
        return False
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    pose = np.array([p.x, p.y, p.z, o.w, o.x, o.y, o.z])
    return bool(np.all(np.isfinite(pose)) and 0.5 < np.linalg.norm(pose[3:]) < 1.5)


@pytest.mark.parametrize("topic", ["odom", "joint_states"])
@given(data=st.data())
def test_recorder_scene_inputs(nodes, topic, data):
    """dog-record records every message as it came; its scene draws the usable ones and counts those it cannot draw."""
    node = nodes["recorder"]
    other = "joint_states" if topic == "odom" else "odom"
    node._on_message(f"/dog/{other}", _samples_for_scene()[other])
    raw = data.draw(damaged(odometries() if topic == "odom" else joint_states()))
    written, scenes, errors = node.bag.stats.messages, node.scenes_written, node.scene_errors
    node._on_message(f"/dog/{topic}", raw)  # its subscription callback (raw, as it records)
    node.write_scene()
    assert node.bag.stats.messages >= written + 1, "the recorder records every message, usable or not"
    if usable_scene_input(topic, raw):
        assert (node.scenes_written, node.scene_errors) == (scenes + 1, errors), raw.hex()
    else:
        assert (node.scenes_written, node.scene_errors) == (scenes, errors + 1), raw.hex()


def _samples_for_scene() -> dict[str, bytes]:
    _, Odometry, _, JointState, *_ = _msgs()
    odom = Odometry()
    odom.pose.pose.orientation.w = 1.0
    return {"odom": serialize(odom), "joint_states": serialize(JointState(name=list(NAMES), position=[0.1] * 12,
                                                                          velocity=[0.0] * 12))}


# --------------------------------------------------------------------- the readers and the CDR walk
@pytest.mark.parametrize("kind", ["JointState", "Imu", "Odometry", "Float64MultiArray", "Twist", "String"])
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])  # capfd is read afresh in each case
@given(data=st.data())
def test_the_cdr_walk_agrees_with_the_deserializer(capfd, kind, data):
    """Bytes the walk takes deserialize; bytes it refuses do not, or deserialize only because the deserializer let a
    nested sequence that runs past the end go (it says so on stderr and returns a partly filled message)."""
    from rclpy.serialization import deserialize_message

    from dog_common.ros_common import cdr_complete

    Twist, Odometry, Imu, JointState, Float32, Float64MultiArray, MultiArrayDimension, String = _msgs()
    msg_type = {"JointState": JointState, "Imu": Imu, "Odometry": Odometry, "Float64MultiArray": Float64MultiArray,
                "Twist": Twist, "String": String}[kind]
    valid = {"JointState": joint_states(), "Imu": imus(), "Odometry": odometries(), "Float64MultiArray": float64_arrays(),
             "Twist": twists(), "String": st.builds(lambda s: serialize(String(data=s)), text)}[kind]
    raw = data.draw(damaged(valid))
    walked = cdr_complete(raw, msg_type)
    capfd.readouterr()
    try:
        deserialize_message(raw, msg_type)
        ok = True
    except RuntimeError:
        ok = False
    said = capfd.readouterr().err
    if walked is None:
        assume(False)
    assert walked == ok or (not walked and "sequence size exceeds remaining buffer" in said), raw.hex()


@given(damaged(odometries()))
def test_read_odom_gives_what_deserialization_gives(data):
    from dog_common.ros_common import read_odom

    fast = read_odom(data)
    assume(fast is not None)
    msg = deserializes(data, _msgs()[1])
    assert msg is not None, "read_odom took bytes that are not an Odometry"
    p, o, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    want = [p.x, p.y, p.z, o.x, o.y, o.z, o.w, t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z]
    assert (fast[0], fast[1]) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
    np.testing.assert_array_equal(fast[2], want)


@given(damaged(float64_arrays()))
def test_read_float64_array_gives_what_deserialization_gives(data):
    from dog_common.ros_common import read_float64_array

    fast = read_float64_array(data)
    assume(fast is not None)
    msg = deserializes(data, _msgs()[5])
    assert msg is not None, "read_float64_array took bytes that are not a Float64MultiArray"
    assert fast[0] == msg.layout.data_offset
    np.testing.assert_array_equal(fast[1], np.asarray(msg.data))


@given(damaged(joint_states()), damaged(imus()))
def test_joint_state_and_imu_readers_give_what_deserialization_gives(js, imu):
    from dog_common.ros_common import JointStateReader, read_imu

    fast = JointStateReader(NAMES).read(js)
    if fast is not None:
        msg = deserializes(js, _msgs()[3])
        assert msg is not None and tuple(msg.name) == NAMES
        assert (fast[0], fast[1]) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
        np.testing.assert_array_equal(fast[2], np.asarray(msg.position))
        np.testing.assert_array_equal(fast[3], np.asarray(msg.velocity))
    fast = read_imu(imu)
    if fast is not None:
        msg = deserializes(imu, _msgs()[2])
        assert msg is not None
        o, w = msg.orientation, msg.angular_velocity
        np.testing.assert_array_equal(fast[2], [o.w, o.x, o.y, o.z, w.x, w.y, w.z])


def test_a_hostile_sequence_length_is_refused_before_the_deserializer_allocates_it(capfd):
    """A Float64MultiArray claiming 65535 dimensions followed by 12 doubles: the deserializer says so on stderr and
    returns the 12 doubles with data_offset 0, which look like valid targets of step 0."""
    from rclpy.serialization import deserialize_message

    from dog_common.ros_common import MessageRejected, deserialize, float64_array

    Float64MultiArray = _msgs()[5]
    home = robot.joint_limits_and_home()[2]
    data = b"\x00\x01\x00\x00" + struct.pack("<II", 0xFFFF, 12) + home.tobytes()
    capfd.readouterr()
    msg = deserialize_message(data, Float64MultiArray)
    assert list(msg.data) == home.tolist() and msg.layout.data_offset == 0 and not msg.layout.dim
    assert "sequence size exceeds remaining buffer" in capfd.readouterr().err
    for read in (partial(deserialize, msg_type=Float64MultiArray), float64_array):
        with pytest.raises(MessageRejected) as exc:
            read(data)
        assert exc.value.reason == "undeserializable"
    assert capfd.readouterr().err == "", "refused before the deserializer saw it"
