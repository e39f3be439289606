"""Patrol: the square route and pure pursuit, driven on an ideal unicycle (no physics, no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dog_common.command import STOP
from dqn_decision.patrol import PatrolConfig, PurePursuit, square_route


def drive(config: PatrolConfig, start=(1.0, -2.0, 0.7), dt=0.1, max_s=400.0, yaw_gain=1.0):
    """Integrate a unicycle that does what it is told (yaw rate scaled by yaw_gain); return the follower and path."""
    x, y, yaw = start
    follower = PurePursuit(square_route(x, y, yaw, config.side_m, config.laps), config)
    path = [(x, y)]
    commands = []
    for _ in range(round(max_s / dt)):
        c = follower.command(x, y, yaw)
        commands.append(c)
        if follower.done:
            break
        yaw += yaw_gain * c.yaw_rate_radps * dt
        x += c.forward_mps * math.cos(yaw) * dt
        y += c.forward_mps * math.sin(yaw) * dt
        path.append((x, y))
    return follower, np.array(path), commands


def test_square_route_starts_ahead_turns_left_and_closes():
    route = square_route(1.0, 2.0, math.pi / 2, 4.0, 2)
    assert route.shape == (9, 2)
    assert np.allclose(route[0], [1.0, 2.0]) and np.allclose(route[-1], route[0])
    assert np.allclose(route[1], [1.0, 6.0]), "the first side runs along the start heading"
    assert np.allclose(route[2], [-3.0, 6.0]), "then a left turn"


def test_two_laps_end_at_the_start_within_the_limits():
    config = PatrolConfig()
    follower, path, commands = drive(config)
    assert follower.done and commands[-1].is_stop
    assert np.hypot(*(path[-1] - path[0])) < config.goal_tolerance_m
    assert follower.progress_m > 0.95 * follower.length_m, "both laps were walked, not cut short"
    rates = np.array([c.yaw_rate_radps for c in commands])
    speeds = np.array([c.forward_mps for c in commands[:-1]])
    assert np.max(np.abs(rates)) <= config.max_yaw_rate_radps + 1e-12
    assert np.all(speeds >= config.min_speed_mps - 1e-12) and np.all(speeds <= config.speed_mps + 1e-12)
    # The path stays near the square: every point within 0.8 m of the route.
    route = square_route(1.0, -2.0, 0.7, 4.0, 2)
    pursuit = PurePursuit(route, config)
    samples = np.array([pursuit.point_at(s) for s in np.linspace(0, pursuit.length_m, 800)])
    dist = np.min(np.hypot(*(path[:, None, :] - samples[None, :, :]).transpose(2, 0, 1)), axis=1)
    assert dist.max() < 0.8


def test_a_dog_that_turns_slower_than_asked_still_closes_the_loop():
    follower, path, _ = drive(PatrolConfig(), yaw_gain=0.6)
    assert follower.done and np.hypot(*(path[-1] - path[0])) < 0.3


def test_straight_ahead_needs_no_turn_and_bad_poses_stop():
    follower = PurePursuit(square_route(0.0, 0.0, 0.0, 4.0, 1), PatrolConfig())
    c = follower.command(0.5, 0.0, 0.0)
    assert c.forward_mps == PatrolConfig().speed_mps and c.yaw_rate_radps == pytest.approx(0.0, abs=1e-12)
    assert follower.command(math.nan, 0.0, 0.0).is_stop


def test_bad_patrol_settings_are_refused():
    for bad in ({"side_m": 0.0}, {"laps": 0}, {"speed_mps": math.inf}, {"min_speed_mps": 0.9}):
        with pytest.raises(ValueError):
            PatrolConfig(**bad)
    with pytest.raises(ValueError, match="two"):
        PurePursuit(np.zeros((1, 2)), PatrolConfig())


def test_patrol_node_turns_towards_the_route_and_stops_at_its_end():
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from dqn_decision.patrol_node import PatrolNode
    from dog_common.ros_common import COMMAND_QOS, STATE_QOS, make_executor
    from test_ros_harness import next_domain_id, unique_namespace

    ns = unique_namespace()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    try:
        patrol = PatrolNode(namespace=ns, context=context, parameter_overrides=[
            Parameter("side_m", value=2.0), Parameter("laps", value=1), Parameter("rate_hz", value=50.0),
            Parameter("stop_for_s", value=0.2)])
        helper = Node("odom_source", namespace=ns, context=context)
        odom = helper.create_publisher(Odometry, "odom", STATE_QOS)
        got: list[tuple[float, float]] = []
        helper.create_subscription(Twist, "cmd_vel", lambda m: got.append((m.linear.x, m.angular.z)), COMMAND_QOS)
        spinner = make_executor("single", context)
        spinner.add_node(patrol)
        spinner.add_node(helper)

        def pose(x, y, yaw, stamp_s):
            msg = Odometry()
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp_s), int(round((stamp_s % 1) * 1e9))
            msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
            msg.pose.pose.orientation.w, msg.pose.pose.orientation.z = math.cos(yaw / 2), math.sin(yaw / 2)
            odom.publish(msg)

        def spin_until(done, timeout_s=5.0):
            import time
            deadline = time.perf_counter() + timeout_s
            while time.perf_counter() < deadline and not done():
                spinner.spin_once(timeout_sec=0.02)
            return done()

        pose(0.0, 0.0, 0.0, 1.0)
        assert spin_until(lambda: patrol.follower is not None and len(got) > 3)
        assert got[-1][0] == pytest.approx(0.5) and got[-1][1] == pytest.approx(0.0, abs=1e-9), "straight along the first side"
        pose(1.8, 0.0, 0.0, 2.0)
        n = len(got)
        assert spin_until(lambda: len(got) > n + 3)
        assert got[-1][1] > 0.2, "near the first corner: a left turn"
        for i, (x, y) in enumerate([(2.0, 1.0), (2.0, 2.0), (1.0, 2.0), (0.0, 2.0), (0.0, 1.0), (0.0, 0.1)]):
            pose(x, y, 0.0, 3.0 + i)
            spin_until(lambda: False, 0.1)
        assert spin_until(lambda: patrol.done, 5.0), "the end of the route ends the node"
        assert got[-1] == (0.0, 0.0)
        pose(5.0, 5.0, 0.0, 0.5)  # odom back in time: a new episode starts the patrol again
        assert spin_until(lambda: patrol.start == (5.0, 5.0, 0.0))
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize("turn_gait, finishes", [("bound", True), ("trot", False)])
def test_the_simulated_dog_walks_the_square_with_the_bound_map(turn_gait, finishes):
    from dqn_decision.actions import SteeringConfig
    from dog_learning.env import BionicDogEnv, EnvConfig
    from dqn_decision.patrol import patrol_in_env

    env = BionicDogEnv(EnvConfig(task="command", action_set="steering", observation="command", episode_s=150.0,
                                 steering=SteeringConfig(turn_gait=turn_gait)))
    result = patrol_in_env(env, lambda obs: env.actions.NO_CORRECTION, 3, PatrolConfig())
    if finishes:
        assert result["finished"] and not result["fell"] and result["end_from_start_m"] < 0.5, result
    else:  # the trot's turns are too slow for a 4 m square: it is still on its way when the episode ends
        assert not result["finished"] and result["sim_s"] == pytest.approx(150.0), result


def test_the_route_settings_default_to_the_documented_values():
    """The defaults of docs/parameters.md's dog_patrol table (test_ros_harness.py checks it is the node's)."""
    import dataclasses

    config = PatrolConfig()
    assert {f.name: getattr(config, f.name) for f in dataclasses.fields(config)} == {
        "side_m": 4.0, "laps": 2, "speed_mps": 0.5, "lookahead_m": 1.0, "max_yaw_rate_radps": 0.5,
        "min_speed_mps": 0.2, "goal_tolerance_m": 0.3}
    assert type(config.laps) is int and type(config.side_m) is float


@pytest.mark.parametrize("name", ["side_m", "speed_mps", "lookahead_m", "max_yaw_rate_radps", "min_speed_mps",
                                  "goal_tolerance_m"])
def test_each_length_speed_and_rate_must_be_finite_and_positive(name):
    tiny = {name: 1e-9} if name != "speed_mps" else {name: 1e-9, "min_speed_mps": 1e-9}
    assert getattr(PatrolConfig(**tiny), name) == 1e-9
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match=rf"^PatrolConfig\.{name} must be finite and > 0, got "):
            PatrolConfig(**{name: bad})


def test_laps_and_the_turn_speed_are_checked():
    assert PatrolConfig(laps=1).laps == 1 and PatrolConfig(min_speed_mps=0.5).min_speed_mps == 0.5
    for bad in (0, 1.0, 2.5):
        with pytest.raises(ValueError, match=r"^PatrolConfig\.laps must be an integer >= 1, got "):
            PatrolConfig(laps=bad)
    with pytest.raises(ValueError, match=r"^PatrolConfig\.min_speed_mps must not exceed speed_mps$"):
        PatrolConfig(min_speed_mps=0.50001)


def test_points_along_the_route_are_clipped_to_its_ends():
    follower = PurePursuit(square_route(0.0, 0.0, 0.0, 4.0, 1), PatrolConfig())
    assert follower.length_m == 16.0
    for s, xy in ((-1.0, (0, 0)), (0.0, (0, 0)), (2.5, (2.5, 0)), (4.0, (4, 0)), (5.0, (4, 1)), (9.0, (3, 4)),
                  (15.5, (0, 0.5)), (16.0, (0, 0)), (99.0, (0, 0))):
        assert np.allclose(follower.point_at(s), xy, atol=1e-12), s
    repeated = PurePursuit(np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0]]), PatrolConfig())
    assert repeated.length_m == 2.0 and np.allclose(repeated.point_at(0.5), (0.5, 0.0))
    assert np.allclose(repeated.point_at(0.0), (0.0, 0.0))


@pytest.mark.parametrize("pose, expected", [
    ((1.0, -0.5, 0.0), (0.5, 0.4)),  # goal (2, 0): lateral 0.5 at 1.25 m² → curvature 0.8
    ((1.0, 0.0, math.pi / 2), (0.25, -0.5)),  # goal 1 m to the right: curvature −2, slowed to the yaw-rate limit
    ((1.0, 0.0, math.pi - 0.1), (0.2, -0.5)),  # goal behind, to the right: the tightest right turn
    ((3.0, 0.0, 0.0), (0.2, 0.5)),  # goal straight behind: turn left as hard as allowed
])
def test_pursuit_commands_at_known_poses(pose, expected):
    follower = PurePursuit(square_route(0.0, 0.0, 0.0, 4.0, 1), PatrolConfig())
    command = follower.command(*pose)
    assert (command.forward_mps, command.yaw_rate_radps) == pytest.approx(expected, abs=1e-9)
    assert follower.progress_m == pytest.approx(1.0, abs=1e-12), "the closest point moves at most one lookahead"


def test_the_patrol_ends_within_the_goal_tolerance_of_the_end_and_stays_ended():
    config = PatrolConfig(lookahead_m=0.5, goal_tolerance_m=0.6)

    def walked_to(s_end):
        follower = PurePursuit(square_route(0.0, 0.0, 0.0, 4.0, 1), config)
        for s in np.arange(0.5, s_end + 0.25, 0.5):
            command = follower.command(*follower.point_at(s), 0.0)
        assert follower.progress_m == s_end
        return follower, command

    follower, command = walked_to(15.5)
    assert not follower.done and not command.is_stop, "0.5 m to go is not less than the lookahead"
    command = follower.command(-0.36, 0.48, 0.0)
    assert follower.progress_m == 15.525 and not follower.done and not command.is_stop, \
        "0.6 m from the end is not within the tolerance"
    command = follower.command(-0.3, 0.48, 0.0)
    assert follower.done and command.is_stop
    assert follower.command(2.0, 0.0, 0.0).is_stop, "once ended, any pose gets the stop"
    for bad in ((0.0, math.inf, 0.0), (0.0, 0.0, math.nan)):
        assert PurePursuit(square_route(0.0, 0.0, 0.0, 4.0, 1), config).command(*bad).is_stop


class UnicycleEnv:
    """A command-task env stand-in: the torso does what the command says, fell at `fall_s`, truncated at `end_s`."""

    def __init__(self, fall_s=None, end_s=1e9):
        from types import SimpleNamespace

        self.config = SimpleNamespace(decision_period_s=0.05)
        self.fall_s, self.end_s = fall_s, end_s
        self.commands, self.observations, self.resets = [], [], []

    def reset(self, seed, options):
        self.resets.append((seed, options))
        self.pose, self.time_s = [1.0, 2.0, 0.5], 0.0
        return 0, self.info()

    def info(self):
        return {"x_m": self.pose[0], "y_m": self.pose[1], "yaw_rad": self.pose[2], "time_s": self.time_s}

    def set_command(self, command):
        self.commands.append(command)

    def step(self, action):
        dt, c = self.config.decision_period_s, self.commands[-1]
        self.pose[2] += c.yaw_rate_radps * dt
        self.pose[0] += c.forward_mps * math.cos(self.pose[2]) * dt
        self.pose[1] += c.forward_mps * math.sin(self.pose[2]) * dt
        self.time_s += dt
        self.observations.append(action)
        fell = self.fall_s is not None and self.time_s >= self.fall_s - 1e-9
        return action + 1, 0.0, fell, self.time_s >= self.end_s - 1e-9, self.info()


def test_patrol_in_env_pursues_at_10_hz_and_reports_the_end():
    from dqn_decision.command import Segment
    from dqn_decision.patrol import patrol_in_env

    env = UnicycleEnv()
    config = PatrolConfig(side_m=1.0, laps=1)
    result = patrol_in_env(env, lambda obs: obs, 4, config)
    assert env.resets == [(4, {"schedule": [Segment("patrol", 1e9, STOP)]})]
    assert env.observations == list(range(len(env.commands))), "act sees each step's observation"
    pairs = env.commands[: len(env.commands) // 2 * 2]
    assert all(pairs[i] == pairs[i + 1] for i in range(0, len(pairs), 2)), "a command holds for two 0.05 s decisions"
    assert any(pairs[i + 1] != pairs[i + 2] for i in range(0, len(pairs) - 2, 2))
    assert result["seed"] == 4 and result["finished"] is True and result["fell"] is False
    assert env.commands[-1] == STOP and STOP not in env.commands[:-1], "the follower's stop is the last step"
    assert result["sim_s"] == round(env.time_s, 1) and env.time_s == pytest.approx(len(env.commands) * 0.05)
    assert result["progress_m"] > 3.7 and result["progress_m"] == round(result["progress_m"], 2)
    assert result["end_from_start_m"] < config.goal_tolerance_m
    assert result["end_from_start_m"] == round(math.hypot(env.pose[0] - 1.0, env.pose[1] - 2.0), 3)


def test_patrol_in_env_stops_at_a_fall_or_the_episodes_end():
    from dqn_decision.patrol import patrol_in_env

    fell = patrol_in_env(UnicycleEnv(fall_s=1.0), lambda obs: 0, 0, PatrolConfig())
    odd = patrol_in_env(UnicycleEnv(fall_s=1.0), lambda obs: 0, 0, PatrolConfig(lookahead_m=0.7))
    assert odd["progress_m"] == round(odd["progress_m"], 2) and abs(odd["progress_m"] - 0.45) < 0.02, "in cm"
    assert (fell["finished"], fell["fell"], fell["sim_s"], fell["progress_m"]) == (False, True, 1.0, 0.45), \
        "progress at the last pursuit, 0.9 s in"
    assert fell["end_from_start_m"] == 0.5
    ended = patrol_in_env(UnicycleEnv(end_s=2.0), lambda obs: 0, 0, PatrolConfig())
    assert (ended["finished"], ended["fell"], ended["sim_s"], ended["progress_m"]) == (False, False, 2.0, 0.95)


def test_pursuit_follows_the_arc_through_the_goal_within_the_limits():
    """At poses all round the first corner: the arc of curvature 2·lateral/d² through the goal one lookahead ahead,
    slowed so the yaw rate stays within its limit; the hardest turn towards a goal behind."""
    config = PatrolConfig()
    kinds = set()
    for x in np.arange(3.0, 5.01, 0.4):
        for y in np.arange(-1.0, 1.01, 0.4):
            for yaw in np.arange(-3.0, 3.1, 0.75):
                follower = PurePursuit(square_route(0.0, 0.0, 0.0, 4.0, 1), config)
                follower.progress_m = 3.5
                command = follower.command(x, y, yaw)
                gx, gy = follower.point_at(follower.progress_m + config.lookahead_m) - (x, y)
                ahead = math.cos(yaw) * gx + math.sin(yaw) * gy
                lateral = -math.sin(yaw) * gx + math.cos(yaw) * gy
                if ahead < 0:
                    curvature = math.copysign(config.max_yaw_rate_radps / config.min_speed_mps, lateral or 1.0)
                else:
                    curvature = 2.0 * lateral / max(gx * gx + gy * gy, 1e-6)
                speed = config.speed_mps
                if abs(curvature) * speed > config.max_yaw_rate_radps:
                    speed = max(config.min_speed_mps, config.max_yaw_rate_radps / abs(curvature))
                yaw_rate = min(max(speed * curvature, -config.max_yaw_rate_radps), config.max_yaw_rate_radps)
                assert (command.forward_mps, command.yaw_rate_radps) == pytest.approx((speed, yaw_rate), abs=1e-12)
                kinds.add(("behind" if ahead < 0 else "within 1 m" if gx * gx + gy * gy < 1 else "ahead",
                           "left" if lateral > 0 else "right",
                           "clipped" if abs(speed * curvature) > config.max_yaw_rate_radps else "slowed"
                           if speed < config.speed_mps else "full speed"))
    assert {("behind", "left", "slowed"), ("behind", "right", "slowed"), ("ahead", "left", "full speed"),
            ("ahead", "right", "full speed"), ("within 1 m", "left", "clipped"),
            ("within 1 m", "right", "clipped")} <= kinds


def test_a_dog_that_stands_still_keeps_its_progress():
    follower = PurePursuit(square_route(0.0, 0.0, 0.0, 4.0, 1), PatrolConfig())
    follower.command(1.0, 0.0, 0.0)
    assert follower.progress_m == 1.0
    for _ in range(3):
        follower.command(1.0, 0.0, 0.0)
        assert follower.progress_m == 1.0, "no route point ahead is closer than the one it stands on"
    follower.command(0.2, 0.0, 0.0)
    assert follower.progress_m == 1.0, "progress never goes back"


def test_routes_of_any_shape_of_two_or_more_points():
    two = PurePursuit([[0, 0], [0.5, 0]], PatrolConfig())
    assert two.length_m == 0.5 and np.array_equal(two.point_at(0.25), [0.25, 0.0])
    single = PurePursuit(np.array([[0.0, 0.0], [0.1, 0.2]], dtype=np.float32), PatrolConfig())
    assert single.route.dtype == np.float64 and single.length_m == math.hypot(float(np.float32(0.1)),
                                                                              float(np.float32(0.2))), \
        "the route is computed in float64 whatever it was given in"
    ends_twice = PurePursuit([[0.0, 0.0], [2.0, 0.0], [2.0, 0.0]], PatrolConfig())
    assert np.array_equal(ends_twice.point_at(2.0), [2.0, 0.0]) and np.array_equal(ends_twice.point_at(5.0), [2.0, 0.0])
    for bad in (np.zeros(4), np.zeros((3, 3)), np.zeros((1, 2)), np.zeros((0, 2))):
        with pytest.raises(ValueError, match=r"^a route needs at least two \(x, y\) points$"):
            PurePursuit(bad, PatrolConfig())


def test_patrol_in_env_pursues_at_10_hz_whatever_the_decision_period(monkeypatch):
    from dqn_decision import patrol

    calls = []
    pursue = patrol.PurePursuit.command
    monkeypatch.setattr(patrol.PurePursuit, "command", lambda self, *pose: calls.append(pose) or pursue(self, *pose))
    for period_s, steps in ((0.1, 10), (0.05, 20), (0.025, 40)):
        env = UnicycleEnv(end_s=1.0)
        env.config.decision_period_s = period_s
        calls.clear()
        patrol.patrol_in_env(env, lambda obs: 0, 0, PatrolConfig())
        assert len(env.commands) == steps and len(calls) == 10, period_s


def test_a_goal_exactly_abeam_is_an_arc_not_the_hardest_turn():
    follower = PurePursuit(square_route(0.0, 0.0, 0.0, 4.0, 1), PatrolConfig())
    command = follower.command(2.0, -1.0, 0.0)  # goal (2, 0): 1 m to the left, 0 m ahead
    assert (command.forward_mps, command.yaw_rate_radps) == pytest.approx((0.25, 0.5)), "curvature 2, slowed"
