"""dog-patrol when the odometry stops: one stop command, then silence, and the walking dog comes to a stand."""

from __future__ import annotations

import math
import time

import pytest

from test_ros_harness import InProcessDog, next_domain_id, unique_namespace


def test_bad_odom_timeout_is_refused():
    from dqn_decision.patrol_node import PatrolNodeConfig

    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="odom_timeout_s"):
            PatrolNodeConfig(odom_timeout_s=bad)


def test_stalled_odometry_stops_the_patrol_then_it_goes_on():
    """Odometry at 50 Hz, then none, then repeats of the last message, then new odometry: the cmd_vel the patrol sends."""
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from dog_common.ros_common import COMMAND_QOS, STATE_QOS, make_executor
    from dqn_decision.patrol_node import PatrolNode

    ns, timeout_s = unique_namespace(), 0.3
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    try:
        patrol = PatrolNode(namespace=ns, context=context, parameter_overrides=[
            Parameter("rate_hz", value=50.0), Parameter("odom_timeout_s", value=timeout_s)])
        helper = Node("odom_source", namespace=ns, context=context)
        odom = helper.create_publisher(Odometry, "odom", STATE_QOS)
        got: list[tuple[float, float, float]] = []
        helper.create_subscription(Twist, "cmd_vel", lambda m: got.append((time.perf_counter(), m.linear.x, m.angular.z)),
                                   COMMAND_QOS)
        spinner = make_executor("single", context)
        spinner.add_node(patrol)
        spinner.add_node(helper)
        msg = Odometry()
        msg.pose.pose.orientation.w = 1.0
        sim_s, sent_s = [1.0], [0.0]

        def publish(advance: bool = True):
            sent_s[0] = time.perf_counter()
            if advance:
                sim_s[0] += 0.02
                msg.pose.pose.position.x += 0.01
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(sim_s[0]), int(round((sim_s[0] % 1) * 1e9))
            odom.publish(msg)

        def spin(seconds, every=None, advance=True):
            deadline, next_pub = time.perf_counter() + seconds, 0.0
            while time.perf_counter() < deadline:
                if every and time.perf_counter() >= next_pub:
                    publish(advance)
                    next_pub = time.perf_counter() + every
                spinner.spin_once(timeout_sec=0.005)

        spin(1.0, every=0.02)
        assert len(got) > 20 and got[-1][1] == pytest.approx(0.5), "walking the first side"
        stopped_s = sent_s[0]
        spin(2.0)  # no odometry
        after = [g for g in got if g[0] > stopped_s]
        assert after and after[-1][1:] == (0.0, 0.0), "the last command is a stop"
        moving = [g for g in after if g[1] != 0.0]
        zero_s = after[-1][0] - stopped_s
        assert len(after) - len(moving) == 1, "one stop command, then silence"
        assert timeout_s <= zero_s <= timeout_s + 0.05, f"stop {zero_s:.3f} s after the odometry's last message"
        assert patrol.stale_stops == 1 and patrol.odom_stale

        quiet_s = time.perf_counter()
        spin(1.0, every=0.02, advance=False)  # the same message again and again is no odometry
        assert not [g for g in got if g[0] > quiet_s], "repeats of the last odometry do not restart the patrol"

        back_s = time.perf_counter()
        spin(0.5, every=0.02)
        back = [g for g in got if g[0] > back_s]
        assert back and back[-1][1] == pytest.approx(0.5) and not patrol.odom_stale, "new odometry: the patrol goes on"
    finally:
        rclpy.try_shutdown(context=context)


class _Silenced:
    """Stands in for the sim's odometry publisher: nothing goes out."""

    def publish(self, msg) -> None:
        pass


def test_the_walking_dog_stops_when_the_sims_odometry_dies(capfd):
    """Realtime, the command policy under dog-patrol: once walking, the sim's odometry publisher is destroyed.

    The dog (the sim's torso speed, over a 0.2 sim-s window so that the stride's sway does not count) must be below
    0.05 m/s within odom_timeout_s + cmd_timeout_s + 1.0 s of wall time, and stay there.
    """
    from geometry_msgs.msg import Twist
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from dog_common.ros_common import COMMAND_QOS
    from dqn_decision.patrol_node import PatrolNode

    odom_timeout_s, cmd_timeout_s = 0.5, 0.5
    bound_s = odom_timeout_s + cmd_timeout_s + 1.0
    with InProcessDog(sim={"mode": "realtime", "auto_reset": False, "episode_s": 120.0, "task": "command",
                           "cmd_timeout_s": cmd_timeout_s},
                      executor={"mode": "realtime"},
                      decision={"policy": "command"},
                      probe=False) as dog:  # the probe's subscriptions to every state message slow the sim below realtime
        patrol = PatrolNode(namespace=dog.namespace, context=dog.context, parameter_overrides=[
            Parameter("odom_timeout_s", value=odom_timeout_s), Parameter("side_m", value=20.0)])
        listener = Node("cmd_vel_listener", namespace=dog.namespace, context=dog.context)
        commands: list[tuple[float, float]] = []
        listener.create_subscription(Twist, "cmd_vel", lambda m: commands.append((time.perf_counter(), m.linear.x)),
                                     COMMAND_QOS)
        dog.spinner.add_node(patrol)
        dog.nodes.append(patrol)  # destroyed with the dog
        dog.spinner.add_node(listener)
        sim = dog.sim
        track: list[tuple[float, float, float, float]] = []  # wall s, sim s, x, y

        def sample():
            p = sim.physics
            x, y = p.torso_position_m[:2]
            if not track or track[-1][1] != p.time_s:
                track.append((time.perf_counter(), p.time_s, float(x), float(y)))

        def speed_at(i: int, window_s: float = 0.2) -> float:
            """Mean horizontal torso speed over the window_s of sim time before track[i]."""
            j = i
            while j > 0 and track[i][1] - track[j][1] < window_s:
                j -= 1
            dt = track[i][1] - track[j][1]
            return math.hypot(track[i][2] - track[j][2], track[i][3] - track[j][3]) / dt if dt > 0.5 * window_s else math.nan

        def walking():
            sample()
            return len(track) > 10 and track[-1][1] > 4.0 and speed_at(len(track) - 1) > 0.2

        assert dog.spin_until(walking, 40.0), f"the patrol walks the dog (sim at {sim.physics.time_s:.1f} s)"
        assert patrol.follower is not None and not patrol.follower.done
        killed_wall, killed_sim = time.perf_counter(), sim.physics.time_s
        sim.destroy_publisher(sim._pub_odom)
        sim._pub_odom = _Silenced()
        dog.spin_until(lambda: (sample(), time.perf_counter() > killed_wall + bound_s + 1.5)[1], bound_s + 3.0)

        after = [i for i, t in enumerate(track) if t[0] > killed_wall]
        speeds = [(track[i][0] - killed_wall, speed_at(i)) for i in after]
        late = [(t, v) for t, v in speeds if t >= bound_s]
        assert late and track[after[-1]][1] - killed_sim > bound_s, "the sim ran on past the bound"
        assert all(v < 0.05 for _, v in late), f"still moving after {bound_s} s: {late[:5]}"
        below = next(t for t, v in speeds if v < 0.05 and all(w < 0.05 for s, w in speeds if s >= t))
        sent = [t - killed_wall for t, _ in commands if t > killed_wall]
        assert patrol.stale_stops == 1 and [x for t, x in commands if t > killed_wall][-1] == 0.0
        assert sim.falls == 0
        wall_s, sim_s = track[after[-1]][0] - killed_wall, track[after[-1]][1] - killed_sim
    assert "no new odometry for" in capfd.readouterr().err
    with capfd.disabled():
        print(f"\nodometry killed: stop command after {sent[-1]:.2f} s, the dog below 0.05 m/s after {below:.2f} s "
              f"(bound {bound_s} s), {len(sent)} cmd_vel after the kill; sim {sim_s:.2f} s in {wall_s:.2f} wall-s")
