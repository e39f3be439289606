"""joint_executor node (Execution): joint efforts by the core's PD law from joint targets and joint states."""

from __future__ import annotations

import sys
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from dog_common.params import LatencyLog, dataclass_from_values, decision_steps, write_stats
from dog_common.robots import get_robot
from dog_common.ros_common import (COMMAND_QOS, STATE_QOS, JointStates, MessageDiagnostics, MessageGuard,
                                   MessageRejected, as_doubles, declare_parameters, float64_array, parameter_values,
                                   run_node, stamp_step)

from .hold import hold_targets
from .node_config import ExecutorNodeConfig, check_gain_ranges, parameter_specs
from .pd import InvalidCommand, PDController, PDGains


class JointExecutorNode(Node):
    """Execution: one efforts message per joint state, by PD towards the newest valid targets (or a held pose)."""

    def __init__(self, **kwargs) -> None:
        kwargs.setdefault("namespace", "dog")
        super().__init__("joint_executor", **kwargs)
        self.values = declare_parameters(self, parameter_specs())
        self.config, gains = self._configs(self.values)
        self.robot = robot = get_robot(self.config.robot)
        self.lower_rad, self.upper_rad, self.stance_rad = robot.joint_limits_and_home()
        self.pd = PDController(gains, self.lower_rad, self.upper_rad)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.lockstep = self.config.mode == "lockstep"
        self.steps_per_decision = decision_steps(self.config.decision_period_s, self.robot.physics_dt_s)

        self._pub = self.create_publisher(Float64MultiArray, "joint_efforts", COMMAND_QOS)
        self.guard = MessageGuard(self)
        # Taken serialized: the states come every physics step, and JointStates reads the sim's from the bytes.
        self._joint_states = JointStates(robot.joint_names)
        self.guard.subscribe(JointState, "joint_states", self._on_joint_states, STATE_QOS, raw_handler=True)
        self.guard.subscribe(Float64MultiArray, "joint_targets", self._on_targets, COMMAND_QOS, raw_handler=True)
        self.diagnostics = MessageDiagnostics(self, self.guard, self.config.diagnostics_period_s,
                                              lambda: {"holds": self.holds, "stale_waits": self.stale_waits,
                                                       "efforts_sent": self.efforts_sent})
        self._msg = Float64MultiArray()
        self._msg.layout.dim = [MultiArrayDimension(label="joints", size=robot.num_joints, stride=robot.num_joints)]
        self._efforts = np.zeros(robot.num_joints)

        self.targets_rad = np.zeros(robot.num_joints)
        self.targets_step = -1
        """Step tag of the targets in use; -1 before the first valid targets of the episode."""
        self.targets_arrival_step = -1
        """Step of the newest joint state when the targets in use arrived (realtime: their age in sim time)."""
        self.last_target_wall = 0.0
        self.timed_out = False
        """No valid targets for target_timeout_s: the measured pose is held (and lockstep stops waiting)."""
        self.hold_pose_rad: np.ndarray | None = None
        self.hold_start_step = 0
        """Physics step at which the pose was latched (the settle to the stance is timed from it)."""
        self.pending = None
        """(step, q, qd, since) of a state waiting for its targets (lockstep: a decision step's; realtime: targets too old)."""
        self.stale_waits = 0
        """realtime: times the newest targets grew older than max_target_age_steps, so the executor waited for newer ones."""
        self.max_target_age_used = 0
        """realtime: the oldest targets (physics steps since their state) that efforts were computed from."""
        self.last_step = -1
        self.last_q = np.full(robot.num_joints, np.nan)
        self.last_sent_step = -1
        self.holds = 0
        """Times the executor went to the hold because targets stopped."""
        self.efforts_sent = 0
        self.decision_latency = LatencyLog()
        """lockstep: a decision step's state received → its targets received."""
        timeout = (f"target timeout {self.config.target_timeout_s} s" if self.lockstep
                   else f"hold after {self.config.hold_after_s} sim-s without targets")
        self.get_logger().info(f"{self.config.mode} mode, {timeout}")

    # ----------------------------------------------------------------- parameters
    def _configs(self, values: dict):
        gains = dataclass_from_values(PDGains, values)
        config = dataclass_from_values(ExecutorNodeConfig, values)
        check_gain_ranges(gains, get_robot(config.robot))
        return config, gains

    def _on_set_parameters(self, params) -> SetParametersResult:
        values = dict(self.values)
        values.update(parameter_values(params))
        try:
            config, gains = self._configs(values)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.values, self.config = values, config
        self.pd = PDController(gains, self.lower_rad, self.upper_rad)
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- state handling
    @property
    def holding(self) -> bool:
        """Whether the efforts now hold the measured pose instead of tracking targets."""
        return self.targets_step < 0 or self.timed_out

    @property
    def rejected_states(self) -> int:
        return self.guard.topic_total("joint_states")

    @property
    def rejected_targets(self) -> int:
        return self.guard.topic_total("joint_targets")

    @property
    def rejected_by_reason(self) -> dict[str, int]:
        """Rejected joint_targets per reason (undeserializable, length, non_finite, out_of_range, not_numeric)."""
        return self.guard.by_reason("joint_targets")

    def _new_episode(self) -> None:
        self.targets_step = -1
        self.targets_arrival_step = -1
        self.timed_out = False
        self.hold_pose_rad = None
        self.pending = None
        self.last_sent_step = -1

    def _on_joint_states(self, data: bytes) -> None:
        sec, nanosec, q, qd = self._joint_states.read(data)
        step = stamp_step(sec, nanosec, self.robot.physics_dt_ns)
        if step == self.last_step:
            if np.array_equal(q, self.last_q):
                if self.last_sent_step == step:
                    self._pub.publish(self._msg)
                return
            self._new_episode()
        elif step < self.last_step:
            self._new_episode()
        self.last_step = step
        self.last_q = q.copy()
        if self.hold_pose_rad is None:
            self.hold_pose_rad = q.copy()
            self.hold_start_step = step
        if self.targets_step >= 0 and self.targets_arrival_step < 0:
            self.targets_arrival_step = step
        if (not self.lockstep and not self.timed_out and self.targets_step >= 0
                and (step - self.targets_arrival_step) * self.robot.physics_dt_s > self.config.hold_after_s):
            self._time_out(q, f"no valid joint_targets for {self.config.hold_after_s} sim-s")
        if self.lockstep and step % self.steps_per_decision == 0 and not self.timed_out:
            if self.targets_step != step:
                self.pending = (step, q.copy(), qd.copy(), time.perf_counter())
                return
            self.decision_latency.add(0.0)
        elif self._too_old(step) and not self.holding:
            if self.pending is None:
                self.stale_waits += 1
                self.get_logger().warning(f"targets {step - self.targets_step} steps old: waiting for newer ones, sim time "
                                          f"waits too ({self.stale_waits} waits so far)", throttle_duration_sec=5.0)
            since = time.perf_counter() if self.pending is None else self.pending[3]  # the wait's start
            self.pending = (step, q.copy(), qd.copy(), since)
            return
        self.pending = None
        self._send(step, q, qd)

    def _too_old(self, step: int) -> bool:
        """realtime: whether the targets in use were computed from a state more than max_target_age_steps before `step`."""
        limit = self.config.max_target_age_steps
        return not self.lockstep and limit > 0 and step - self.targets_step > limit

    def _send(self, step: int, q: np.ndarray, qd: np.ndarray) -> None:
        if self.holding:
            elapsed_s = (step - self.hold_start_step) * self.robot.physics_dt_s
            targets = hold_targets(self.hold_pose_rad, self.stance_rad, elapsed_s, self.config.hold_settle_s)
        else:
            targets = self.targets_rad
            self.max_target_age_used = max(self.max_target_age_used, step - self.targets_step)
        self.pd.compute(targets, q, qd, out=self._efforts)
        self._msg.data = as_doubles(self._efforts)
        self._msg.layout.data_offset = step
        self._pub.publish(self._msg)
        self.last_sent_step = step
        self.efforts_sent += 1

    def _on_targets(self, data: bytes) -> None:
        tag, values = float64_array(data)
        try:
            targets = self.pd.check_targets(values, self.config.target_tolerance_rad)
        except InvalidCommand as exc:
            raise MessageRejected(exc.reason, f"rejected {exc}; keeping the last valid targets") from None
        self.targets_rad = targets
        self.targets_step = int(tag)
        self.targets_arrival_step = self.last_step
        self.last_target_wall = time.perf_counter()
        if self.timed_out:
            self.timed_out = False
            self.get_logger().info("valid joint_targets again: tracking them")
        if self.pending is not None and (self.pending[0] == self.targets_step if self.lockstep
                                         else not self._too_old(self.pending[0])):
            step, q, qd, since = self.pending
            if self.lockstep:
                self.decision_latency.add(self.last_target_wall - since)
            self.pending = None
            self._send(step, q, qd)

    def _time_out(self, q: np.ndarray, why: str) -> None:
        self.timed_out = True
        self.holds += 1
        self.hold_pose_rad = q.copy()
        self.hold_start_step = self.last_step
        self.get_logger().warning(f"{why}: holding the measured pose, settling to the stance")

    # ----------------------------------------------------------------- driving
    def poll(self) -> float:
        """Apply the target timeout, publish /diagnostics when due; return the seconds until the next check is due."""
        now = time.perf_counter()
        return min(self._poll_targets(now), self.diagnostics.poll(now))

    def _poll_targets(self, now: float) -> float:
        timeout = self.config.target_timeout_s
        if self.pending is not None:
            step, q, qd, since = self.pending
            if now - since < timeout:
                return since + timeout - now
            self.pending = None
            self._time_out(q, f"no joint_targets for the decision step within {timeout} s" if self.lockstep
                           else f"no joint_targets newer than {self.config.max_target_age_steps} steps within {timeout} s")
            self._send(step, q, qd)
            return timeout
        return timeout


def main(args=None) -> int:
    def stats(node):
        write_stats(node.config.stats_path, {"decision_latency": node.decision_latency.summary(),
                                             "efforts_sent": node.efforts_sent, "rejected_targets": node.rejected_targets,
                                             "rejected_by_reason": dict(node.rejected_by_reason), "holds": node.holds,
                                             "stale_waits": node.stale_waits, "max_target_age_steps": node.max_target_age_used})

    return run_node("joint_executor", JointExecutorNode, stats, args)


if __name__ == "__main__":
    sys.exit(main())
