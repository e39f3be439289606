"""Realtime over DDS in one process: late efforts make sim time wait, the damping watchdog, the sim-time hold, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from test_ros_harness import InProcessDog


class Responder:
    """An executor stand-in on the dog's context: answers each joint state with PD-hold efforts while `answer` is set."""

    def __init__(self, dog: InProcessDog) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from dog_common.ros_common import COMMAND_QOS, DIAGNOSTICS_QOS, STATE_QOS
        from dog_common.params import stamp_to_step

        self._stamp_to_step = stamp_to_step
        self._msg_type = Float64MultiArray
        self.node = Node("responder", namespace=dog.namespace, context=dog.context)
        self.pub = self.node.create_publisher(Float64MultiArray, "joint_efforts", COMMAND_QOS)
        self.node.create_subscription(JointState, "joint_states", self._on_state, STATE_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, DIAGNOSTICS_QOS)
        self.home = dog.sim.physics.home_joint_positions_rad
        self.answer = True
        self.answered = 0
        self.diagnostics: list[tuple[int, str, dict]] = []
        dog.spinner.add_node(self.node)

    def _on_state(self, msg) -> None:
        if not self.answer:
            return
        q, qd = np.array(msg.position), np.array(msg.velocity)
        out = self._msg_type()
        out.data = [float(v) for v in 300.0 * (self.home - q) - 8.0 * qd]
        out.layout.data_offset = self._stamp_to_step(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.pub.publish(out)
        self.answered += 1

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            self.diagnostics.append((status.level[0], status.message, {kv.key: kv.value for kv in status.values}))


REALTIME_SIM = {"mode": "realtime", "auto_reset": False, "episode_s": 120.0, "diagnostics_period_s": 0.2}


def test_late_efforts_make_sim_time_wait_instead_of_running_open_loop():
    with InProcessDog(sim=REALTIME_SIM, nodes=("sim",), probe=False) as dog:
        sim, r = dog.sim, Responder(dog)
        assert dog.spin_until(lambda: sim.step >= 250, 10.0)
        r.answer = False
        dog.spin(0.05)
        frozen_at = sim.step
        dog.spin(0.3)
        assert sim.step - frozen_at <= 0, f"no efforts: sim time must wait; it ran {sim.step - frozen_at} steps"
        assert not sim.pacer.damping, "0.35 s is below effort_timeout_s"
        r.answer = True
        assert dog.spin_until(lambda: sim.step >= frozen_at + 250, 10.0), "stepping resumes with the efforts"
        st = sim.pacer.stats
        assert st.max_effort_age_steps <= sim.config.max_effort_age_steps
        assert st.slipped_steps >= 100, f"a 0.35 s stall slips ~170 steps, counted {st.slipped_steps}"
        assert st.late_waits >= 1
        assert sim.physics.torso_height_m > 0.6


def test_watchdog_damps_the_drives_then_normal_stepping_resumes():
    with InProcessDog(sim=REALTIME_SIM, nodes=("sim",), probe=False) as dog:
        sim, r = dog.sim, Responder(dog)
        assert dog.spin_until(lambda: sim.step >= 250, 10.0)
        r.answer = False
        assert dog.spin_until(lambda: sim.pacer.damping, 2.0), "no efforts for effort_timeout_s: damping"
        at = sim.step
        assert dog.spin_until(lambda: sim.step >= at + 100, 3.0), "in damping the world runs on"
        physics = sim.physics
        assert np.all(physics.applied_efforts_nm == 0.0), "the drives apply no effort"
        damping = physics.model.dof_damping[6:] - physics.joint_damping_nms_per_rad
        assert np.allclose(damping, sim.config.damping_nms_per_rad), "they damp the joints instead"
        assert np.max(np.abs(physics.joint_velocities_radps)) < 5.0, "stable damping, no chatter"
        assert dog.spin_until(lambda: any(level == 2 and "damping" in m for level, m, _ in r.diagnostics), 2.0)
        r.answer = True
        assert dog.spin_until(lambda: not sim.pacer.damping and sim.step > at + 200, 2.0), "fresh efforts end the damping"
        assert np.allclose(physics.model.dof_damping[6:], physics.joint_damping_nms_per_rad)
        assert sim.pacer.stats.watchdog_trips == 1 and sim.pacer.stats.damped_steps >= 100
        assert dog.spin_until(lambda: any(level == 0 for level, _, _ in r.diagnostics[-2:]), 3.0)
        level, _, values = r.diagnostics[-1]
        assert values["damping"] == "False" and int(values["watchdog_trips"]) == 1
        assert 0.5 < float(values["realtime_factor"]) < 1.5


def test_diagnostics_report_the_achieved_realtime_factor():
    sim_params = dict(REALTIME_SIM, realtime_factor=0.5)
    with InProcessDog(sim=sim_params, nodes=("sim",), probe=False) as dog:
        sim, r = dog.sim, Responder(dog)
        # A window in which the busy machine answered some efforts late runs slower than the target (the sim waits
        # for them), so the check waits for a window that ran at the target rather than taking the last one.
        def at_half() -> bool:
            return (sim.pacer.stats.windows >= 2 and len(r.diagnostics) >= 3
                    and float(r.diagnostics[-1][2]["realtime_factor"]) == pytest.approx(0.5, abs=0.05))

        assert dog.spin_until(at_half, 20.0), f"achieved {[d[2]['realtime_factor'] for d in r.diagnostics[-5:]]}"
        _, message, values = r.diagnostics[-1]
        assert float(values["realtime_factor_target"]) == 0.5
        assert int(values["max_effort_age_steps"]) == 0 and values["mode"] == "realtime"
        from rclpy.parameter import Parameter

        assert sim.set_parameters([Parameter("realtime_factor", value=1.0)])[0].successful
        n = sim.pacer.stats.windows
        assert dog.spin_until(lambda: sim.pacer.stats.windows >= n + 2
                              and sim.pacer.stats.rtf_last == pytest.approx(1.0, abs=0.1), 20.0), \
            f"realtime_factor changes at run time (last window {sim.pacer.stats.rtf_last})"


def test_realtime_hold_comes_within_two_decision_periods_of_sim_time():
    # A slow clock (0.25) makes 0.1 sim-s last 0.4 wall-s: the hold follows sim time, not wall time.
    # With the wait for fresh targets off; the next test has it on.
    sim_params = dict(REALTIME_SIM, realtime_factor=0.25)
    with InProcessDog(sim=sim_params, executor={"mode": "realtime", "max_target_age_steps": 0},
                      nodes=("sim", "executor")) as dog:
        sim, ex, probe = dog.sim, dog.executor, dog.probe
        assert dog.spin_until(lambda: sim.step > 50, 10.0)
        home = sim.physics.home_joint_positions_rad
        for _ in range(5):
            tag = sim.step
            probe.publish(probe.pub_targets, home + 0.01, tag=tag)
            assert dog.spin_until(lambda: ex.targets_step == tag, 2.0)
            assert dog.spin_until(lambda: sim.step >= tag + 25, 2.0)
        assert not ex.holding
        arrived = ex.targets_arrival_step
        assert dog.spin_until(lambda: ex.timed_out, 5.0)
        held_after = ex.hold_start_step - arrived
        assert 50 <= held_after <= 52, f"hold {held_after} steps after the last targets (two decision periods: 50)"
        assert np.allclose(ex.hold_pose_rad, sim.physics.joint_positions_rad, atol=0.05), "the measured pose is latched"
        assert dog.spin_until(lambda: sim.step > ex.hold_start_step + 150, 5.0)
        assert sim.physics.torso_height_m > 0.6 and sim.falls == 0
        probe.publish(probe.pub_targets, home, tag=sim.step)
        assert dog.spin_until(lambda: not ex.holding, 2.0), "valid targets end the hold"
        assert ex.holds == 1


def test_stale_targets_make_sim_time_wait_then_hold():
    with InProcessDog(sim=REALTIME_SIM, executor={"mode": "realtime", "target_timeout_s": 0.6},
                      nodes=("sim", "executor")) as dog:
        sim, ex, probe = dog.sim, dog.executor, dog.probe
        limit = ex.config.max_target_age_steps
        assert dog.spin_until(lambda: sim.step > 50, 10.0)
        home = sim.physics.home_joint_positions_rad
        tag = sim.step
        probe.publish(probe.pub_targets, home, tag=tag)
        assert dog.spin_until(lambda: ex.targets_step == tag, 2.0)
        assert dog.spin_until(lambda: ex.pending is not None, 2.0)
        dog.spin(0.3)
        slack = 1 + sim.config.max_effort_age_steps  # the state waiting for efforts, and the efforts' allowed age
        assert tag + limit <= sim.step <= tag + limit + slack, "sim time waits for targets at most max_target_age_steps old"
        assert not ex.holding and ex.stale_waits == 1
        fresh = sim.step
        probe.publish(probe.pub_targets, home, tag=fresh)
        assert dog.spin_until(lambda: sim.step > fresh + 10, 2.0), "fresh targets release the wait"
        assert ex.holds == 0 and ex.max_target_age_used <= limit
        assert dog.spin_until(lambda: ex.timed_out, 5.0)
        assert ex.hold_start_step - fresh <= limit + slack, "the hold comes before the targets are much older than the limit"
        held = ex.hold_start_step
        assert dog.spin_until(lambda: sim.step > held + 100, 5.0), "the held dog runs on in realtime"
        assert sim.falls == 0 and ex.holds == 1


def test_targets_outside_the_joint_range_are_rejected_whole_by_reason():
    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0}, nodes=("sim", "executor")) as dog:
        sim, ex, probe = dog.sim, dog.executor, dog.probe
        assert dog.spin_until(lambda: sim.step >= 30, 10.0)
        tol = ex.config.target_tolerance_rad
        near = ex.upper_rad + 0.8 * tol
        probe.publish(probe.pub_targets, near, tag=sim.step)
        assert dog.spin_until(lambda: ex.targets_step >= 0, 5.0)
        assert np.array_equal(ex.targets_rad, ex.upper_rad), "within the tolerance: clamped to the range"
        kept = ex.targets_rad.copy()
        far = ex.stance_rad.copy()
        far[4] = ex.upper_rad[4] + 1.2 * tol
        bad = [far, [1e9] * 12, [math.nan] + [0.0] * 11, [0.0] * 11]
        for values in bad:
            probe.publish(probe.pub_targets, values, tag=sim.step)
            dog.spin(0.05)
        assert dog.spin_until(lambda: ex.rejected_targets == 4, 5.0)
        assert dict(ex.rejected_by_reason) == {"out_of_range": 2, "non_finite": 1, "length": 1}
        assert np.array_equal(ex.targets_rad, kept), "the last valid targets stay"


def test_gains_are_range_checked_by_name_and_take_twelve_values():
    from rclpy.parameter import Parameter

    twelve = [300.0] * 11 + [320.0]
    with InProcessDog(executor={"kd_nms_per_rad": [8.0] * 12}, nodes=("executor",), probe=False) as dog:
        ex = dog.executor
        assert np.array_equal(ex.pd.kd, np.full(12, 8.0)), "12 values from the parameter file"
        result = ex.set_parameters([Parameter("kp_nm_per_rad", value=0.0)])[0]
        assert not result.successful
        assert result.reason.startswith("parameter kp_nm_per_rad:") and "[200, 600]" in result.reason
        assert "kd_nms_per_rad" not in result.reason and "target_timeout_s" not in result.reason
        assert not ex.set_parameters([Parameter("kd_nms_per_rad", value=[8.0] * 11 + [50.0])])[0].successful
        assert not ex.set_parameters([Parameter("kp_nm_per_rad", value=[300.0] * 11)])[0].successful, "11 values"
        assert ex.set_parameters([Parameter("kp_nm_per_rad", value=twelve)])[0].successful
        assert np.array_equal(ex.pd.kp, np.array(twelve))
        assert ex.set_parameters([Parameter("kp_nm_per_rad", value=250.0)])[0].successful
        assert np.array_equal(ex.pd.kp, np.full(12, 250.0))
        assert not ex.set_parameters([Parameter("hold_after_s", value=0.04)])[0].successful, "shorter than a period"
    with pytest.raises(ValueError, match="parameter torque_limit_nm"):
        InProcessDog(executor={"torque_limit_nm": 500.0}, nodes=("executor",), probe=False)


def test_decision_node_restarts_the_gait_after_a_hold_once_the_dog_is_still():
    with InProcessDog(sim={"mode": "realtime", "auto_reset": False, "episode_s": 60.0},
                      executor={"mode": "realtime"}) as dog:
        sim, decision = dog.sim, dog.decision
        cfg = decision.config
        assert dog.spin_until(lambda: decision.decisions > 20, 10.0)
        dog.spinner.remove_node(decision)  # the decision node stalls for 0.4 s
        stalled_at = sim.step
        dog.nodes.remove(decision)
        assert dog.spin_until(lambda: dog.executor.timed_out, 2.0)
        assert dog.spin_until(lambda: sim.step > stalled_at + 200, 3.0)
        dog.spinner.add_node(decision)
        dog.nodes.append(decision)
        assert dog.spin_until(lambda: decision.restarts == 1, 2.0)
        resumed_at, decisions = sim.step, decision.decisions
        still = {}  # sim step -> still, while the executor holds

        def sample():
            p = sim.physics
            still[sim.step] = still.get(sim.step, True) and bool(
                np.max(np.abs(p.joint_velocities_radps)) < cfg.still_joint_velocity_radps
                and np.max(np.abs(p.imu_angular_velocity_radps)) < cfg.still_angular_velocity_radps)
            return not dog.executor.holding

        assert dog.spin_until(sample, 15.0), "the gait restarts"
        restart, period = dog.executor.targets_step, decision.steps_per_decision
        window = round(cfg.restart_still_s / 0.002)
        assert resumed_at + window <= restart <= resumed_at + round(cfg.restart_stand_s / 0.002) + period
        def still_until(end: int, margin: int) -> bool:
            seen = [still[step] for step in range(end - window + margin, end - margin) if step in still]
            return len(seen) > window // 4 and all(seen)  # the test's spins sample fewer steps on a loaded machine

        # The restart comes at the first decision after the dog has been still for restart_still_s.
        assert any(still_until(end, 3) for end in range(restart - period, restart + 1)), \
            "it lets the executor hold until the dog has been still for restart_still_s"
        assert not any(still_until(end, -3) for end in range(resumed_at + window, restart - period - 3)), \
            "and no longer"
        assert decision.decisions == decisions + 1
        assert decision.actions.stride_m <= 0.05, "from the stance, with its ramp"
        assert dog.spin_until(lambda: sim.step > restart + 1500, 6.0)
        assert sim.falls == 0
