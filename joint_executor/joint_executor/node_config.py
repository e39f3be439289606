"""Settings of the joint_executor node (ROS-free); its ROS parameters are generated from these dataclasses."""

from __future__ import annotations

from dataclasses import dataclass

from sim_bridge.node_config import EpisodeConfig
from sim_bridge.ros_params import EXECUTORS, TIMINGS, check_choice, check_positive, decision_steps


@dataclass(frozen=True)
class ExecutorNodeConfig:
    """How the joint_executor node runs."""

    mode: str = "lockstep"
    """lockstep: at each decision boundary wait (up to target_timeout_s) for the targets computed from that state; realtime: always use the newest targets."""
    target_timeout_s: float = 0.5
    """Hold the measured pose when no valid joint_targets came for this long (wall seconds); resume on the next valid one."""
    hold_settle_s: float = 0.2
    """While holding, move from the latched measured pose to the home stance over this long (sim seconds; 0 = keep the measured pose)."""
    decision_period_s: float = EpisodeConfig().decision_period_s
    """Period of the decision node's targets (lockstep: where new targets are due)."""
    executor: str = "events"
    """rclpy executor driving the node through spin_once: events (rclpy.experimental.EventsExecutor) or single."""
    stats_path: str = ""
    """Write timing statistics (JSON: state → targets latency at decision steps) here at shutdown; empty = none."""

    def __post_init__(self) -> None:
        check_choice("mode", self.mode, TIMINGS)
        check_choice("executor", self.executor, EXECUTORS)
        check_positive("target_timeout_s", self.target_timeout_s)
        check_positive("hold_settle_s", self.hold_settle_s, allow_zero=True)
        check_positive("decision_period_s", self.decision_period_s)
        decision_steps(self.decision_period_s)
