"""Patrol: pure pursuit of a closed route from odometry to velocity commands; no ROS."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dog_common.command import STOP, VelocityCommand


@dataclass(frozen=True)
class PatrolConfig:
    """The route (a square from the start pose, turning left) and the pure-pursuit follower."""

    side_m: float = 4.0
    """Side of the square (m); the first side runs straight ahead from the start pose."""
    laps: int = 2
    """How many times round the square."""
    speed_mps: float = 0.5
    """Forward speed command on the straights (m/s)."""
    lookahead_m: float = 1.0
    """Pure pursuit: the aimed-at point lies this far along the route ahead of the closest point (m)."""
    max_yaw_rate_radps: float = 0.5
    """Largest yaw-rate command (rad/s)."""
    min_speed_mps: float = 0.2
    """Forward speed command in the tightest turns (m/s); the speed falls from speed_mps as the curvature grows."""
    goal_tolerance_m: float = 0.3
    """The patrol ends (stop command) within this distance of the route's end, once the last side is reached."""

    def __post_init__(self) -> None:
        for name in ("side_m", "speed_mps", "lookahead_m", "max_yaw_rate_radps", "min_speed_mps", "goal_tolerance_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"PatrolConfig.{name} must be finite and > 0, got {value!r}")
        if not isinstance(self.laps, int) or self.laps < 1:
            raise ValueError(f"PatrolConfig.laps must be an integer >= 1, got {self.laps!r}")
        if self.min_speed_mps > self.speed_mps:
            raise ValueError("PatrolConfig.min_speed_mps must not exceed speed_mps")


def square_route(x_m: float, y_m: float, yaw_rad: float, side_m: float, laps: int) -> np.ndarray:
    """Corners (N × 2, world frame) of `laps` left-turning squares from the pose (x, y, yaw), ending at the start."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    local = np.array([[0.0, 0.0], [side_m, 0.0], [side_m, side_m], [0.0, side_m]])
    corners = [local[i % 4] for i in range(4 * laps)] + [local[0]]
    return np.array([[x_m + c * px - s * py, y_m + s * px + c * py] for px, py in corners])


class PurePursuit:
    """Follows a polyline: the closest point only moves forward along it, so the laps are taken in order."""

    def __init__(self, route: np.ndarray, config: PatrolConfig) -> None:
        self.route = np.asarray(route, dtype=float)
        if self.route.ndim != 2 or self.route.shape[1] != 2 or len(self.route) < 2:
            raise ValueError("a route needs at least two (x, y) points")
        self.config = config
        seg = np.diff(self.route, axis=0)
        self._length = np.hypot(seg[:, 0], seg[:, 1])
        self._cum = np.concatenate([[0.0], np.cumsum(self._length)])
        self.progress_m = 0.0
        """Distance along the route of the closest point so far."""
        self.done = False

    @property
    def length_m(self) -> float:
        return float(self._cum[-1])

    def point_at(self, s_m: float) -> np.ndarray:
        """The route's point `s_m` metres from its start (clipped to its ends)."""
        s = min(max(s_m, 0.0), self.length_m)
        i = min(int(np.searchsorted(self._cum, s, side="right")) - 1, len(self._length) - 1)
        t = (s - self._cum[i]) / self._length[i] if self._length[i] > 0 else 0.0
        return self.route[i] + t * (self.route[i + 1] - self.route[i])

    def _advance(self, xy: np.ndarray) -> None:
        """Move progress_m to the closest route point within one lookahead ahead of it."""
        best_s, best_d = self.progress_m, float(np.hypot(*(self.point_at(self.progress_m) - xy)))
        for s in np.linspace(self.progress_m, self.progress_m + self.config.lookahead_m, 21)[1:]:
            d = float(np.hypot(*(self.point_at(s) - xy)))
            if d < best_d:
                best_s, best_d = s, d
        self.progress_m = min(best_s, self.length_m)

    def command(self, x_m: float, y_m: float, yaw_rad: float) -> VelocityCommand:
        """The velocity command at the pose (x, y, yaw) (world frame): pure pursuit, or STOP once at the end."""
        if self.done or not all(map(math.isfinite, (x_m, y_m, yaw_rad))):
            return STOP
        c = self.config
        xy = np.array([x_m, y_m])
        self._advance(xy)
        end = self.route[-1]
        if self.length_m - self.progress_m < c.lookahead_m and float(np.hypot(*(end - xy))) < c.goal_tolerance_m:
            self.done = True
            return STOP
        goal = self.point_at(self.progress_m + c.lookahead_m)
        dx, dy = goal - xy
        # The goal in the body frame: curvature 2·y / d² through it (the pure-pursuit arc).
        lateral = -math.sin(yaw_rad) * dx + math.cos(yaw_rad) * dy
        ahead = math.cos(yaw_rad) * dx + math.sin(yaw_rad) * dy
        dist2 = max(dx * dx + dy * dy, 1e-6)
        curvature = 2.0 * lateral / dist2
        if ahead < 0:  # the goal is behind: turn towards it as hard as allowed
            curvature = math.copysign(c.max_yaw_rate_radps / c.min_speed_mps, lateral if lateral else 1.0)
        speed = c.speed_mps
        if abs(curvature) * speed > c.max_yaw_rate_radps:
            speed = max(c.min_speed_mps, c.max_yaw_rate_radps / abs(curvature))
        yaw_rate = float(np.clip(speed * curvature, -c.max_yaw_rate_radps, c.max_yaw_rate_radps))
        return VelocityCommand(float(speed), yaw_rate)


def patrol_in_env(env, act, seed: int, config: PatrolConfig) -> dict:
    """The patrol in a command-task env, as dog-patrol drives the nodes: pursuit at 10 Hz, `act(obs)` each decision.

    Returns whether the laps finished, a fall, the sim time, the progress and the distance from the start at the end.
    """
    from .command import Segment

    obs, info = env.reset(seed=seed, options={"schedule": [Segment("patrol", 1e9, STOP)]})
    start = (info["x_m"], info["y_m"])
    follower = PurePursuit(square_route(*start, info["yaw_rad"], config.side_m, config.laps), config)
    every = max(1, round(0.1 / env.config.decision_period_s))
    fell = truncated = False
    step = 0
    while not (fell or truncated or follower.done):
        if step % every == 0:
            command = follower.command(info["x_m"], info["y_m"], info["yaw_rad"])
        env.set_command(command)  # each decision: the schedule's stop would come back after one
        obs, _, fell, truncated, info = env.step(act(obs))
        step += 1
    return {"seed": seed, "finished": follower.done, "fell": bool(fell), "sim_s": round(info["time_s"], 1),
            "progress_m": round(follower.progress_m, 2),
            "end_from_start_m": round(math.hypot(info["x_m"] - start[0], info["y_m"] - start[1]), 3)}
