"""Realtime pacing of the physics (no ROS): wall-clock steps that never integrate stale efforts, and what it achieved."""

from __future__ import annotations

import math
from dataclasses import dataclass

STEP = "step"
"""Take a physics step with the efforts held (their age is the second value)."""
DAMPED = "damped"
"""Take a physics step with the drives in damping (no usable efforts for effort_timeout_s)."""
WAIT = "wait"
"""Nothing is due for the given seconds."""
LATE = "late"
"""A step is due but the efforts are older than allowed: sim time waits for them (for at most the given seconds)."""


@dataclass
class RealtimeStats:
    """Achieved real-time factor over fixed wall windows, slipped steps, effort ages and watchdog trips."""

    window_s: float = 1.0
    steps: int = 0
    """Physics steps taken while the clock ran."""
    running_wall_s: float = 0.0
    """Wall seconds the clock ran (waits for the first efforts and for a reset excluded)."""
    slipped_steps: int = 0
    """Steps of the wall-clock schedule given up because efforts were late (sim time fell behind by that many)."""
    late_waits: int = 0
    """Times a due step had to wait for fresh efforts."""
    max_effort_age_steps: int = 0
    """Largest age (current step − step the efforts were computed from) of efforts a step was integrated with."""
    damped_steps: int = 0
    watchdog_trips: int = 0
    rtf_min: float = math.inf
    """Smallest real-time factor of a whole window."""
    rtf_last: float = math.nan
    """Real-time factor of the last whole window."""
    windows: int = 0

    def __post_init__(self) -> None:
        self._segment_start = None
        self._window_start = 0.0
        self._window_steps = 0
        self._window_max_age = 0
        self.window_max_age_steps = 0
        """Largest effort age within the last whole window."""

    def resume(self, now: float) -> None:
        """The clock starts (again) at wall time `now`."""
        if self._segment_start is None:
            self._segment_start = now
            self._window_start = now
            self._window_steps = 0

    def pause(self, now: float) -> None:
        """The clock stops (episode over, waiting for efforts to start); a partial window is not judged."""
        if self._segment_start is not None:
            self.running_wall_s += now - self._segment_start
            self._segment_start = None

    def stepped(self, now: float, dt_s: float, age: int | None) -> None:
        """Account one physics step taken at wall time `now` (age None: damped)."""
        self.steps += 1
        self._window_steps += 1
        if age is None:
            self.damped_steps += 1
        else:
            self.max_effort_age_steps = max(self.max_effort_age_steps, age)
            self._window_max_age = max(self._window_max_age, age)
        self.tick(now, dt_s)

    def tick(self, now: float, dt_s: float) -> None:
        """Close the window when it is over."""
        if self._segment_start is None or now - self._window_start < self.window_s:
            return
        rtf = self._window_steps * dt_s / (now - self._window_start)
        self.rtf_last = rtf
        self.rtf_min = min(self.rtf_min, rtf)
        self.windows += 1
        self.window_max_age_steps = self._window_max_age
        self._window_start, self._window_steps, self._window_max_age = now, 0, 0

    def rtf_mean(self, now: float, dt_s: float) -> float:
        """Sim seconds per wall second over all the time the clock ran."""
        wall = self.running_wall_s + (now - self._segment_start if self._segment_start is not None else 0.0)
        return self.steps * dt_s / wall if wall > 0 else math.nan

    def summary(self, now: float, dt_s: float) -> dict:
        """The figures as a JSON-ready dict (NaN/inf as None)."""
        def num(x):
            return None if not math.isfinite(x) else float(x)

        return {"steps": self.steps, "running_wall_s": num(self.running_wall_s), "rtf_mean": num(self.rtf_mean(now, dt_s)),
                "rtf_min_window": num(self.rtf_min), "rtf_last_window": num(self.rtf_last), "windows": self.windows,
                "window_s": self.window_s, "slipped_steps": self.slipped_steps, "late_waits": self.late_waits,
                "max_effort_age_steps": self.max_effort_age_steps, "damped_steps": self.damped_steps,
                "watchdog_trips": self.watchdog_trips}


class RealtimePacer:
    """When the next physics step is due, and whether the efforts held may be integrated in it.

    A step is due every tick_s of wall time. It is taken with the efforts held only when they were computed from a
    state at most `max_effort_age_steps` old; otherwise sim time waits (the efforts are late). Lag behind the wall
    clock beyond `max_catch_up_steps` is given up (slipped). With no usable efforts for `effort_timeout_s` the drives
    go to damping and steps are taken on the wall clock again, until fresh efforts come.
    """

    def __init__(self, dt_s: float, realtime_factor: float, max_catch_up_steps: int, max_effort_age_steps: int,
                 effort_timeout_s: float, window_s: float = 1.0) -> None:
        self.dt_s = dt_s
        self.max_catch_up_steps = max_catch_up_steps
        self.max_effort_age_steps = max_effort_age_steps
        self.effort_timeout_s = effort_timeout_s
        self.stats = RealtimeStats(window_s=window_s)
        self.set_realtime_factor(realtime_factor)
        self.next_tick_wall = 0.0
        self.effort_tag = -1
        """Step of the state the held efforts were computed from (-1: none this episode)."""
        self.last_fresh_wall = 0.0
        self.damping = False
        self.running = False

    def set_realtime_factor(self, realtime_factor: float) -> None:
        self.tick_s = self.dt_s / realtime_factor

    def start(self, now: float) -> None:
        """The clock runs from `now` (first efforts, or a new episode)."""
        self.next_tick_wall = now
        self.last_fresh_wall = now
        self.running = True
        self.stats.resume(now)

    def stop(self, now: float) -> None:
        """The clock stops (the episode ended, or the sim waits for the first efforts of an episode)."""
        self.running = False
        self.stats.pause(now)

    def new_episode(self) -> None:
        self.effort_tag = -1

    def fresh(self, tag: int, step: int) -> bool:
        """Whether efforts computed from the state of step `tag` may be integrated at step `step`."""
        return 0 <= step - tag <= self.max_effort_age_steps

    def offer(self, tag: int, step: int, now: float) -> bool:
        """Efforts tagged `tag` arrived at `now` while the sim is at `step`; return whether they left the damping state."""
        if tag > step:
            return False
        if tag >= self.effort_tag:
            self.effort_tag = tag
        if not self.fresh(tag, step):
            return False
        self.last_fresh_wall = now
        if self.damping:
            self.damping = False
            return True
        return False

    def due(self, now: float, step: int) -> tuple[str, float]:
        """(STEP, age), (DAMPED, 0), (WAIT, seconds) or (LATE, seconds until the watchdog would trip)."""
        if now < self.next_tick_wall:
            return WAIT, self.next_tick_wall - now
        lag = int((now - self.next_tick_wall) / self.tick_s)
        if lag > self.max_catch_up_steps:
            given_up = lag - self.max_catch_up_steps
            self.stats.slipped_steps += given_up
            self.next_tick_wall += given_up * self.tick_s
        if self.damping:
            return DAMPED, 0.0
        age = step - self.effort_tag
        if self.effort_tag >= 0 and 0 <= age <= self.max_effort_age_steps:
            return STEP, float(age)
        left = self.last_fresh_wall + self.effort_timeout_s - now
        if left <= 0.0:
            self.damping = True
            self.stats.watchdog_trips += 1
            return DAMPED, 0.0
        return LATE, left

    def stepped(self, now: float, age: int | None) -> None:
        """A step was taken (age None: damped)."""
        self.next_tick_wall += self.tick_s
        self.stats.stepped(now, self.dt_s, age)

    def late(self) -> None:
        """Count a due step that had to wait for fresh efforts (once per wait)."""
        self.stats.late_waits += 1
