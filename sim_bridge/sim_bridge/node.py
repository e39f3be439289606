"""sim_bridge node (Perception): the MuJoCo dog over DDS; publishes state, reward and /clock, applies joint efforts."""

from __future__ import annotations

import array
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float32, Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import Trigger

from dog_common.attitude import has_fallen
from dog_common.command import CommandInput, CommandLimits
from dog_common.params import LatencyLog, dataclass_from_values, decision_steps, step_to_stamp, write_stats
from dog_common.robots import get_robot
from dog_common.ros_common import (CLOCK_QOS, CMD_VEL_QOS, COMMAND_QOS, DESCRIPTION_QOS, DIAGNOSTICS_QOS,  # noqa: F401
                                   DIAGNOSTICS_TOPIC, EVENT_QOS, STATE_QOS, MessageGuard, MessageRejected, as_doubles,
                                   declare_parameters, diagnostic_array, diagnostic_status, float64_array,
                                   make_executor, parameter_values, run_node, take_cmd_vel)

from .node_config import EpisodeConfig, SimNodeConfig, draw_episode_seeds, episode_rng, parameter_specs
from .physics import DogPhysics, InvalidEfforts, PhysicsConfig, SimulationDiverged
from .realtime import DAMPED, LATE, WAIT, RealtimePacer
from .reward import (TASKS, CommandRewardConfig, HeadingReference, RewardConfig, compute_command_reward, compute_reward,
                     sample_physics)
from .urdf import UrdfConfig, urdf_from_model

DAMPING_FALL_S = 2.0
"""A fall within this many steps (2 sim-s) of the drives' damping state is counted as a fall in damping: the dog sank
while no executor drove it, and a returning executor cannot stand it up at once (after 0.2–0.4 s of damping at walking
speed, about 1 in 12 dogs tipped over 1.2–1.3 s after the drives came back, while the hold stood them up)."""


class SimBridgeNode(Node):
    """Perception: steps the MuJoCo dog (lockstep or realtime) and publishes what its sensors see."""

    def __init__(self, **kwargs) -> None:
        kwargs.setdefault("namespace", "dog")
        super().__init__("sim_bridge", **kwargs)
        self.specs = parameter_specs()
        self.values = declare_parameters(self, self.specs)
        self.config, self.episode_config, self.reward_config, self.command_reward_config = self._configs(self.values)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.commanded = self.config.task == "command"
        self.command_input = CommandInput(dataclass_from_values(CommandLimits, self.values), self.config.cmd_timeout_s)
        """cmd_vel, timed in sim seconds of the episode: the command of a period is taken at its first step."""
        self._heading = HeadingReference()
        self._period_command = self.command_input.current(0.0)

        self.robot = robot = get_robot(self.config.robot)
        self.physics = DogPhysics(PhysicsConfig(reset_joint_noise_rad=self.episode_config.reset_joint_noise_rad),
                                  terrain=self.episode_config.terrain_config(), robot=robot)
        self.lockstep = self.config.mode == "lockstep"
        self.steps_per_decision = decision_steps(self.episode_config.decision_period_s, robot.physics_dt_s)
        self.max_steps = int(round(self.episode_config.episode_s / robot.physics_dt_s))
        self._damping_fall_steps = round(DAMPING_FALL_S / robot.physics_dt_s)
        self._rng = episode_rng(self.config.seed)

        self._pub_joints = self.create_publisher(JointState, "joint_states", STATE_QOS)
        self._pub_imu = self.create_publisher(Imu, "imu", STATE_QOS)
        self._pub_odom = self.create_publisher(Odometry, "odom", STATE_QOS)
        self._pub_reward = self.create_publisher(Float32, "reward", EVENT_QOS)
        self._pub_terms = self.create_publisher(Float64MultiArray, "reward_terms", EVENT_QOS)
        self._pub_clock = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._pub_description = self.create_publisher(String, "robot_description", DESCRIPTION_QOS)
        self._pub_command = self.create_publisher(TwistStamped, "period_command", STATE_QOS)
        self._pub_description.publish(String(data=urdf_from_model(self.physics.model, UrdfConfig(
            robot=self.config.robot, base_link=self.config.base_frame, imu_link=self.config.imu_frame), robot)))
        self.guard = MessageGuard(self)
        # Taken serialized: the efforts come every physics step, and float64_array reads them from the bytes.
        self.guard.subscribe(Float64MultiArray, "joint_efforts", self._on_efforts, COMMAND_QOS, raw_handler=True)
        # Taken in any task: the decision node follows the command the sim publishes for each period.
        self.guard.subscribe(Twist, "cmd_vel", self._on_cmd_vel, CMD_VEL_QOS)
        self.create_service(Trigger, "reset", self._on_reset)
        self._make_messages()
        cfg = self.config
        self.pacer = RealtimePacer(robot.physics_dt_s, cfg.realtime_factor, cfg.max_catch_up_steps, cfg.max_effort_age_steps,
                                   cfg.effort_timeout_s)
        self._efforts = np.zeros(robot.num_joints)
        """realtime: the newest valid efforts (applied in the next step when fresh enough)."""
        self._late = False
        self._drives_damped = False
        self._next_diagnostics_wall = 0.0
        self.damping_falls = 0
        """Episodes that ended in a fall while the drives were in damping (no executor), not the policy's."""

        self.episode = -1
        self.step = 0
        self.finished = False
        """The episode ended and no auto reset: the sim waits for the reset service."""
        self.stale_efforts = 0
        self.total_steps = 0
        self.episode_return = 0.0
        self.last_reward = 0.0
        self.falls = 0
        self._last_publish_wall = 0.0
        self.efforts_seen = False
        """realtime: whether valid joint_efforts have arrived this episode (the clock waits for them)."""
        self.round_trip = LatencyLog()
        """lockstep: state published → its efforts received, at steps without a new decision."""
        self.decision_round_trip = LatencyLog()
        """lockstep: the same at decision steps (includes the decision node)."""
        self.lateness = LatencyLog()
        """realtime: how late each physics step ran against the wall-clock schedule."""
        self._next_status_step = 0
        self._start_episode()
        self.get_logger().info(
            f"{self.config.mode} mode, seed {self.config.seed}, {self.steps_per_decision} physics steps per decision, "
            f"episodes of {self.episode_config.episode_s} s, auto_reset={self.config.auto_reset}")

    # ----------------------------------------------------------------- parameters
    def _configs(self, values: dict):
        config, episode = dataclass_from_values(SimNodeConfig, values), dataclass_from_values(EpisodeConfig, values)
        episode.check_robot(get_robot(config.robot))
        return (config, episode, dataclass_from_values(RewardConfig, values, prefix="reward."),
                dataclass_from_values(CommandRewardConfig, values, prefix="command_reward."))

    def _on_set_parameters(self, params) -> SetParametersResult:
        values = dict(self.values)
        values.update(parameter_values(params))
        try:
            configs = self._configs(values)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.values = values
        self.config, _, self.reward_config, self.command_reward_config = configs
        self.pacer.set_realtime_factor(self.config.realtime_factor)
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- messages
    def _make_messages(self) -> None:
        cfg = self.config
        self._joint_msg = JointState()
        self._joint_msg.name = list(self.robot.joint_names)
        self._imu_msg = Imu()
        self._imu_msg.header.frame_id = cfg.imu_frame
        self._odom_msg = Odometry()
        self._odom_msg.header.frame_id = cfg.odom_frame
        self._odom_msg.child_frame_id = cfg.base_frame
        self._clock_msg = Clock()
        self._command_msg = TwistStamped()
        self._command_msg.header.frame_id = cfg.base_frame
        self._terms_msg = Float64MultiArray()
        labels = TASKS[self.config.task].term_labels
        self._terms_msg.layout.dim = [MultiArrayDimension(label=",".join(labels), size=len(labels), stride=len(labels))]

    def publish_state(self) -> None:
        """Publish joint states, IMU, odometry and /clock of the current step, all stamped with its sim time."""
        p = self.physics
        sec, nanosec = step_to_stamp(self.step, self.robot.physics_dt_ns)
        js = self._joint_msg
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nanosec
        js.position = as_doubles(p.joint_positions_view)
        js.velocity = as_doubles(p.joint_velocities_view)
        js.effort = as_doubles(p.ctrl_view)
        imu = self._imu_msg
        imu.header.stamp.sec, imu.header.stamp.nanosec = sec, nanosec
        w, x, y, z = p.imu_orientation_wxyz.tolist()
        o = imu.orientation
        o.w, o.x, o.y, o.z = w, x, y, z
        gx, gy, gz = p.imu_angular_velocity_radps.tolist()
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = gx, gy, gz
        ax, ay, az = p.imu_linear_acceleration_mps2.tolist()
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = ax, ay, az
        od = self._odom_msg
        od.header.stamp.sec, od.header.stamp.nanosec = sec, nanosec
        qpos = p.data.qpos
        pose = od.pose.pose
        pose.position.x, pose.position.y, pose.position.z = float(qpos[0]), float(qpos[1]), float(qpos[2])
        pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = (float(v) for v in qpos[3:7])
        rot = p.data.xmat[p.torso_body_id].reshape(3, 3)
        vx, vy, vz = (rot.T @ p.data.qvel[0:3]).tolist()
        twist = od.twist.twist
        twist.linear.x, twist.linear.y, twist.linear.z = vx, vy, vz
        wx, wy, wz = p.data.qvel[3:6].tolist()
        twist.angular.x, twist.angular.y, twist.angular.z = wx, wy, wz
        self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = sec, nanosec
        if self.step % self.steps_per_decision == 0:
            # First: the decision node of this step's state acts on the command the reward scores for the period.
            cmd = self._command_msg
            cmd.header.stamp.sec, cmd.header.stamp.nanosec = sec, nanosec
            cmd.twist.linear.x, cmd.twist.angular.z = self._period_command
            self._pub_command.publish(cmd)
        self._pub_imu.publish(imu)
        self._last_publish_wall = time.perf_counter()
        self._pub_joints.publish(js)
        self._pub_odom.publish(od)
        self._pub_clock.publish(self._clock_msg)

    def _publish_reward(self, terms, fell: bool, truncated: bool) -> None:
        self._pub_reward.publish(Float32(data=float(terms[4])))
        msg = self._terms_msg
        msg.layout.data_offset = self.step
        extra = [float(terms[5]) if len(terms) > 5 else 0.0] if self.commanded else []
        msg.data = array.array("d", [float(v) for v in terms[:5]] + [float(fell), float(truncated)] + extra)
        self._pub_terms.publish(msg)

    def _on_cmd_vel(self, msg: Twist) -> None:
        take_cmd_vel(self.get_logger(), self.command_input, msg, self.step * self.robot.physics_dt_s)

    # ----------------------------------------------------------------- episodes and stepping
    def _start_episode(self) -> None:
        physics_seed, _push_seed = draw_episode_seeds(self._rng)
        self.physics.reset(physics_seed)
        self.episode += 1
        self.command_input.restart_clock(self.step * self.robot.physics_dt_s)
        self.step = 0
        self.finished = False
        self.episode_return = 0.0
        self._period_start = sample_physics(self.physics)
        self._heading.reset(self._period_start.yaw_rad)
        self._period_command = self.command_input.current(0.0)
        self._next_status_step = max(1, round(self.config.status_period_s / self.robot.physics_dt_s))
        now = time.perf_counter()
        self.pacer.stop(now)
        self.pacer.new_episode()
        self.pacer.damping = False
        self._drives_damped = False
        self._damped_step = -1
        """Last step of this episode taken with the drives in damping (-1: none)."""
        self._late = False
        self.efforts_seen = not self.config.wait_for_efforts
        if not self.lockstep and self.efforts_seen:
            self.pacer.start(now)
        self.publish_state()

    def _fallen(self) -> bool:
        roll, pitch, _ = self.physics.rpy_rad
        cfg = self.episode_config
        return has_fallen(self.physics.torso_height_above_ground_m, roll, pitch, cfg.fall_height_m, cfg.fall_angle_rad)

    def _end_episode(self, reason: str) -> None:
        if reason == "fell" and self._damped_step >= 0 and self.step - self._damped_step <= self._damping_fall_steps:
            self.damping_falls += 1
            reason = "fell with the drives in damping: no joint_efforts"
        self.get_logger().info(f"episode {self.episode} ended ({reason}) at t={self.step * self.robot.physics_dt_s:.2f} s, "
                               f"x={self.physics.torso_position_m[0]:.3f} m, return {self.episode_return:.2f}")
        if self.config.auto_reset:
            self._start_episode()
        else:
            self.finished = True
            self.pacer.stop(time.perf_counter())

    def advance(self, efforts=None) -> None:
        """One physics step (with `efforts` if given, else the efforts held), then the period's reward and the state."""
        try:
            self.physics.step(efforts)
        except SimulationDiverged as exc:
            self.get_logger().error(f"{exc}; ending the episode as a fall")
            self.step += 1
            self.total_steps += 1
            self.falls += 1
            self._publish_reward((0.0, 0.0, 0.0, 0.0, 0.0), True, False)
            self._end_episode("diverged")
            return
        self.step += 1
        self.total_steps += 1
        if self.step % self.steps_per_decision == 0:
            end = sample_physics(self.physics)
            if self.commanded:
                c = self._period_command
                dt_s = self.episode_config.decision_period_s
                terms = compute_command_reward(self._period_start, end, c.forward_mps, c.yaw_rate_radps, dt_s,
                                               self.command_reward_config, self.reward_config,
                                               self._heading.update(c, end.yaw_rad, dt_s))
            else:
                terms = compute_reward(self._period_start, end, self.reward_config)
            self._period_command = self.command_input.current(self.step * self.robot.physics_dt_s)
            self._period_start = end
            fell = self._fallen()
            truncated = not fell and self.step >= self.max_steps
            self.last_reward = float(terms.r_total)
            self.episode_return += self.last_reward
            self._publish_reward(terms, fell, truncated)
            self.publish_state()
            self._log_status()
            if fell or truncated:
                self.falls += int(fell)
                self._end_episode("fell" if fell else "time limit")
            return
        self.publish_state()

    def _log_status(self) -> None:
        period = self.config.status_period_s
        if period <= 0 or self.step < self._next_status_step:
            return
        self._next_status_step = self.step + max(1, round(period / self.robot.physics_dt_s))
        x, y, z = self.physics.torso_position_m.tolist()
        timing = ""
        if not self.lockstep:
            st = self.pacer.stats
            timing = f"  rtf={st.rtf_last:.2f}  slipped={st.slipped_steps}" + ("  DAMPING" if self.pacer.damping else "")
        self.get_logger().info(f"episode {self.episode} t={self.step * self.robot.physics_dt_s:6.2f} s  x={x:7.3f} m  "
                               f"height={z:.3f} m  reward={self.last_reward:6.3f}  return={self.episode_return:8.2f}{timing}")

    # ----------------------------------------------------------------- callbacks
    @property
    def rejected_efforts(self) -> int:
        return self.guard.topic_total("joint_efforts")

    def _on_efforts(self, data: bytes) -> None:
        tag, values = float64_array(data)
        try:
            efforts = self.physics.validate_efforts(values)
        except InvalidEfforts as exc:
            raise MessageRejected(exc.reason, f"rejected joint_efforts: {exc}; keeping the last valid efforts") from None
        if self.finished:
            return
        tag = int(tag)
        if not self.lockstep:
            self._offer_realtime(efforts, tag)
            return
        if tag != self.step:
            self.stale_efforts += 1
            return
        log = self.decision_round_trip if self.step % self.steps_per_decision == 0 else self.round_trip
        log.add(time.perf_counter() - self._last_publish_wall)
        self.advance(efforts)

    def _offer_realtime(self, efforts: np.ndarray, tag: int) -> None:
        if tag > self.step or tag < self.pacer.effort_tag:
            self.stale_efforts += 1
            return
        now = time.perf_counter()
        self._efforts[:] = efforts
        if self.pacer.offer(tag, self.step, now):
            self.get_logger().info("joint_efforts again: the drives leave damping, normal stepping resumes")
        if not self.efforts_seen and self.pacer.fresh(tag, self.step):
            self.efforts_seen = True
            self.pacer.start(now)
            if self.episode == 0:
                self.get_logger().info("first joint_efforts arrived: the realtime clock runs")
        self._run_realtime(now)

    def stats(self) -> dict:
        """Timing statistics of this run."""
        return {"mode": self.config.mode, "executor": self.config.executor, "total_steps": self.total_steps,
                "dropped_steps": self.pacer.stats.slipped_steps, "round_trip": self.round_trip.summary(),
                "decision_round_trip": self.decision_round_trip.summary(), "realtime_lateness": self.lateness.summary(),
                "realtime": self.pacer.stats.summary(time.perf_counter(), self.robot.physics_dt_s),
                "rejected_efforts": self.rejected_efforts, "stale_efforts": self.stale_efforts,
                "episodes": self.episode + 1, "falls": self.falls, "damping_falls": self.damping_falls,
                "rejected_messages": self.guard.diagnostic_values()}

    def _on_reset(self, request, response):
        self._start_episode()
        response.success = True
        response.message = f"episode {self.episode} started"
        return response

    # ----------------------------------------------------------------- driving
    def poll(self) -> float:
        """Do what is due now (realtime steps, resends, diagnostics); return the seconds until the next thing is due."""
        now = time.perf_counter()
        wait = self._publish_diagnostics(now)
        if self.lockstep or not self.efforts_seen or self.finished:
            resend = self._last_publish_wall + self.config.lockstep_resend_s - now
            if resend <= 0.0:
                if not self.finished:
                    self.publish_state()
                resend = self.config.lockstep_resend_s
            return min(wait, resend)
        return min(wait, self._run_realtime(now))

    def _run_realtime(self, now: float) -> float:
        """Take the physics steps that are due and allowed; return the seconds until the next check."""
        pacer = self.pacer
        while not self.finished and self.efforts_seen:
            was_damping = pacer.damping
            action, value = pacer.due(now, self.step)
            if action == WAIT:
                return value
            if action == LATE:
                if not self._late:
                    self._late = True
                    pacer.late()
                resend = self._last_publish_wall + self.config.lockstep_resend_s - now
                if resend <= 0.0:
                    self.publish_state()
                    resend = self.config.lockstep_resend_s
                return min(value, resend)
            self._late = False
            self.lateness.add(now - pacer.next_tick_wall)
            if action == DAMPED:
                if not was_damping:
                    self.get_logger().warning(
                        f"no usable joint_efforts for {self.config.effort_timeout_s} s: drives in damping "
                        f"(zero effort, joint damping +{self.config.damping_nms_per_rad} N·m·s/rad), the world runs on")
                    self.physics.set_drive_damping(self.config.damping_nms_per_rad)
                    self._drives_damped = True
                pacer.stepped(now, None)
                self._damped_step = self.step + 1
                self.advance()
            else:
                if self._drives_damped:
                    self.physics.set_drive_damping(0.0)
                    self._drives_damped = False
                pacer.stepped(now, int(value))
                self.advance(self._efforts)
            now = time.perf_counter()
        return self.config.lockstep_resend_s

    def _publish_diagnostics(self, now: float) -> float:
        """Publish /diagnostics when due; return the seconds until the next."""
        period = self.config.diagnostics_period_s
        if period <= 0.0:
            return 1.0
        if now < self._next_diagnostics_wall:
            return self._next_diagnostics_wall - now
        self._next_diagnostics_wall = now + period
        st = self.pacer.stats
        self.pacer.stats.tick(now, self.robot.physics_dt_s)
        values = {"mode": self.config.mode, "episode": self.episode, "sim_time_s": round(self.step * self.robot.physics_dt_s, 3),
                  "falls": self.falls, "damping_falls": self.damping_falls, "rejected_efforts": self.rejected_efforts,
                  "stale_efforts": self.stale_efforts, **self.guard.diagnostic_values()}
        level, message = 0, "lockstep" if self.lockstep else "realtime"
        if not self.lockstep:
            values.update({"realtime_factor_target": self.config.realtime_factor,
                           "realtime_factor": st.rtf_last, "realtime_factor_mean": st.rtf_mean(now, self.robot.physics_dt_s),
                           "realtime_factor_min_window": st.rtf_min, "slipped_steps": st.slipped_steps,
                           "late_waits": st.late_waits, "max_effort_age_steps": st.max_effort_age_steps,
                           "window_max_effort_age_steps": st.window_max_age_steps, "damping": self.pacer.damping,
                           "damped_steps": st.damped_steps, "watchdog_trips": st.watchdog_trips})
            if self.pacer.damping:
                level, message = 2, "no joint_efforts: drives in damping"
            elif not self.efforts_seen:
                level, message = 1, "waiting for the first joint_efforts"
            elif st.rtf_last < 0.9 * self.config.realtime_factor:
                level, message = 1, f"real-time factor {st.rtf_last:.2f} (efforts late: sim time slips)"
            else:
                message = f"real-time factor {st.rtf_last:.2f}"
        status = diagnostic_status(f"{self.get_fully_qualified_name()}: simulation", level, message, values)
        self._pub_diagnostics.publish(diagnostic_array(self, status))
        return period


def main(args=None) -> int:
    return run_node("sim_bridge", SimBridgeNode, lambda node: write_stats(node.config.stats_path, node.stats()), args)


if __name__ == "__main__":
    sys.exit(main())
