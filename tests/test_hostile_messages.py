"""Messages a stranger sends: malformed serialized messages over DDS kill no node, stop no dog and are counted on
/diagnostics. The bugs one at a time (each of these tests failed before the nodes guarded their subscriptions), then
every subscribed topic flooded while the dog walks: lockstep in one process, and realtime with run_dog.sh, dog-view and
dog-record as processes (100 messages per topic in make test, 1,000 in make soak)."""

from __future__ import annotations

import math
import random
import struct
import sys
import time

import numpy as np

from dog_common.params import step_to_stamp
from dog_common.robots import BIONIC_DOG as robot
from stack_harness import Watcher, kill_all, run_dog, soak, stack_env, start, traceback_lines, unique_namespace
from test_fuzz_messages import deserializes
from test_ros_harness import InProcessDog, next_domain_id

HOME = robot.joint_limits_and_home()[2]


def serialize(msg) -> bytes:
    from rclpy.serialization import serialize_message

    return serialize_message(msg)


def joint_state(step: int = 0, q=HOME, qd=np.zeros(12), names=robot.joint_names, sec: int | None = None) -> bytes:
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(names), position=[float(v) for v in q], velocity=[float(v) for v in qd], effort=[0.0] * len(q))
    msg.header.stamp.sec, msg.header.stamp.nanosec = step_to_stamp(step)
    if sec is not None:
        msg.header.stamp.sec = sec
    return serialize(msg)


def partial_array(values) -> bytes:
    """A Float64MultiArray that claims 65535 dimensions, then `values`: the deserializer gives back the values with
    data_offset 0, as if the message were valid (and prints a line to stderr)."""
    return b"\x00\x01\x00\x00" + struct.pack("<II", 0xFFFF, len(values)) + np.asarray(values, dtype=np.float64).tobytes()


class Stranger:
    """A node in the dog's context (or domain) that publishes raw bytes on any topic, with a QoS every subscriber matches."""

    def __init__(self, context, namespace: str) -> None:
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        self.node = Node("stranger", namespace=namespace, context=context)
        self._qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
        self._latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._pubs = {}
        self.sent: dict[str, int] = {}

    def publish(self, topic: str, msg_type, data: bytes) -> None:
        if topic not in self._pubs:
            qos = self._latched if topic.endswith("robot_description") else self._qos
            self._pubs[topic] = self.node.create_publisher(msg_type, topic, qos)
        self._pubs[topic].publish(data)
        self.sent[topic] = self.sent.get(topic, 0) + 1


class StatusListener:
    """Every node's newest /diagnostics status, by name."""

    def __init__(self, node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from dog_common.ros_common import DIAGNOSTICS_QOS

        self.statuses: dict[str, dict[str, str]] = {}
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on, DIAGNOSTICS_QOS)

    def _on(self, msg) -> None:
        for status in msg.status:
            self.statuses[status.name] = {kv.key: kv.value for kv in status.values}

    def count(self, name_end: str, key: str) -> int:
        values = [v for name, v in self.statuses.items() if name.endswith(name_end)]
        return int(values[0].get(key, 0)) if values else -1


# --------------------------------------------------------------------- the bugs, one at a time
def test_undeserializable_joint_states_and_imu_kill_no_decision_node():
    """What killed the decision node under run_dog.sh (RMWError from its fallback deserialization), now counted."""
    from sensor_msgs.msg import Imu, JointState

    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0}) as dog:
        stranger = Stranger(dog.context, dog.namespace)
        dog.spinner.add_node(stranger.node)
        assert dog.spin_until(lambda: dog.decision.decisions >= 4, 30.0)
        good = joint_state()
        for data in (b"\x00\x01garbage", good[:40], b"", b"\x00\x01\x00\x00" + b"\xff" * 40):
            stranger.publish("joint_states", JointState, data)
            stranger.publish("imu", Imu, data)
            dog.spin(0.05)
        decisions = dog.decision.decisions
        assert dog.spin_until(lambda: dog.decision.decisions > decisions + 8, 30.0), "the decision node goes on deciding"
        guard = dog.decision.guard
        assert guard.by_reason("joint_states") == {"undeserializable": 4} and guard.by_reason("imu") == {"undeserializable": 4}
        assert dog.executor.guard.by_reason("joint_states") == {"undeserializable": 4}
        assert dog.sim.falls == 0


def test_the_decision_node_matches_joint_states_by_name():
    """A JointState in another joint order (values with their names) decides as the one in the robot's order."""
    import rclpy

    from dqn_decision.node import DecisionNode
    from test_decision_node_cost import subscription_callback, _imu
    from test_ros_harness import unique_namespace as namespace

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    nodes = []
    try:
        rng = np.random.default_rng(3)
        order = rng.permutation(12)
        published = []
        for reorder in (False, True):
            node = DecisionNode(namespace=namespace(), context=context)
            nodes.append(node)
            out = []
            node._pub.publish = lambda msg, out=out: out.append((msg.layout.data_offset, np.array(msg.data)))
            on_imu, on_states = subscription_callback(node, "imu"), subscription_callback(node, "joint_states")
            rng = np.random.default_rng(5)
            for step in range(0, 101):
                q, qd = HOME + rng.normal(0, 0.02, 12), rng.normal(0, 0.5, 12)
                on_imu(_imu(step, (1.0, *rng.normal(0, 0.01, 3)), rng.normal(0, 0.1, 3)))
                names = np.array(robot.joint_names)
                on_states(joint_state(step, q[order], qd[order], names[order]) if reorder else joint_state(step, q, qd))
            published.append(out)
            assert node.rejected_states == 0
        assert [s for s, _ in published[0]] == [0, 25, 50, 75, 100]
        assert [s for s, _ in published[1]] == [0, 25, 50, 75, 100], "the reordered states are used"
        for (_, a), (_, b) in zip(*published):
            np.testing.assert_array_equal(a, b)
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_a_stamp_beyond_the_step_tags_kills_no_node():
    """A JointState stamped before the episode (or past 2**32 steps): the decision node looked up an IMU sample it
    never had (KeyError), the executor tagged its answer with a step a uint32 cannot hold (OverflowError)."""
    from sensor_msgs.msg import JointState

    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0}) as dog:
        stranger = Stranger(dog.context, dog.namespace)
        dog.spinner.add_node(stranger.node)
        assert dog.spin_until(lambda: dog.decision.decisions >= 4, 30.0)
        for sec in (-1, -2**31, 2**31 - 1):
            stranger.publish("joint_states", JointState, joint_state(sec=sec))
            dog.spin(0.05)
        decisions = dog.decision.decisions
        assert dog.spin_until(lambda: dog.decision.decisions > decisions + 8, 30.0)
        assert dog.executor.guard.by_reason("joint_states") == {"stamp": 3}
        assert dog.decision.guard.by_reason("joint_states") == {"stamp": 3}
        assert dog.sim.falls == 0
    realtime = {"mode": "realtime", "auto_reset": False, "episode_s": 60.0}
    with InProcessDog(sim=realtime, executor={"mode": "realtime"}, nodes=("sim", "executor"), probe=False) as dog:
        stranger = Stranger(dog.context, dog.namespace)
        dog.spinner.add_node(stranger.node)
        assert dog.spin_until(lambda: dog.executor.efforts_sent > 50, 10.0)
        stranger.publish("joint_states", JointState, joint_state(sec=-1))
        sent = dog.executor.efforts_sent
        assert dog.spin_until(lambda: dog.executor.efforts_sent > sent + 50, 10.0), "the realtime executor answers on"
        assert dog.executor.guard.by_reason("joint_states") == {"stamp": 1}


def test_a_partly_deserialized_message_is_not_taken_as_targets_or_efforts(capfd):
    """The deserializer gives back the 12 doubles after a hostile dimension count as a valid message of step 0: the
    lockstep sim stepped with them, the executor took them as targets."""
    from std_msgs.msg import Float64MultiArray

    with InProcessDog(nodes=("sim", "executor"), probe=False) as dog:  # lockstep, no decision node: the executor holds
        sim, ex = dog.sim, dog.executor
        stranger = Stranger(dog.context, dog.namespace)
        dog.spinner.add_node(stranger.node)
        assert dog.spin_until(lambda: sim.step >= 50, 30.0)
        assert ex.holding
        for _ in range(20):
            stranger.publish("joint_targets", Float64MultiArray, partial_array(HOME + 0.1))
            dog.spin(0.02)
        assert ex.holding and ex.targets_step == -1, "the partial message is no targets"
        assert ex.guard.by_reason("joint_targets") == {"undeserializable": 20}
    with InProcessDog(nodes=("sim",), probe=False) as dog:  # lockstep, no executor: the sim waits for step 0's efforts
        sim = dog.sim
        stranger = Stranger(dog.context, dog.namespace)
        dog.spinner.add_node(stranger.node)
        dog.spin(0.2)
        q0 = sim.physics.joint_positions_rad.copy()
        for _ in range(20):
            stranger.publish("joint_efforts", Float64MultiArray, partial_array(np.full(12, 40.0)))
            dog.spin(0.02)
        assert sim.step == 0, "the partial message does not step the sim"
        assert np.array_equal(sim.physics.joint_positions_rad, q0)
        assert sim.rejected_efforts == 20
    err = capfd.readouterr().err
    assert "sequence size exceeds remaining buffer" not in err, "refused before the deserializer printed a line each"
    assert 1 <= err.count("rejected so far") <= 4, "one warning per topic per second"


def test_the_viewer_and_the_recorder_survive_what_they_cannot_draw(tmp_path):
    """dog-view and dog-record --scene-hz deserialized the newest odom and joint_states when drawing (RMWError)."""
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from dog_tools.record_node import RecordConfig, RecorderNode
    from dog_tools.viewer_node import ViewConfig, ViewerNode

    with InProcessDog(nodes=("sim",), probe=False) as dog:
        ns = "/" + dog.namespace
        viewer = ViewerNode(ViewConfig(port=0, namespace=ns, scene_hz=50.0), context=dog.context)
        recorder = RecorderNode(RecordConfig(output=str(tmp_path / "bag"), namespace=ns, scene_hz=50.0,
                                             progress_period_s=0.0, discovery_period_s=0.05), context=dog.context)
        stranger = Stranger(dog.context, dog.namespace)
        dog.nodes += [viewer, recorder]
        for node in (viewer, recorder, stranger.node):
            dog.spinner.add_node(node)
        try:
            assert dog.spin_until(lambda: viewer.scenes_sent > 2 and ns + "/odom" in recorder.bag.topics
                                  and ns + "/joint_states" in recorder.bag.topics, 20.0)
            garbage = [b"\x00\x01garbage", joint_state()[:50]]

            def send() -> bool:
                data = garbage[stranger.sent.get(ns + "/odom", 0) % 2]
                stranger.publish(ns + "/odom", Odometry, data)
                stranger.publish(ns + "/joint_states", JointState, data)
                dog.spin(0.03)
                return recorder.scene_errors >= 1 and stranger.sent[ns + "/odom"] >= 2

            # Until dog-record's scene has drawn between a stranger's message and the sim's next (a resend in 0.1 s).
            assert dog.spin_until(send, 10.0), "the scenes it could not draw, counted"
            sent, written = viewer.scenes_sent, recorder.scenes_written
            assert dog.spin_until(lambda: viewer.scenes_sent > sent + 3 and recorder.scenes_written > written + 3, 10.0)
            assert viewer.guard.by_reason(ns + "/odom") == {"undeserializable": stranger.sent[ns + "/odom"]}
        finally:
            recorder.close()


def test_a_pose_that_is_no_rotation_does_not_become_the_patrols_start():
    """An odometry orientation that is no rotation (finite, but its yaw NaN) became the start of the patrol's square,
    whose corners were then NaN, whatever odometry came next."""
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry

    from dqn_decision.patrol_node import PatrolNode

    with InProcessDog(nodes=(), probe=False) as dog:
        patrol = PatrolNode(namespace=dog.namespace, context=dog.context)
        stranger = Stranger(dog.context, dog.namespace)
        sent = []
        stranger.node.create_subscription(Twist, "cmd_vel", sent.append, 10)
        dog.nodes.append(patrol)
        for node in (patrol, stranger.node):
            dog.spinner.add_node(node)
        msg = Odometry()
        o = msg.pose.pose.orientation
        o.w, o.x, o.y, o.z = 1e200, -1e200, 1e200, 1e200
        for _ in range(3):
            stranger.publish("odom", Odometry, serialize(msg))
            dog.spin(0.1)
        o.w, o.x, o.y, o.z = 1.0, 0.0, 0.0, 0.0
        msg.header.stamp.sec = 1
        stranger.publish("odom", Odometry, serialize(msg))
        assert dog.spin_until(lambda: sent and sent[-1].linear.x > 0.1, 3.0), [(m.linear.x, m.angular.z) for m in sent]
        assert patrol.start == (0.0, 0.0, 0.0)
        assert all(math.isfinite(m.linear.x) and math.isfinite(m.angular.z) for m in sent)


def test_a_subscription_that_hears_only_refused_messages_is_made_anew():
    """A stranger's garbage kept a deaf reader counted as hearing, so it was never made anew."""
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String

    from dog_common.ros_common import ResubscribingSubscription

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    node = Node("listener", namespace=unique_namespace(), context=context)
    try:
        node.create_publisher(String, "topic", 10)
        sub = ResubscribingSubscription(node, String, "topic", lambda msg: False, 10, 0.5)
        sub.subscription.callback(String(data="refused"))
        assert sub.check(time.monotonic() + 1.0), "refused messages are no sign of hearing: made anew"
        assert sub.recreated == 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


# --------------------------------------------------------------------- floods while the dog walks
def _samples():
    """A valid message of each topic's type (the layouts the sim and the nodes publish)."""
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float32, Float64MultiArray, MultiArrayDimension, String

    array = Float64MultiArray(data=list(HOME))
    array.layout.dim = [MultiArrayDimension(label="joints", size=12, stride=12)]
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = "odom", "base_link"
    odom.pose.pose.orientation.w = 1.0
    imu = Imu()
    imu.header.frame_id = "imu_link"
    imu.orientation.w = 1.0
    from sensor_msgs.msg import JointState

    return {"joint_states": (JointState, joint_state()), "imu": (Imu, serialize(imu)), "odom": (Odometry, serialize(odom)),
            "joint_targets": (Float64MultiArray, serialize(array)), "joint_efforts": (Float64MultiArray, serialize(array)),
            "reward_terms": (Float64MultiArray, serialize(array)), "reward": (Float32, serialize(Float32(data=1.0))),
            "cmd_vel": (Twist, serialize(Twist())), "period_command": (TwistStamped, serialize(TwistStamped())),
            "robot_description": (String, serialize(String(data="<robot/>"))),
            "/clock": (Clock, serialize(Clock()))}


def hostile(topic: str, msg_type, sample: bytes, rng: random.Random) -> bytes:
    """One message that does not deserialize as `msg_type`, or (for the nodes' inputs) holds values no node takes; never
    longer than `sample` (Fast DDS refuses to publish more than a fixed-size type's size)."""
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray

    kind = rng.randrange(6)
    if kind == 0:
        for _ in range(100):
            data = b"\x00\x01\x00\x00" + rng.randbytes(rng.randrange(0, len(sample) - 3))
            if deserializes(data, msg_type) is None:
                return data
    if kind == 1:
        for _ in range(100):
            cut = sample[:rng.randrange(0, len(sample))]
            if deserializes(cut, msg_type) is None:
                return cut
    if kind == 2 and msg_type is Float64MultiArray:
        return partial_array([rng.uniform(-0.1, 0.1) for _ in range(12)])
    if kind == 3:
        if msg_type is JointState:
            return joint_state(names=robot.joint_names[:11] + ("tail",), q=HOME)  # a joint missing
        if msg_type is Float64MultiArray:
            return serialize(Float64MultiArray(data=[0.0] * rng.choice([0, 11, 13])))
    if kind == 4:
        if msg_type is JointState:
            return joint_state(q=np.where(np.arange(12) == rng.randrange(12), math.nan, HOME))
        if msg_type is Imu:
            msg = Imu()
            msg.orientation.w = math.nan
            return serialize(msg)
        if msg_type is Odometry:
            msg = Odometry()
            msg.pose.pose.position.x = math.inf
            return serialize(msg)
        if msg_type is Twist:
            msg = Twist()
            msg.linear.x = math.nan
            return serialize(msg)
        if msg_type is TwistStamped:
            msg = TwistStamped()
            msg.header.stamp.sec, msg.twist.angular.z = 1, math.inf
            return serialize(msg)
        if msg_type is Float64MultiArray:
            return serialize(Float64MultiArray(data=[math.nan] * 12))
    # Lengths the bytes cannot hold (or NaN doubles), right after the CDR header.
    return b"\x00\x01\x00\x00" + b"\xff" * rng.randrange(0, len(sample) - 3)


NODE_TOPICS = {"sim_bridge: simulation": ("joint_efforts", "cmd_vel"), "joint_executor: messages": ("joint_states", "joint_targets"),
               "dqn_decision: messages": ("joint_states", "imu", "period_command"), "patrol: messages": ("odom",)}
"""The nodes' statuses on /diagnostics and the topics whose refused messages each counts."""
VIEWED = ("joint_states", "imu", "odom", "reward", "reward_terms", "joint_targets", "joint_efforts", "robot_description")


def _report(what: str, sent: dict, counts: dict) -> None:
    print(f"{what}: sent {sum(sent.values())} ({', '.join(f'{t} {n}' for t, n in sorted(sent.items()))}); counted "
          + "; ".join(f"{node} {n}" for node, n in sorted(counts.items())))


def test_malformed_messages_on_every_topic_while_walking_lockstep(tmp_path):
    """The patrol walks the dog under the command policy (lockstep: sim, executor, decision, patrol, dog-view and
    dog-record in one process) while a stranger sends malformed messages on every topic they subscribe to."""
    from dog_tools.record_node import RecordConfig, RecorderNode
    from dog_tools.viewer_node import ViewConfig, ViewerNode
    from dqn_decision.patrol_node import PatrolNode
    from rclpy.parameter import Parameter

    per_topic = soak(100, 1000)
    with InProcessDog(sim={"task": "command", "episode_s": 600.0, "auto_reset": False}, decision={"policy": "command"},
                      probe=False) as dog:
        ns = dog.namespace
        patrol = PatrolNode(namespace=ns, context=dog.context, parameter_overrides=[Parameter("laps", value=100)])
        viewer = ViewerNode(ViewConfig(port=0, namespace="/" + ns, diagnostics_period_s=0.5), context=dog.context)
        recorder = RecorderNode(RecordConfig(output=str(tmp_path / "bag"), namespace="/" + ns, scene_hz=5.0,
                                             progress_period_s=0.0, discovery_period_s=0.2), context=dog.context)
        for node in (patrol, viewer, recorder):
            dog.nodes.append(node)
            dog.spinner.add_node(node)
        stranger = Stranger(dog.context, ns)
        dog.spinner.add_node(stranger.node)
        listener = StatusListener(stranger.node)
        try:
            sim = dog.sim
            assert dog.spin_until(lambda: sim.step >= 1000, 120.0)
            rng, samples, track = random.Random(0), _samples(), [sim.physics.torso_position_m[:2].copy()]
            first = sim.step
            for i in range(per_topic):
                # A round on every topic each decision period of sim time (lockstep runs at the machine's pace), at a
                # random moment of the loop: right after a step, the executor's efforts would replace the stranger's
                # in the sim's queue (keep last 1) every time, before the sim takes them.
                assert dog.spin_until(lambda: sim.step >= first + i * sim.steps_per_decision, 30.0), "sim time stopped"
                dog.spin(rng.uniform(0.0, 0.004))
                track.append(sim.physics.torso_position_m[:2].copy())
                for topic, (msg_type, sample) in samples.items():
                    stranger.publish(topic, msg_type, hostile(topic, msg_type, sample, rng))
            # Some of the stranger's messages are dropped by a subscription's queue (depth 1 for commands, 5 for
            # states) before they are taken; those that are taken are counted, on /diagnostics within a period.
            nodes = {"sim_bridge": sim, "joint_executor": dog.executor, "dqn_decision": dog.decision, "patrol": patrol,
                     "/dog_view": viewer}
            assert dog.spin_until(lambda: all(listener.count(f"{name}: messages", "rejected_messages") == node.guard.total
                                              for name, node in nodes.items() if name != "sim_bridge")
                                  and listener.count("sim_bridge: simulation", "rejected_messages") == sim.guard.total, 5.0)
            walked = float(np.linalg.norm(np.diff(track, axis=0), axis=1).sum())
            flood_s = (sim.step - first) * robot.physics_dt_s
            counts = {name: listener.count(name, "rejected_messages") for name in NODE_TOPICS}
            counts["dog_view: messages"] = listener.count("/dog_view: messages", "rejected_messages")
            counts["dog_record: scenes skipped"] = recorder.scene_errors
            _report(f"lockstep, {per_topic} per topic, walked {walked:.2f} m in {flood_s:.1f} sim-s, {sim.falls} falls",
                    stranger.sent, counts)
            # The patrol asks for 0.5 m/s; turning the square's corners, the command policy averages about 0.4.
            assert sim.falls == 0 and walked > 0.25 * flood_s, f"walked {walked:.2f} m in {flood_s:.1f} sim-s, {sim.falls} falls"
            for name, topics in NODE_TOPICS.items():
                node = nodes[name.split(":")[0]]
                for topic in topics:
                    assert node.guard.topic_total(topic) > 0, f"{name}: nothing counted on {topic}"
                    assert node.guard.topic_total(topic) <= stranger.sent[topic]
                assert counts[name] == node.guard.total, f"{name}: /diagnostics has {counts[name]}, the node {node.guard.total}"
            for topic in VIEWED:
                assert viewer.guard.topic_total(f"/{ns}/{topic}") > 0, f"dog-view: nothing counted on {topic}"
            assert counts["dog_view: messages"] == viewer.guard.total
            assert recorder.scene_errors > 0 and recorder.scenes_written > 0
            recorded = {t: r.count for t, r in recorder.bag.topics.items()}
            assert all(recorded[f"/{ns}/{topic}"] >= stranger.sent[topic] for topic in ("odom", "joint_states", "imu")), \
                f"dog-record records every message, the stranger's too: {recorded}"
        finally:
            recorder.close()


def test_malformed_messages_on_every_topic_while_walking_realtime(tmp_path):
    """run_dog.sh --patrol (four processes, realtime), dog-view and dog-record --scene-hz beside it, and a stranger
    sending malformed messages on every topic they subscribe to: no node dies or restarts, the dog does not fall."""
    env, ns = stack_env(), unique_namespace()
    log = tmp_path / "run_dog.log"
    per_topic = soak(100, 1000)
    dog = run_dog(env, ns, log, "--patrol", "100")
    view_log, record_log = tmp_path / "view.log", tmp_path / "record.log"
    viewer = start([sys.executable, "-m", "dog_tools.viewer_node", "--namespace", f"/{ns}", "--port", "0"], env, view_log)
    recorder = start([sys.executable, "-m", "dog_tools.record_node", "--namespace", f"/{ns}", "--scene-hz", "5",
                      "--output", str(tmp_path / "bag"), "--progress-period-s", "0"], env, record_log)
    watcher = Watcher(env, ns)
    stranger = Stranger(watcher.context, ns)
    try:
        assert watcher.spin_until(lambda: watcher.sim_s > 3.0 and watcher.targets_wall > 0, 60.0), log.read_text()[-2000:]
        # The recorder subscribes to what it finds: start when it has found every topic the stranger sends on.
        watcher.spin(2.0)
        start_s, rtf_before = watcher.sim_s, watcher.diag("realtime_factor")
        rng, samples = random.Random(1), _samples()
        t0 = time.perf_counter()
        for i in range(per_topic):
            for topic, (msg_type, sample) in samples.items():
                stranger.publish(topic, msg_type, hostile(topic, msg_type, sample, rng))
            watcher.spin(0.02)
        took = time.perf_counter() - t0
        watcher.spin(2.5)
        text = log.read_text()
        # The stranger's odometry (stamped 0, or not finite) is among the watcher's: the sim's is after start_s.
        odom = np.array([(stamp, x, y) for _, stamp, x, y, _ in watcher.odom if stamp >= start_s and math.isfinite(x + y)])
        walked, flood_s = float(np.linalg.norm(np.diff(odom[:, 1:], axis=0), axis=1).sum()), odom[-1, 0] - odom[0, 0]
        statuses = {name: watcher.statuses.get(f"/{ns}/{name}", None) for name in NODE_TOPICS}
        counts = {name: int(s.values.get("rejected_messages", 0)) if s else -1 for name, s in statuses.items()}
        view = watcher.statuses.get("/dog_view: messages")
        counts["dog_view: messages"] = int(view.values.get("rejected_messages", 0)) if view else -1
        _report(f"realtime, {per_topic} per topic in {took:.1f} s, walked {walked:.2f} m in {flood_s:.1f} sim-s, "
                f"{watcher.falls} falls, {text.count('restarting it in')} restarts, real-time factor {rtf_before:.2f} before, "
                f"{watcher.diag('realtime_factor'):.2f} after", stranger.sent, counts)
        assert dog.poll() is None and viewer.poll() is None and recorder.poll() is None, "every process runs"
        assert "restarting it in" not in text and "exited with status" not in text, text[-3000:]
        for name in (log, view_log, record_log):
            assert not traceback_lines(name.read_text()), traceback_lines(name.read_text())
        assert watcher.falls == 0 and walked > 0.25 * flood_s, f"{watcher.falls} falls, walked {walked:.2f} m in {flood_s:.1f} s"
        for name, topics in NODE_TOPICS.items():
            values = statuses[name].values
            for topic in topics:
                counted = sum(int(v) for k, v in values.items() if k.startswith(f"rejected/{topic}/"))
                assert 0 < counted <= stranger.sent[topic], f"{name}: {counted} of {stranger.sent[topic]} on {topic}"
        assert counts["dog_view: messages"] > 0
        assert "scene skipped" in record_log.read_text(), "dog-record warned of what its scene could not draw"
    finally:
        watcher.close()
        kill_all([dog, viewer, recorder])
