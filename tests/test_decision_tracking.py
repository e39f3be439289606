"""The decision node stands when the dog does not follow its targets (no executor, the drives in damping)."""

from __future__ import annotations

import contextlib

import numpy as np

from test_decision_node_cost import _imu, _joint_state
from test_ros_harness import InProcessDog, next_domain_id, unique_namespace


class ScriptedDog:
    """Feeds a decision node the states of a dog that follows its targets or not, and records what it publishes."""

    def __init__(self, node) -> None:
        self.node = node
        self.published: list[tuple[int, np.ndarray]] = []
        node._pub.publish = lambda msg: self.published.append((msg.layout.data_offset, np.array(msg.data)))
        self.rng = np.random.default_rng(3)
        self.step = 0

    def run(self, steps: int, pose=None, still: bool = False) -> None:
        """`steps` states: the joints at the node's targets (or at `pose`), moving (or still)."""
        for _ in range(steps):
            q = (self.node.targets_now if pose is None else pose) + self.rng.normal(0, 0.01, 12)
            spread = 0.001 if still else 0.5
            self.node._on_imu(_imu(self.step, (1.0, 0.0, 0.0, 0.0), self.rng.normal(0, spread * 0.1, 3)))
            self.node._on_joint_states(_joint_state(self.step, q, self.rng.normal(0, spread, 12)))
            self.step += 1

    def since(self, step: int) -> list[int]:
        return [s for s, _ in self.published if s >= step]


@contextlib.contextmanager
def decision_node():
    """A decision node (defaults) in a private context."""
    import rclpy

    from dqn_decision.node import DecisionNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    node = DecisionNode(namespace=unique_namespace(), context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_targets_the_dog_does_not_follow_stop_until_the_held_dog_stands_still():
    with decision_node() as node:
        dog, period, limit = ScriptedDog(node), node.steps_per_decision, node.config.restart_tracking_error_rad
        dog.run(300)
        assert dog.since(0) == list(range(0, 300, period)) and node.restarts == 0, "a dog that follows: every decision"
        # The executor is gone: the joints stay where they were while the gait's targets move on.
        frozen = node.targets_now.copy()
        dead_from = dog.step
        dog.run(period * 8, pose=frozen)
        assert node.restarts == 1 and node.standing, "the joints far from the targets: it stands"
        sent = dict(dog.published)
        since = dog.since(dead_from)
        last = since[-1]
        errors = [np.max(np.abs(frozen - sent[s])) for s in since]
        in_a_row = node.config.restart_tracking_error_decisions
        assert min(errors[-in_a_row:]) > limit - 0.02 and errors[-in_a_row - 1] < limit + 0.02, \
            "it stood at the decision that made restart_tracking_error_decisions in a row past the limit"
        # Still in damping: at restart_stand_s it finds the joints far from the stance, so it stands on, publishing nothing.
        sag = frozen + np.where(np.arange(12) % 3 == 2, -0.8, 0.3)
        dog.run(node.stand_steps + 3 * period, pose=sag)
        assert dog.since(last + 1) == [] and node.restarts == 2 and node.standing
        # The executor is back: its hold settles the dog to the stance, which then stands still.
        back = dog.step
        dog.run(30, pose=node.home_rad)
        while not dog.since(back) and dog.step < back + 200:
            dog.run(1, pose=node.home_rad, still=True)
        restart = dog.since(back)
        still_from = back + 30 + node.still_steps_needed
        assert restart and restart[0] == -(-still_from // period) * period, "the gait restarts once the dog is still"
        assert node.restarts == 2 and not node.standing and node.actions.stride_m <= 0.05, "from the stance, with its ramp"
        first = dog.step
        dog.run(400)
        assert dog.since(first) == list(range(-(-first // period) * period, dog.step, period)) and node.restarts == 2, \
            "it walks on"


def test_without_an_executor_the_node_stands_once_the_dog_sinks_in_damping():
    sim = {"mode": "realtime", "auto_reset": False, "episode_s": 30.0, "wait_for_efforts": False}
    with InProcessDog(sim=sim, nodes=("sim", "decision")) as dog:
        decision, probe = dog.decision, dog.probe
        assert dog.spin_until(lambda: decision.restarts >= 1, 10.0), "the dog in damping does not follow: a stand"
        assert dog.sim.pacer.damping
        published, at = len(probe.targets), dog.sim.step
        assert dog.spin_until(lambda: dog.sim.step > at + 500 or dog.sim.finished, 20.0)
        dog.spin(0.2)
        assert len(probe.targets) == published, "no targets while the dog does not follow them"
        assert decision.standing


def past_limit(node) -> np.ndarray:
    """The node's last targets with one joint 0.1 rad beyond restart_tracking_error_rad."""
    return node.targets_now + np.where(np.arange(12) == 4, node.config.restart_tracking_error_rad + 0.1, 0.0)


def test_one_decision_past_the_limit_is_a_peak_not_a_dog_that_does_not_follow():
    with decision_node() as node:
        dog, period = ScriptedDog(node), node.steps_per_decision
        in_a_row = node.config.restart_tracking_error_decisions
        assert in_a_row >= 2
        dog.run(300)
        for lagging in range(1, in_a_row):
            for _ in range(3):
                # `lagging` decisions in a row with one joint past the limit (a fast gait's peak), then following again.
                for _ in range(lagging):
                    dog.run(period, pose=past_limit(node))
                dog.run(2 * period)
        assert node.restarts == 0 and not node.standing, "fewer than restart_tracking_error_decisions in a row: it walks on"
        assert dog.since(0) == list(range(0, dog.step, period)), "every decision published"
        for _ in range(in_a_row):
            dog.run(period, pose=past_limit(node))
        assert node.restarts == 1 and node.standing, "restart_tracking_error_decisions in a row: it stands"
