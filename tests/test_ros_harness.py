"""Helpers for the ROS 2 node tests (private contexts, isolated DDS domains, probes) and tests of the ROS-free parts."""

from __future__ import annotations

import itertools
import math
import os
import time

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG as robot
from dog_common.params import dataclass_from_values, specs_from_dataclass, stamp_to_step, step_to_stamp

_counter = itertools.count()


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID (1..100) unlikely to be shared with another test or test run on this machine."""
    return 1 + (os.getpid() * 7 + next(_counter)) % 100


def unique_namespace() -> str:
    """A namespace no other test (or test run sharing the DDS domain by chance) uses."""
    return f"dog_{os.getpid()}_{next(_counter)}"


def isolated_env(domain_id: int | None = None, udp_only: bool = False) -> dict:
    """Environment for node subprocesses: own domain, localhost-only discovery (UDP only for kill tests)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id if domain_id is not None else next_domain_id())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    if udp_only:
        env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    return env


class Probe:
    """A node in a private context that records what the dog publishes and can publish commands."""

    def __init__(self, context, namespace: str = "dog") -> None:
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float32, Float64MultiArray

        from sim_bridge.node import COMMAND_QOS, EVENT_QOS, STATE_QOS

        self.node = Node("probe", namespace=namespace, context=context)
        self.rewards: list[float] = []
        self.reward_terms: list[tuple[int, list[float], str]] = []
        self.targets: list[tuple[int, np.ndarray]] = []
        self.joint_names: tuple[str, ...] = ()
        self.joint_states = 0
        self.imu = 0
        self.odom_xyz: list[tuple[float, float, float, float]] = []
        self.clock_s = 0.0
        self.efforts: list[np.ndarray] = []
        n = self.node
        n.create_subscription(Float32, "reward", lambda m: self.rewards.append(m.data), EVENT_QOS)
        n.create_subscription(Float64MultiArray, "reward_terms", lambda m: self.reward_terms.append(
            (m.layout.data_offset, list(m.data), m.layout.dim[0].label if m.layout.dim else "")), EVENT_QOS)
        n.create_subscription(Float64MultiArray, "joint_targets", lambda m: self.targets.append(
            (m.layout.data_offset, np.array(m.data))), COMMAND_QOS)
        n.create_subscription(Float64MultiArray, "joint_efforts", lambda m: self.efforts.append(np.array(m.data)), COMMAND_QOS)
        n.create_subscription(JointState, "joint_states", self._on_joint_states, STATE_QOS)
        n.create_subscription(Imu, "imu", self._on_imu, STATE_QOS)
        n.create_subscription(Odometry, "odom", self._on_odom, STATE_QOS)
        n.create_subscription(Clock, "/clock", self._on_clock, 10)
        self.pub_targets = n.create_publisher(Float64MultiArray, "joint_targets", COMMAND_QOS)
        self.pub_efforts = n.create_publisher(Float64MultiArray, "joint_efforts", COMMAND_QOS)
        self.imu_frame = ""

    def _on_joint_states(self, msg) -> None:
        self.joint_states += 1
        self.joint_names = tuple(msg.name)

    def _on_imu(self, msg) -> None:
        self.imu += 1
        self.imu_frame = msg.header.frame_id

    def _on_odom(self, msg) -> None:
        p = msg.pose.pose.position
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.odom_xyz.append((t, p.x, p.y, p.z))

    def _on_clock(self, msg) -> None:
        self.clock_s = msg.clock.sec + msg.clock.nanosec * 1e-9

    def publish(self, publisher, values, tag: int = 0) -> None:
        from std_msgs.msg import Float64MultiArray

        msg = Float64MultiArray()
        msg.data = [float(v) for v in values]
        msg.layout.data_offset = tag
        publisher.publish(msg)


class InProcessDog:
    """The three nodes (any subset) in one process with a private Context and executor, spun to deadlines."""

    def __init__(self, sim=None, executor=None, decision=None, nodes=("sim", "executor", "decision"), probe=True,
                 executor_kind: str = "events", namespace: str | None = None) -> None:
        import rclpy
        from rclpy.parameter import Parameter

        from dqn_decision.node import DecisionNode
        from joint_executor.node import JointExecutorNode
        from sim_bridge.node import SimBridgeNode, make_executor

        self.rclpy = rclpy
        self.namespace = namespace or unique_namespace()
        ns = self.namespace
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=next_domain_id())
        self.nodes = []
        self.sim = self.executor = self.decision = self.probe = None

        def params(values):
            return [Parameter(k, value=v) for k, v in (values or {}).items()]

        try:
            if "sim" in nodes:
                base = {"status_period_s": 0.0}
                base.update(sim or {})
                self.sim = SimBridgeNode(namespace=ns, context=self.context, parameter_overrides=params(base))
                self.nodes.append(self.sim)
            if "executor" in nodes:
                self.executor = JointExecutorNode(namespace=ns, context=self.context, parameter_overrides=params(executor))
                self.nodes.append(self.executor)
            if "decision" in nodes:
                if (decision or {}).get("mode") == "train":
                    from dog_learning.train_node import TrainingDecisionNode as DecisionNode
                self.decision = DecisionNode(namespace=ns, context=self.context, parameter_overrides=params(decision))
                self.nodes.append(self.decision)
            if probe:
                self.probe = Probe(self.context, ns)
            self.spinner = make_executor(executor_kind, self.context)
            for n in self.nodes:
                self.spinner.add_node(n)
            if self.probe is not None:
                self.spinner.add_node(self.probe.node)
        except BaseException:
            self.close()
            raise

    def spin(self, seconds: float) -> None:
        """Spin for `seconds` of wall time."""
        self.spin_until(lambda: False, seconds)

    def spin_until(self, done, timeout_s: float) -> bool:
        """Spin until `done()` is true or `timeout_s` wall seconds passed; return done()."""
        deadline = time.perf_counter() + timeout_s
        while time.perf_counter() < deadline:
            if done():
                return True
            wait = 0.02
            for n in self.nodes:
                wait = min(wait, n.poll())
            self.spinner.spin_once(timeout_sec=max(wait, 0.0))
        return bool(done())

    def close(self) -> None:
        for n in self.nodes:
            n.destroy_node()
        if self.probe is not None:
            self.probe.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# --------------------------------------------------------------------- tests of the ROS-free helpers
def test_stamps_carry_the_exact_step():
    for step in (0, 1, 24, 25, 499, 500, 5000, 123456789):
        sec, nanosec = step_to_stamp(step)
        assert 0 <= nanosec < 1_000_000_000
        assert stamp_to_step(sec, nanosec) == step
        assert math.isclose(sec + nanosec * 1e-9, step * robot.physics_dt_s, abs_tol=1e-9)


def test_parameters_come_from_dataclasses_with_descriptions():
    from joint_executor.node import parameter_specs as executor_specs
    from joint_executor.pd import PDGains
    from sim_bridge.node import parameter_specs as sim_specs
    from sim_bridge.reward import RewardConfig

    specs = {s.name: s for s in sim_specs()}
    assert specs["reward.k_forward"].default == RewardConfig().k_forward
    assert specs["mode"].default == "lockstep" and specs["mode"].read_only
    assert not specs["reward.k_forward"].read_only
    assert all(s.description and s.description != s.name for s in specs.values())
    ex = {s.name: s for s in executor_specs()}
    assert ex["kp_nm_per_rad"].default == PDGains().kp_nm_per_rad
    assert all(s.description for s in ex.values())


def test_node_defaults_match_the_env_config():
    from dog_learning.env import EnvConfig
    from joint_executor.node_config import ExecutorNodeConfig
    from sim_bridge.node_config import EpisodeConfig

    env, episode = EnvConfig(), EpisodeConfig()
    for name in ("decision_period_s", "episode_s", "fall_height_m", "fall_angle_rad", "reset_joint_noise_rad"):
        assert getattr(episode, name) == getattr(env, name), name
    assert ExecutorNodeConfig().decision_period_s == env.decision_period_s


def test_bad_parameter_values_are_refused_with_the_name():
    from sim_bridge.node_config import EpisodeConfig, SimNodeConfig

    with pytest.raises(ValueError, match="mode"):
        dataclass_from_values(SimNodeConfig, {"mode": "warp"})
    with pytest.raises(ValueError, match="decision_period_s"):
        dataclass_from_values(EpisodeConfig, {"decision_period_s": 0.003})
    with pytest.raises(ValueError, match="parameter seed"):
        dataclass_from_values(SimNodeConfig, {"seed": 1.5})
    assert dataclass_from_values(SimNodeConfig, {"realtime_factor": 2}).realtime_factor == 2.0


def test_sim_episode_seeds_are_the_envs():
    from dog_learning.env import episode_seeds
    from sim_bridge.node_config import draw_episode_seeds, episode_rng

    for seed in (0, 1, 7, 12345):
        assert draw_episode_seeds(episode_rng(seed)) == episode_seeds(seed)


def test_specs_skip_nested_dataclasses():
    from dog_learning.env import EnvConfig

    names = {s.name for s in specs_from_dataclass(EnvConfig)}
    assert "pd" not in names and "reward" not in names and "decision_period_s" in names
