"""The decision node makes a state subscription anew when it hears nothing while the topic has a publisher."""

from __future__ import annotations

import contextlib
import time

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG as robot
from test_ros_harness import next_domain_id, unique_namespace


@contextlib.contextmanager
def decision_and_publishers(after_s: float, publishers: bool = True):
    """A decision node (resubscribe_after_s `after_s`) and, in the same context, a node with joint_states and imu
    publishers that publishes nothing until told to; spun by the decision node's own executor, as run_node does."""
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import Imu, JointState

    from dqn_decision.node import DecisionNode
    from dog_common.ros_common import STATE_QOS, make_executor

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    namespace = unique_namespace()
    node = DecisionNode(namespace=namespace, context=context,
                        parameter_overrides=[Parameter("resubscribe_after_s", value=after_s)])
    other = rclpy.create_node("state_source", namespace=namespace, context=context)
    pubs = (other.create_publisher(JointState, "joint_states", STATE_QOS), other.create_publisher(Imu, "imu", STATE_QOS)) \
        if publishers else ()
    executor = make_executor(node.config.executor, context=context)
    executor.add_node(node)
    executor.add_node(other)

    def spin(seconds: float, until=lambda: False) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=min(node.poll(), 0.02))
            if until():
                return True
        return until()

    try:
        yield node, pubs, spin
    finally:
        executor.shutdown()
        other.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _publish_state(pubs, step: int) -> None:
    from sensor_msgs.msg import Imu, JointState

    from dog_common.params import step_to_stamp

    _, _, home = robot.joint_limits_and_home()
    joints = JointState(name=list(robot.joint_names), position=[float(v) for v in home], velocity=[0.0] * 12)
    imu = Imu()
    imu.orientation.w = 1.0
    for msg in (joints, imu):
        msg.header.stamp.sec, msg.header.stamp.nanosec = step_to_stamp(step)
    pubs[0].publish(joints)
    pubs[1].publish(imu)


def test_a_silent_state_topic_with_a_publisher_is_subscribed_anew_and_the_new_subscription_hears():
    with decision_and_publishers(0.3) as (node, pubs, spin):
        first = [s.subscription for s in node.state_subscriptions]
        assert spin(3.0, lambda: all(s.recreated >= 1 for s in node.state_subscriptions)), \
            f"no state for 0.3 s with publishers in the graph: made anew ({[s.recreated for s in node.state_subscriptions]})"
        assert all(s.subscription is not old for s, old in zip(node.state_subscriptions, first))
        assert all(s.subscription in node.subscriptions for s in node.state_subscriptions)
        assert not any(old in node.subscriptions for old in first), "the old readers are destroyed"
        step = 0

        def heard() -> bool:
            nonlocal step
            _publish_state(pubs, step)
            step += 1
            return node.state is not None and node._imu_newest >= 0

        assert spin(5.0, heard), "the new subscriptions receive joint_states and imu"


def test_state_that_flows_or_a_topic_without_publishers_is_left_alone():
    with decision_and_publishers(1.0) as (node, pubs, spin):
        step = 0

        def flowing() -> bool:
            nonlocal step
            _publish_state(pubs, step)
            step += 1
            time.sleep(0.005)
            return False

        spin(3.0, flowing)
        assert node.state is not None
        assert [s.recreated for s in node.state_subscriptions] == [0, 0], "messages keep coming: nothing made anew"
    with decision_and_publishers(0.3, publishers=False) as (node, _, spin):
        spin(1.2)
        assert [s.recreated for s in node.state_subscriptions] == [0, 0], "no publisher: silence is expected"


def test_resubscribe_zero_never_makes_a_subscription_anew():
    with decision_and_publishers(0.0) as (node, _, spin):
        spin(1.0)
        assert [s.recreated for s in node.state_subscriptions] == [0, 0]


@pytest.mark.parametrize("value", [-1.0, float("nan"), 1e9])
def test_bad_resubscribe_after_s_is_refused(value):
    from dqn_decision.node_config import DecisionNodeConfig

    with pytest.raises(ValueError, match="resubscribe_after_s"):
        DecisionNodeConfig(resubscribe_after_s=value)
    assert np.isfinite(DecisionNodeConfig().resubscribe_after_s)
