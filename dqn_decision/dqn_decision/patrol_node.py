"""dog-patrol: walks the dog round a square by pure pursuit, from /dog/odom to /dog/cmd_vel."""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node

from dog_common.attitude import quat_to_rpy
from dog_common.params import dataclass_from_values
from dog_common.ros_common import (COMMAND_QOS, POSITION_LIMIT_M, STATE_QOS, MessageDiagnostics, MessageGuard,
                                   MessageRejected, declare_parameters, run_node)

from .node_config import PatrolNodeConfig
from .node_config import patrol_parameter_specs as parameter_specs
from .patrol import PatrolConfig, PurePursuit, square_route


class PatrolNode(Node):
    """Takes the first odometry pose as the square's first corner, follows the square, then stops."""

    def __init__(self, **kwargs) -> None:
        kwargs.setdefault("namespace", "dog")
        super().__init__("patrol", **kwargs)
        values = declare_parameters(self, parameter_specs())
        self.config = dataclass_from_values(PatrolNodeConfig, values)
        self.patrol = dataclass_from_values(PatrolConfig, values)
        self._pub = self.create_publisher(Twist, "cmd_vel", COMMAND_QOS)
        self.guard = MessageGuard(self)
        self.guard.subscribe(Odometry, "odom", self._on_odom, STATE_QOS)
        self.diagnostics = MessageDiagnostics(self, self.guard, self.config.diagnostics_period_s)
        self.create_timer(1.0 / self.config.rate_hz, self._tick)
        # Checked more often than cmd_vel is sent, so that the stop comes within 20 ms of odom_timeout_s.
        self.create_timer(min(0.02, 1.0 / self.config.rate_hz), self._check_odom)
        self.follower: PurePursuit | None = None
        self.pose: tuple[float, float, float] | None = None
        self.start: tuple[float, float, float] | None = None
        self.last_stamp = -1.0
        self.odom_wall = 0.0
        """perf_counter() when the odometry last advanced."""
        self.odom_stale = False
        self.stale_stops = 0
        """Times the patrol stopped the dog because the odometry stalled."""
        self.stopped_at: float | None = None
        self.done = False
        self.laps_logged = 0
        self.get_logger().info(f"patrol: {self.patrol.laps} laps of a {self.patrol.side_m} m square at "
                               f"{self.patrol.speed_mps} m/s, waiting for odom")

    def _on_odom(self, msg: Odometry) -> None:
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if not all(map(math.isfinite, (p.x, p.y, o.w, o.x, o.y, o.z))):
            raise MessageRejected("non_finite", "a pose that is not finite")
        if not (abs(p.x) <= POSITION_LIMIT_M and abs(p.y) <= POSITION_LIMIT_M):
            raise MessageRejected("out_of_range", f"a position beyond {POSITION_LIMIT_M:g} m")
        if not 0.5 < math.hypot(o.w, o.x, o.y, o.z) < 1.5:
            raise MessageRejected("not_a_rotation", "an orientation that is not a unit quaternion")
        if self.pose is not None and stamp < self.last_stamp:
            self.get_logger().warning("odom went back in time (a new episode): the patrol starts again from here")
            self.follower, self.stopped_at = None, None
        elif self.pose is not None and stamp == self.last_stamp:
            return  # a repeat is no news of the dog: it must not keep a stalled patrol going
        self.last_stamp = stamp
        self.odom_wall = time.perf_counter()
        if self.odom_stale:
            self.odom_stale = False
            self.get_logger().info("odometry is back: the patrol goes on")
        yaw = float(quat_to_rpy(o.w, o.x, o.y, o.z)[2])
        self.pose = (p.x, p.y, yaw)
        if self.follower is None:
            self.start = self.pose
            self.follower = PurePursuit(square_route(*self.pose, self.patrol.side_m, self.patrol.laps), self.patrol)
            self.laps_logged = 0
            self.get_logger().info(f"start pose x {p.x:.2f} m, y {p.y:.2f} m, yaw {yaw:+.2f} rad")

    def _check_odom(self) -> bool:
        """Whether the odometry is stale; the first time it is, publish the stop command."""
        if self.odom_stale:
            return True
        if self.follower is None or self.follower.done:
            return False
        age_s = time.perf_counter() - self.odom_wall
        if age_s <= self.config.odom_timeout_s:
            return False
        # The pursuit would repeat its last command from the last pose, and so keep cmd_vel's timeout from stopping
        # a dog no one sees: stop it once, then leave cmd_vel silent.
        self.odom_stale = True
        self.stale_stops += 1
        self._pub.publish(Twist())
        self.get_logger().warning(f"no new odometry for {age_s:.2f} s (odom_timeout_s {self.config.odom_timeout_s}): "
                                  "stopped the dog, waiting for odometry")
        return True

    def _tick(self) -> None:
        if self.follower is None or self.pose is None or self._check_odom():
            return
        command = self.follower.command(*self.pose)
        lap = int(self.follower.progress_m // (4 * self.patrol.side_m))
        if lap > self.laps_logged and not self.follower.done:
            self.laps_logged = lap
            self.get_logger().info(f"lap {lap} of {self.patrol.laps} done; {self._distance_to_start():.2f} m from the start")
        if self.follower.done:
            if self.stopped_at is None:
                self.stopped_at = time.perf_counter()
                self.get_logger().info(f"patrol done: {self.patrol.laps} laps, ending {self._distance_to_start():.2f} m "
                                       "from the start; stopping")
            elif time.perf_counter() - self.stopped_at >= self.config.stop_for_s:
                self.done = True
        msg = Twist()
        msg.linear.x, msg.angular.z = command.forward_mps, command.yaw_rate_radps
        self._pub.publish(msg)

    def _distance_to_start(self) -> float:
        return math.hypot(self.pose[0] - self.start[0], self.pose[1] - self.start[1])

    def poll(self) -> float:
        """Publish /diagnostics when due; return the longest wait of one spin (s)."""
        return min(0.1, self.diagnostics.poll(time.monotonic()))


def main(args=None) -> int:
    return run_node("patrol", PatrolNode, None, args)


if __name__ == "__main__":
    sys.exit(main())
