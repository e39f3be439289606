"""cmd_vel over DDS (in one process, private Context): a turn command turns the dog in /dog/odom, lockstep parity of the
command task with the env, and bad, clamped and stale commands."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from test_ros_harness import InProcessDog

COMMAND_ENV = dict(task="command", action_set="steering", observation="command")


def command_policy(tmp_path, turn_gait: str = "trot"):
    """An untrained command-task DQN (its decisions depend on every observation entry)."""
    from dog_learning import checkpoint as ckpt
    from dqn_decision.actions import SteeringConfig
    from dog_learning.agent import DQNAgent, DQNConfig
    from dog_learning.env import EnvConfig
    from dqn_decision.observation import observation_size

    agent = DQNAgent(observation_size("command"), 9, DQNConfig(hidden_sizes=(16,)), seed=3)
    contract = ckpt.policy_contract(EnvConfig(**COMMAND_ENV, steering=SteeringConfig(turn_gait=turn_gait)))
    return ckpt.save_policy(agent, tmp_path / "command.safetensors", contract)


class Teleop:
    """Publishes a Twist on cmd_vel every 0.1 s of wall time, as `ros2 topic pub -r 10` does."""

    def __init__(self, probe, forward_mps: float, yaw_rate_radps: float) -> None:
        from geometry_msgs.msg import Twist

        self.pub = probe.node.create_publisher(Twist, "cmd_vel", 10)
        self.msg = Twist()
        self.set(forward_mps, yaw_rate_radps)
        self.next_s = 0.0

    def set(self, forward_mps: float, yaw_rate_radps: float) -> None:
        self.msg.linear.x, self.msg.angular.z = float(forward_mps), float(yaw_rate_radps)

    def tick(self) -> None:
        if time.perf_counter() >= self.next_s:
            self.pub.publish(self.msg)
            self.next_s = time.perf_counter() + 0.1


def spin_with(dog, teleop, done, timeout_s):
    return dog.spin_until(lambda: (teleop.tick(), done())[1], timeout_s)


def yaw_rate_from_odom(odom, t0, t1):
    """Mean yaw rate between sim times t0 and t1 from the odometry's quaternions."""
    rows = [(t, yaw) for t, yaw in odom if t0 <= t <= t1]
    yaw = np.unwrap([y for _, y in rows])
    return (yaw[-1] - yaw[0]) / (rows[-1][0] - rows[0][0])


def test_a_turn_command_on_cmd_vel_turns_the_dog():
    """Lockstep, policy:=steering at 0.5 m/s: straight, then ±0.1 rad/s; the strides and the odometry's yaw follow.

    The turn is weak on this pitch-only dog (see docs/velocity_commands.md), so the test asks for the signs, not for the rate.
    """
    from nav_msgs.msg import Odometry

    from dog_common.attitude import quat_to_rpy
    from dog_common.ros_common import STATE_QOS

    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0, "task": "command"},
                      decision={"policy": "steering"}) as dog:
        odom, diffs = [], {}

        def on_odom(msg):
            o = msg.pose.pose.orientation
            odom.append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, quat_to_rpy(o.w, o.x, o.y, o.z)[2]))

        dog.probe.node.create_subscription(Odometry, "odom", on_odom, STATE_QOS)
        teleop = Teleop(dog.probe, 0.5, 0.0)
        for name, yaw_cmd, until in (("straight", 0.0, 1500), ("left", 0.1, 3500), ("right", -0.1, 5500)):
            teleop.set(0.5, yaw_cmd)
            assert spin_with(dog, teleop, lambda: dog.sim.step >= until, 60.0)
            diffs[name] = dog.decision.actions.stride_difference_m
        assert dog.sim.falls == 0
        assert diffs["straight"] == 0.0 and diffs["left"] > 0.01 and diffs["right"] < -0.01
        straight, left, right = (yaw_rate_from_odom(odom, a, b) for a, b in ((1.0, 3.0), (4.0, 7.0), (8.0, 11.0)))
        # Measured: about +0.006 and -0.009 to -0.019 rad/s (the map falls at larger turns, in lockstep too).
        assert abs(straight) < 0.002 and left > 0.003 and right < -0.004 and left - right > 0.01, (straight, left, right)
        labels = dog.probe.reward_terms[-1][2].split(",")
        assert labels == ["r_track_forward", "r_roll", "r_pitch", "r_step", "r_total", "fell", "truncated", "r_track_yaw"]


@pytest.mark.parametrize("turn_gait", ["trot", "bound"])
def test_lockstep_command_task_equals_the_env(tmp_path, turn_gait):
    """A DQN over DDS under a constant cmd_vel: the trajectory and every reward term are the env's.

    The trot's roll reflex (from the observed roll) and the bound's heading loop (from the IMU's yaw) act over DDS
    as in the env."""
    from std_srvs.srv import Trigger

    from dog_learning.env import EnvConfig

    from dqn_decision.command import Segment
    from dog_learning.env import BionicDogEnv
    from dog_common.command import VelocityCommand

    seed, command = 4, VelocityCommand(0.6, 0.2)
    path = command_policy(tmp_path, turn_gait=turn_gait)
    with InProcessDog(sim={"auto_reset": False, "episode_s": 5.0, "task": "command", "seed": seed,
                           "cmd_timeout_s": 30.0},
                      decision={"policy": str(path)}) as dog:
        teleop = Teleop(dog.probe, *command)
        # The first episode began before the command came: start the next one with the command in place, once the
        # first has ended (reset mid-episode, targets of the old episode still in flight can carry the step tag of one
        # in the new: lockstep matches tags, not episodes).
        assert spin_with(dog, teleop, lambda: dog.sim.command_input.received and dog.sim.finished, 60.0)
        dog.sim._on_reset(Trigger.Request(), Trigger.Response())
        start = len(dog.probe.reward_terms)
        assert spin_with(dog, teleop, lambda: dog.sim.finished, 120.0)
        # The previous episode's last reward may still arrive after `start`: the episode's are the last 100, up to
        # the one flagged truncated.
        assert dog.spin_until(lambda: len(dog.probe.reward_terms) - start >= 100
                              and dog.probe.reward_terms[-1][1][6] == 1.0, 10.0)
        ros_terms = [v for tag, v, _ in dog.probe.reward_terms[start:]][-100:]
        ros_xyz, ros_q = dog.sim.physics.torso_position_m, dog.sim.physics.joint_positions_rad
        env = BionicDogEnv(EnvConfig.from_controller(dog.decision.env_config, episode_s=5.0))
        policy = dog.decision.policy
    env.reset(seed=seed)
    obs, _ = env.reset(options={"schedule": (Segment("constant", 5.0, command),)})
    rows, done = [], False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        done = terminated or truncated
        rows.append([info["r_track_forward"], info["r_roll"], info["r_pitch"], info["r_step"], reward, float(terminated),
                     float(truncated), info["r_track_yaw"]])
    assert len(ros_terms) == len(rows) == 100
    assert np.max(np.abs(ros_xyz - env.physics.torso_position_m)) < 1e-3
    assert np.max(np.abs(ros_q - env.physics.joint_positions_rad)) < 1e-6
    np.testing.assert_allclose(np.array(ros_terms), np.array(rows), rtol=0, atol=1e-9)
    assert abs(env.physics.yaw_rad) > 0.05, "the policy turned: the heading and command inputs took part"


def test_bad_clamped_and_stale_cmd_vel(capfd):
    """NaN is rejected whole, out of range is clamped and logged, and a command taken more than cmd_timeout_s of sim
    time before a period's start is a stop for the period, in the sim's reward and for the decision node alike."""
    from geometry_msgs.msg import Twist, TwistStamped

    from dog_common.params import stamp_to_step
    from dog_common.ros_common import STATE_QOS

    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0, "task": "command", "cmd_timeout_s": 0.5},
                      decision={"policy": "steering"}) as dog:
        sim, decision = dog.sim, dog.decision
        pub = dog.probe.node.create_publisher(Twist, "cmd_vel", 10)
        inp = sim.command_input
        periods = {}
        dog.probe.node.create_subscription(TwistStamped, "period_command", lambda m: periods.__setitem__(
            stamp_to_step(m.header.stamp.sec, m.header.stamp.nanosec), (m.twist.linear.x, m.twist.angular.z)), STATE_QOS)
        used = {}
        features = decision._command_features
        decision._command_features = lambda quat, command: (used.__setitem__(decision.state[0], tuple(command)),
                                                             features(quat, command))[1]

        def send(x, z):
            msg = Twist()
            msg.linear.x, msg.angular.z = x, z
            msg.linear.y = 5.0  # ignored
            pub.publish(msg)

        assert dog.spin_until(lambda: (send(0.4, 0.1), inp.received > 0)[1], 10.0)
        taken_step = sim.step
        assert inp.command == (0.4, 0.1)
        for bad in ((math.nan, 0.0), (0.3, math.inf)):
            count = inp.rejected
            assert dog.spin_until(lambda: (send(*bad), inp.rejected > count)[1], 5.0)
        assert inp.command == (0.4, 0.1), "the last valid command stays"
        assert dog.spin_until(lambda: (send(3.0, -2.0), inp.command == (1.0, -0.5))[1], 5.0)
        assert inp.clamped >= 1
        dog.spin(0.1)  # whatever is still queued arrives
        received, last_step = inp.received, sim.step
        last_s = inp.received_s
        timeout_steps = round(0.5 / sim.robot.physics_dt_s)
        # No more commands: the last one stays for the periods starting up to cmd_timeout_s of sim time after it was
        # taken, then the sim scores a stop and the decision node stops.
        assert dog.spin_until(lambda: sim.step >= last_step + timeout_steps + 4 * sim.steps_per_decision, 60.0)
        dog.spin(0.2)
        assert inp.received == received
        # Taken at step `taken` (the sim's state of that step out), it is in force from the next period's start on.
        taken, period = round(last_s / sim.robot.physics_dt_s), sim.steps_per_decision
        fresh = [step for step in sorted(periods) if taken < step <= taken + timeout_steps]
        stale = [step for step in sorted(periods) if step > taken + timeout_steps]
        assert len(fresh) == len(range(taken // period * period + period, taken + timeout_steps + 1, period)) and stale
        assert all(periods[step] == (1.0, -0.5) for step in fresh), {s: periods[s] for s in fresh}
        assert all(periods[step] == (0.0, 0.0) for step in stale), "stale: stop"
        assert {s: used[s] for s in used if s >= taken_step} == {s: periods[s] for s in periods if s in used and s >= taken_step}, \
            "the decision node acted on the sim's period commands"
        assert sim.command_input.rejected >= 1
    err = capfd.readouterr().err
    assert "rejected cmd_vel" in err and "cmd_vel clamped to 1.00 m/s, -0.50 rad/s" in err


def test_the_reward_scores_the_command_the_policy_acted_on(monkeypatch):
    """cmd_vel changing every few milliseconds: each period's reward tracks exactly the command the decision node
    used for it (the sim and the decision node each took cmd_vel at their own moments before, on their own clocks)."""
    from geometry_msgs.msg import Twist

    from sim_bridge import node as sim_node

    scored = []
    reward = sim_node.compute_command_reward
    monkeypatch.setattr(sim_node, "compute_command_reward",
                        lambda start, end, forward, yaw, *args: (scored.append((forward, yaw)), reward(start, end, forward, yaw, *args))[1])
    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0, "task": "command"}, decision={"policy": "steering"}) as dog:
        sim, decision = dog.sim, dog.decision
        acted = {}
        decide = decision._decide
        monkeypatch.setattr(decision, "_decide", lambda step, *args: (decide(step, *args),
                                                                       acted.__setitem__(step, tuple(decision._period_command)))[0])
        pub = dog.probe.node.create_publisher(Twist, "cmd_vel", 10)
        msg, i, next_s = Twist(), 0, 0.0

        def flip():
            nonlocal i, next_s
            if time.perf_counter() >= next_s:
                i += 1
                msg.linear.x, msg.angular.z = (0.3, 0.1) if i % 2 else (0.6, -0.2)
                pub.publish(msg)
                next_s = time.perf_counter() + 0.007
            return sim.step >= 1100

        assert dog.spin_until(flip, 60.0)
        dog.spin(0.2)
        period = sim.steps_per_decision
        # scored[k] is the reward of the period ending at step (k + 1) * period, which began at k * period.
        both = [(k * period, scored[k], acted[k * period]) for k in range(len(scored)) if k * period in acted]
    assert len(both) >= 40 and {s for _, s, _ in both} - {(0.0, 0.0)} == {(0.3, 0.1), (0.6, -0.2)}, "both were scored"
    differ = [(step, s, a) for step, s, a in both if s != a]
    assert not differ, f"{len(differ)} of {len(both)} periods scored another command than the policy's: {differ[:5]}"


def test_a_forward_only_policy_ignores_cmd_vel_and_says_so(capfd):
    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0}) as dog:
        teleop = Teleop(dog.probe, 0.2, 0.0)
        assert spin_with(dog, teleop, lambda: dog.sim.step > 500, 30.0)
        assert dog.sim.command_input.received > 0 and not dog.decision.commanded
    assert "cmd_vel ignored: this policy walks forward only" in capfd.readouterr().err


def test_train_mode_refuses_a_command_policy(tmp_path):
    with pytest.raises(ValueError, match="forward task"):
        InProcessDog(decision={"policy": "steering", "mode": "train"}, nodes=("decision",), probe=False)
