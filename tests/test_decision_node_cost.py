"""The decision node reads its 500 Hz states from the serialized bytes: the same behaviour as from full messages."""

from __future__ import annotations

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG as robot
from dog_common.params import step_to_stamp
from test_ros_harness import InProcessDog, next_domain_id, unique_namespace


def _joint_state(step: int, q, qd, names=robot.joint_names, frame_id: str = "") -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(names), position=[float(v) for v in q], velocity=[float(v) for v in qd],
                     effort=[1.5] * len(q))
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = step_to_stamp(step)
    return serialize_message(msg)


def _imu(step: int, wxyz, gyro, frame_id: str = "imu") -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    msg = Imu()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = step_to_stamp(step)
    o, w = msg.orientation, msg.angular_velocity
    o.w, o.x, o.y, o.z = (float(v) for v in wxyz)
    w.x, w.y, w.z = (float(v) for v in gyro)
    msg.linear_acceleration.z = 9.81
    msg.orientation_covariance = [0.5] * 9
    return serialize_message(msg)


@pytest.mark.parametrize("frame_id", ["", "a", "imu", "base_link", "x" * 13])
def test_the_readers_take_what_deserialization_gives(frame_id):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu, JointState

    from dog_common.ros_common import JointStateReader, read_imu

    rng = np.random.default_rng(len(frame_id))
    reader = JointStateReader(robot.joint_names)
    data = _joint_state(1234567, rng.normal(size=12), rng.normal(size=12), frame_id=frame_id)
    msg = deserialize_message(data, JointState)
    sec, nanosec, q, qd = reader.read(data)
    assert (sec, nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
    assert np.array_equal(q, msg.position) and np.array_equal(qd, msg.velocity)
    data = _imu(98765, rng.normal(size=4), rng.normal(size=3), frame_id=frame_id)
    msg = deserialize_message(data, Imu)
    o, w = msg.orientation, msg.angular_velocity
    sec, nanosec, values = read_imu(data)
    assert (sec, nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
    assert np.array_equal(values, [o.w, o.x, o.y, o.z, w.x, w.y, w.z])
    # What the readers do not take exactly as expected is left to deserialization.
    swapped = robot.joint_names[1:2] + robot.joint_names[:1] + robot.joint_names[2:]
    assert reader.read(_joint_state(5, np.zeros(12), np.zeros(12), names=swapped, frame_id=frame_id)) is None
    assert reader.read(_joint_state(5, np.zeros(11), np.zeros(11), names=robot.joint_names[:11])) is None
    assert reader.read(_joint_state(5, np.zeros(12), np.zeros(13))) is None
    good = _joint_state(5, np.zeros(12), np.zeros(12), frame_id=frame_id)
    assert reader.read(b"\x00\x07" + good[2:]) is None and reader.read(good[:-120]) is None
    assert read_imu(b"\x01\x00" + data[2:]) is None and read_imu(data[:-8]) is None


EPISODE_STEPS = 160
GAP_STEPS = 10
"""Past hold_after_s since the last decision, the script's states stop (the executor holds) for this many steps."""
STILL_AFTER = 90
"""The held dog is still from this many steps after the gap on."""


def _script(home: np.ndarray, hold_after_steps: int) -> list[tuple[str, bytes]]:
    """imu and joint_states of two episodes with every case the node tells apart, as the sim would send them."""
    rng = np.random.default_rng(7)
    out = []

    def state(step, still=False, q=None, qd=None, names=robot.joint_names, imu_first=True, gyro=None):
        spread = 0.001 if still else 1.0
        q = home + rng.normal(0, 0.05, 12) if q is None else q
        qd = rng.normal(0, spread, 12) if qd is None else qd
        gyro = rng.normal(0, 0.01 if still else 0.3, 3) if gyro is None else gyro
        imu = ("imu", _imu(step, (1.0, *rng.normal(0, 0.02, 3)), gyro))
        js = ("joint_states", _joint_state(step, q, qd, names))
        out.extend([imu, js] if imu_first else [js, imu])
        return q, qd

    for step in range(0, EPISODE_STEPS):
        if step == 40:
            state(step, q=np.where(np.arange(12) == 3, np.nan, home))       # non-finite: rejected
        elif step == 41:
            state(step, names=robot.joint_names[::-1])                         # another joint order: matched by name
        elif step == 42:
            state(step, q=home[:11], qd=np.zeros(11), names=robot.joint_names[:11])  # 11 joints: rejected
        elif step == 50:
            state(step, imu_first=False)                                      # imu after the joint state
        elif step == 75:
            state(step, gyro=(np.nan, 0.0, 0.0))                              # a non-finite imu is ignored
        else:
            state(step)
            if step in (60, 125):                                             # a resend: the same state again
                out.extend(out[-2:])
    resumed = EPISODE_STEPS + hold_after_steps + GAP_STEPS
    for step in range(resumed, resumed + 400):
        state(step, still=step >= resumed + STILL_AFTER)
    out.extend(out[:2])                                                       # a new episode, as the first began
    for step in range(1, 80):
        state(step)
    return out


def subscription_callback(node, topic: str):
    """The callback of the node's subscription to `topic`: what the executor calls with each message's bytes."""
    return next(s.callback for s in node.subscriptions if s.topic_name.rsplit("/", 1)[1] == topic)


def _run(node, script) -> dict:
    published = []
    node._pub.publish = lambda msg: published.append((msg.layout.data_offset, np.array(msg.data)))
    callbacks = {topic: subscription_callback(node, topic) for topic in ("imu", "joint_states")}
    for topic, data in script:
        callbacks[topic](data)
    return {"published": published, "rejected": node.rejected_states, "restarts": node.restarts,
            "decisions": node.decisions, "last_step": node.last_step, "next_decision": node.next_decision_step,
            "standing": node.standing}


def test_bytes_read_directly_decide_as_full_messages_do(monkeypatch):
    import rclpy
    from rclpy.parameter import Parameter

    from dqn_decision import node as decision_node

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    fast = full = None
    try:
        # The script's joints stay near the stance whatever the targets: no stands for not following them.
        untracked = [Parameter("restart_tracking_error_rad", value=10.0)]
        fast = decision_node.DecisionNode(namespace=unique_namespace(), context=context, parameter_overrides=untracked)
        full = decision_node.DecisionNode(namespace=unique_namespace(), context=context, parameter_overrides=untracked)
        assert all(s.raw for s in fast.subscriptions), "every message reaches the node as bytes"
        script = _script(fast.home_rad, fast.hold_after_steps)
        got = _run(fast, script)
        full._joint_states.reader.read = lambda data: None
        monkeypatch.setattr(decision_node, "read_imu", lambda data: None)
        want = _run(full, script)
        assert full.deserialized == len(script)
        assert fast.deserialized == 2, "only the joint states naming other joints are deserialized"
        assert got["rejected"] == want["rejected"] == 2, "the non-finite one, the 11 joints"
        assert fast.guard.by_reason("joint_states") == {"non_finite": 1, "joint_names": 1}
        assert fast.guard.by_reason("imu") == {"non_finite": 1}
        assert 42 not in [step for step, _ in got["published"]]
        assert got["restarts"] == want["restarts"] == 1, "after the gap"
        assert got["last_step"] == 79 and not got["standing"]
        steps = [step for step, _ in got["published"]]
        assert steps == [step for step, _ in want["published"]]
        first, second = steps[:-4], steps[-4:]
        assert second == [0, 25, 50, 75], "the new episode is decided from its start"
        assert np.array_equal(got["published"][-4][1], got["published"][0][1]), "from the stance, as the first"
        assert first[:7] == [0, 25, 50, 75, 100, 125, 125], "a resend of a decided state is answered with its targets"
        assert 76 not in first, "step 75 waits for a finite imu, then takes the newest"
        still_from = EPISODE_STEPS + fast.hold_after_steps + GAP_STEPS + STILL_AFTER
        period = fast.steps_per_decision
        restart = -(-(still_from + fast.still_steps_needed - 1) // period) * period
        assert [step for step in first if step >= EPISODE_STEPS][0] == restart, \
            "after the gap, the gait restarts at the first decision once the dog has been still for restart_still_s"
        for (step, a), (_, b) in zip(got["published"], want["published"]):
            assert np.array_equal(a, b), f"targets of step {step}"
        assert got == {**want, "published": got["published"]}
    finally:
        for node in (fast, full):
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_imu_values_are_taken_when_all_are_finite():
    """Each value checked on its own (two large ones do not make a sum overflow into a refusal); past 1e6 rad/s, or an
    orientation that is no rotation, they are refused as no IMU's."""
    import rclpy

    from dqn_decision.node import DecisionNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    node = DecisionNode(namespace=unique_namespace(), context=context)
    try:
        cases = {5: ((1.0, 0.0, 0.0, 0.0), (np.nan, 0.0, 0.0)), 6: ((1.0, 0.0, 0.0, 0.0), (7e5, 7e5, 0.0)),
                 7: ((1.0, 0.0, np.inf, 0.0), (0.0, 0.0, 0.0)), 8: ((0.5, 0.5, 0.5, 0.5), (0.1, -0.2, 0.3)),
                 9: ((1.0, 0.0, 0.0, 0.0), (1e308, 1e308, 0.0)), 10: ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))}
        on_imu = subscription_callback(node, "imu")
        for step, (wxyz, gyro) in cases.items():
            on_imu(_imu(step, wxyz, gyro))
        assert sorted(node._imu) == [6, 8] and node._imu_newest == 8
        assert node.guard.by_reason("imu") == {"non_finite": 2, "out_of_range": 1, "not_a_rotation": 1}
        quat, gyro = node._imu[8]
        assert np.array_equal(quat, [0.5, 0.5, 0.5, 0.5]) and np.array_equal(gyro, [0.1, -0.2, 0.3])
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_sims_states_over_dds_are_read_without_deserializing():
    with InProcessDog(probe=False) as dog:
        assert dog.spin_until(lambda: dog.decision.decisions >= 8, 20.0)
        assert dog.decision.deserialized == 0 and dog.decision.rejected_states == 0
