"""dqn_decision node (Decision): the gait policy over DDS; joint targets once per decision period."""

from __future__ import annotations

import array
import sys
import time

import numpy as np
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from dog_common.attitude import quat_to_rpy
from dog_common.command import CommandLimits, InvalidCommand, VelocityCommand, validate_command
from dog_common.params import dataclass_from_values, decision_steps
from dog_common.ros_common import (COMMAND_QOS, EVENT_QOS, JOINT_VALUE_LIMIT, STATE_QOS, JointStates,
                                   MessageDiagnostics, MessageGuard, MessageRejected, declare_parameters, deserialize,
                                   read_imu, run_node, stamp_step)
from joint_executor.pd import PDController

from .actions import make_action_set
from .command import HeadingReference
from .controller import ControllerConfig
from .node_config import DecisionNodeConfig, parameter_specs, resolve_policy
from .observation import build_observation, command_features, sensor_slices


class DecisionNode(Node):
    """Decision: builds the policy's observation from joint states and IMU, publishes joint targets each period."""

    def __init__(self, trainer_factory=None, **kwargs) -> None:
        """`trainer_factory(node)` makes the online trainer of mode:=train (dog_learning.train_node)."""
        kwargs.setdefault("namespace", "dog")
        super().__init__("dqn_decision", **kwargs)
        values = declare_parameters(self, parameter_specs())
        self.config = dataclass_from_values(DecisionNodeConfig, values)
        base = dataclass_from_values(ControllerConfig, {name: values[name] for name in ("robot", "decision_period_s")})
        self.policy, self.env_config = resolve_policy(self.config, base)
        cfg = self.env_config
        self.actions = make_action_set(cfg.action_set, cfg.trot, cfg.actions, cfg.decision_period_s, cfg.steering, cfg.spec)
        self.commanded = cfg.task == "command"
        if self.commanded and self.config.mode == "train":
            raise ValueError("mode train learns the forward task; command-following policies are trained offline "
                             "(dog-train --task command)")
        self.command_limits = dataclass_from_values(CommandLimits, values)
        self._commands: dict[int, VelocityCommand] = {}
        """The sim's period commands (period_command) by the step each period starts at."""
        self._command_newest = -1
        self.heading = HeadingReference()
        self._heading_fresh = True
        self._decision_yaw = 0.0
        self._period_command = None
        self.robot = robot = cfg.spec
        self.steps_per_decision = decision_steps(cfg.decision_period_s, robot.physics_dt_s)
        self.sensors = sensor_slices(robot)
        lower_rad, upper_rad, self.home_rad = robot.joint_limits_and_home()
        self.pd = PDController(cfg.pd, lower_rad, upper_rad)

        self._pub = self.create_publisher(Float64MultiArray, "joint_targets", COMMAND_QOS)
        self.guard = MessageGuard(self)
        # Taken serialized: both come at the physics rate and a decision only every period, so building two messages
        # a step cost more than all the rest; the readers take the few values used (see _on_joint_states, _on_imu).
        self._joint_states = JointStates(robot.joint_names)
        after_s = self.config.resubscribe_after_s
        self.state_subscriptions = (
            self.guard.subscribe(JointState, "joint_states", self._on_joint_states, STATE_QOS, raw_handler=True,
                                 resubscribe_after_s=after_s),
            self.guard.subscribe(Imu, "imu", self._on_imu, STATE_QOS, raw_handler=True, resubscribe_after_s=after_s))
        # Not cmd_vel: the sim takes it and publishes, for each period, the command its reward scores (one timeout,
        # in sim time, for both).
        self.guard.subscribe(TwistStamped, "period_command", self._on_period_command, STATE_QOS)
        self.diagnostics = MessageDiagnostics(self, self.guard, self.config.diagnostics_period_s,
                                              lambda: {"decisions": self.decisions, "restarts": self.restarts,
                                                       "deserialized": self.deserialized})
        self._msg = Float64MultiArray()
        self._msg.layout.dim = [MultiArrayDimension(label="joints", size=robot.num_joints, stride=robot.num_joints)]
        self._imu: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._imu_newest = -1
        self.state = None
        """Newest joint state: (step, q, qd)."""
        self.last_step = -1
        self.last_q = np.full(robot.num_joints, np.nan)
        self.decided_step = -1
        self.standing = False
        """True from a hold until the gait restarts (the dog is still, or restart_stand_s has passed)."""
        self.decisions = 0
        self._imu_deserialized = 0
        self.restarts = 0
        """Times the gait restarted from the stance after a gap (the executor held the dog) or untracked targets."""
        self.untracked_decisions = 0
        """Decisions in a row whose joint state was past restart_tracking_error_rad from the last targets."""
        self.hold_after_steps = round(self.config.hold_after_s / robot.physics_dt_s)
        self.stand_steps = round(self.config.restart_stand_s / robot.physics_dt_s)
        self.still_steps_needed = max(1, round(self.config.restart_still_s / robot.physics_dt_s))
        self.still_steps = 0
        self.stand_from_step = 0
        self._new_episode()

        self.trainer = None
        if self.config.mode == "train":
            if trainer_factory is None:
                raise ValueError("mode train learns online with the DQN trainer: run dqn_train (dog_learning.train_node), "
                                 "which is this node with the trainer")
            self.trainer = trainer_factory(self)
            self.guard.subscribe(Float64MultiArray, "reward_terms", self.trainer.on_reward_terms, EVENT_QOS, raw_handler=True)
        name = f"policy {self.config.policy}"
        if self.policy is None:
            name = f"the command map (no learning; turns: {cfg.steering.turn_gait})" if self.commanded else "open-loop trot"
        self.get_logger().info(f"{self.config.mode} mode, {name}, observation {cfg.observation}, action set {cfg.action_set}")

    def _restart_gait(self) -> None:
        """Start the gait anew from the stance (as at an episode's start)."""
        self.actions.reset()
        self._heading_fresh = True
        self.targets_now = self.home_rad.copy()
        self.targets_prev = self.home_rad.copy()

    def _new_episode(self, step: int = -1) -> None:
        """Forget the last episode; `step`: the new one's first state (its period command may have come first)."""
        self._restart_gait()
        self.next_decision_step = 0
        self.decided_step = -1
        self.standing = False
        self._imu.clear()
        self._imu_newest = -1
        self._commands = {k: v for k, v in self._commands.items() if k <= step}
        self._command_newest = max(self._commands, default=-1)
        if getattr(self, "trainer", None) is not None:
            self.trainer.new_episode()

    # ----------------------------------------------------------------- inputs
    @property
    def rejected_states(self) -> int:
        return self.guard.topic_total("joint_states")

    @property
    def deserialized(self) -> int:
        """joint_states and imu messages not in the layout the readers take, so deserialized in full."""
        return self._joint_states.deserialized + self._imu_deserialized

    def _on_joint_states(self, data: bytes) -> None:
        sec, nanosec, q, qd = self._joint_states.read(data)
        step = stamp_step(sec, nanosec, self.robot.physics_dt_ns)
        if step == self.last_step and np.array_equal(q, self.last_q):
            if self.decided_step == step:
                self._pub.publish(self._msg)
            return
        if step <= self.last_step:
            self._new_episode(step)
        if self.last_step < 0 and step > 0:
            self._stand_then_restart(step, "joined an episode under way (the executor holds the dog)")
        elif self.last_step < 0 or step < self.last_step:
            self.next_decision_step = -(-step // self.steps_per_decision) * self.steps_per_decision
        elif self.decided_step >= 0 and step - self.decided_step > self.hold_after_steps:
            self._stand_then_restart(step, f"{(step - self.decided_step) * self.robot.physics_dt_s:.2f} sim-s since the last "
                                           "decision: the executor held the dog")
        elif self.standing:
            self._watch_stillness(step, qd)
        self.last_step = step
        # Nothing writes to q and qd (views into the immutable message bytes, or into a message of this call's own).
        self.last_q = q
        self.state = (step, q, qd)
        self._try_decide()

    def _watch_stillness(self, step: int, qd: np.ndarray) -> None:
        """While standing: restart the gait at the next decision once the dog has been still for restart_still_s."""
        gyro = self._imu[self._imu_newest][1] if self._imu_newest in self._imu else None
        still = (gyro is not None and float(np.max(np.abs(qd))) < self.config.still_joint_velocity_radps
                 and float(np.max(np.abs(gyro))) < self.config.still_angular_velocity_radps)
        self.still_steps = self.still_steps + (step - self.last_step) if still else 0
        if step >= self.next_decision_step:
            self.standing = False
        elif self.still_steps >= self.still_steps_needed:
            self.standing = False
            self.next_decision_step = -(-step // self.steps_per_decision) * self.steps_per_decision
            self.get_logger().info(f"the dog is still after {(step - self.stand_from_step) * self.robot.physics_dt_s:.2f} "
                                   "sim-s of standing: restarting the gait")

    def _stand_then_restart(self, step: int, why: str) -> None:
        """Restart the gait from the stance once the executor's hold has settled the dog (still, or restart_stand_s).

        Continuing the old gait phase would jerk the dog; restarting at once from a stance entered at speed fell in
        about 1 of 16 tries (the feet are not yet under the hips and the body rocks).
        """
        self.restarts += 1
        self.untracked_decisions = 0
        self._restart_gait()
        self.decided_step = -1
        # No targets until then: the executor keeps holding the dog.
        self.next_decision_step = -(-(step + self.stand_steps) // self.steps_per_decision) * self.steps_per_decision
        self.standing, self.still_steps, self.stand_from_step = True, 0, step
        self.get_logger().warning(f"{why}; restarting the gait from the stance when the dog is still "
                                  f"(at most {self.config.restart_stand_s} sim-s)")

    def _on_period_command(self, msg: TwistStamped) -> None:
        try:
            command, _ = validate_command(msg.twist.linear.x, msg.twist.angular.z, self.command_limits)
        except InvalidCommand as exc:
            raise MessageRejected("non_finite", f"rejected period_command: {exc}") from None
        step = stamp_step(msg.header.stamp.sec, msg.header.stamp.nanosec, self.robot.physics_dt_ns)
        if step % self.steps_per_decision:
            raise MessageRejected("stamp", f"a period command stamped at step {step}, not at a period's first step")
        if not self.commanded:
            if not command.is_stop:
                self.get_logger().info("cmd_vel ignored: this policy walks forward only (a command-following policy "
                                       "or policy:=steering follows it)", throttle_duration_sec=10.0)
            return
        if len(self._commands) > 8:
            self._commands.clear()
        self._commands[step] = command
        self._command_newest = step
        self._try_decide()

    def _on_imu(self, data: bytes) -> None:
        imu = read_imu(data)
        if imu is None:
            self._imu_deserialized += 1
            msg = deserialize(data, Imu)
            o, w = msg.orientation, msg.angular_velocity
            imu = msg.header.stamp.sec, msg.header.stamp.nanosec, np.array([o.w, o.x, o.y, o.z, w.x, w.y, w.z])
        sec, nanosec, values = imu
        quat, gyro = values[:4], values[4:]
        norm2, speed2 = float(quat @ quat), float(gyro @ gyro)
        # One pass for the 500 Hz messages: NaN and inf fail these comparisons too.
        if not (0.25 < norm2 < 2.25 and speed2 <= JOINT_VALUE_LIMIT ** 2):
            if not np.isfinite(values).all():
                raise MessageRejected("non_finite", "an orientation or angular velocity that is not finite")
            if not 0.25 < norm2 < 2.25:
                raise MessageRejected("not_a_rotation", "an orientation that is not a unit quaternion")
            raise MessageRejected("out_of_range", f"an angular velocity beyond {JOINT_VALUE_LIMIT:g} rad/s")
        step = stamp_step(sec, nanosec, self.robot.physics_dt_ns)
        if len(self._imu) > 8:
            self._imu.clear()
        self._imu[step] = (quat, gyro)
        self._imu_newest = step
        self._try_decide()

    # ----------------------------------------------------------------- deciding
    def _try_decide(self) -> None:
        if self.state is None:
            return
        step, q, qd = self.state
        if step < self.next_decision_step:
            return
        imu = self._imu.get(step)
        if imu is None:
            if self._imu_newest < step:
                return
            imu = self._imu[self._imu_newest]
        command = None
        if self.commanded:
            period = step - step % self.steps_per_decision
            command = self._commands.get(period)
            if command is None:
                if self._command_newest < period:
                    return
                command = self._commands[self._command_newest]
        # Joints far from the last targets (the stance after a hold): nothing drives the dog to them (no executor,
        # the drives in damping). Gait targets from such a pose would jerk it; the executor's hold settles it first.
        # Not in training, whose transitions are the env's (it has no such stands; they come before many falls).
        error = float(np.max(np.abs(q - self.targets_now)))
        walking = self.decided_step >= 0
        self.untracked_decisions = self.untracked_decisions + 1 if error > self.config.restart_tracking_error_rad else 0
        if self.trainer is None and self.untracked_decisions >= (
                self.config.restart_tracking_error_decisions if walking else 1):
            what = f"its targets on {self.untracked_decisions} decisions in a row" if walking else "the stance"
            self._stand_then_restart(step, f"a joint is {error:.2f} rad from {what}: the dog is not following its targets")
            return
        self._decide(step, q, qd, imu, command)

    def _decide(self, step: int, q: np.ndarray, qd: np.ndarray, imu, command: VelocityCommand | None) -> None:
        """`command`: the sim's command for the period (command-following policies)."""
        decision = step // self.steps_per_decision
        features = self._command_features(imu[0], command) if self.commanded else None
        obs = build_observation(self.env_config.observation, self.targets_now, self.targets_prev, imu[0], imu[1], q, qd,
                                self.actions.phase, self.actions.stride_m, features)
        if self.trainer is not None:
            action = self.trainer.act(step, obs)
            if action is None:
                return
        elif self.policy is None:
            action = self.actions.trot_action(decision)
        else:
            action = self.policy(obs)
        if self.commanded:
            self.actions.set_command(self._period_command)
            self.actions.set_joint_velocities(qd)
            self.actions.set_yaw(self._decision_yaw)
        if self.env_config.observation != "paper":
            self.actions.set_roll(float(obs[self.sensors["roll_pitch"]][0]))
        self.targets_prev = self.targets_now
        self.targets_now = self.pd.validate_targets(self.actions.targets(action))
        self._msg.data = array.array("d", self.targets_now.tobytes())
        self._msg.layout.data_offset = step
        self._pub.publish(self._msg)
        self.decided_step = step
        self.decisions += 1
        self.next_decision_step = (decision + 1) * self.steps_per_decision

    def _command_features(self, quat_wxyz, command: VelocityCommand) -> tuple:
        """The command observation's features at this decision, as the env builds them (heading, then command)."""
        yaw = self._decision_yaw = quat_to_rpy(*quat_wxyz)[2]
        if self._heading_fresh:
            self.heading.reset(yaw)
            self._heading_fresh = False
        else:
            self.heading.update(self._period_command, yaw, self.env_config.decision_period_s)
        self._period_command = command
        return command_features(self.actions.stride_difference_m, self.actions.swing_scale, command.forward_mps,
                                command.yaw_rate_radps, self.heading.error(yaw))

    def poll(self) -> float:
        """Start training with a reset of the sim when due, make a deaf state subscription anew; return how long the
        spin loop may block."""
        if self.trainer is not None:
            self.trainer.poll()
        now_s = time.monotonic()
        for subscription in self.state_subscriptions:
            subscription.check(now_s)
        return min(0.1, self.diagnostics.poll(now_s))


def main(args=None) -> int:
    return run_node("dqn_decision", DecisionNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
