"""Command-following metrics: per-segment tracking error, heading drift, time to stop; from a per-decision trace."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dqn_decision.command import Segment

TRACE_FIELDS = ("time_s", "command_forward_mps", "command_yaw_rate_radps", "forward_speed_mps", "yaw_rate_radps",
                "x_m", "y_m", "yaw_rad", "roll_rad", "pitch_rad")
"""Columns of a command trace: one row per decision, at the end of its period."""

SETTLE_S = 1.5
"""Tracking errors are taken over each segment after its first SETTLE_S (the gait's ramp)."""
STOPPED_MPS = 0.05
"""Speed below which the dog counts as stopped."""


@dataclass(frozen=True)
class SegmentMetrics:
    """How well one segment of a schedule was followed."""

    label: str
    command_forward_mps: float
    command_yaw_rate_radps: float
    speed_mean_mps: float
    speed_error_mean_mps: float
    speed_rmse_mps: float
    yaw_rate_mean_radps: float
    yaw_rate_error_mean_radps: float
    yaw_rate_rmse_radps: float
    distance_m: float
    drift_per_10m_m: float
    """Straight segments: lateral offset from the line the segment started on, per 10 m walked (NaN otherwise)."""
    time_to_stop_s: float
    """Stop segments: time until the speed stays below STOPPED_MPS (NaN if it never does, or not a stop)."""
    standing_roll_p95_rad: float
    standing_pitch_p95_rad: float
    """Stop segments: |roll|, |pitch| p95 once stopped."""
    roll_p95_rad: float
    pitch_p95_rad: float
    """|roll|, |pitch| p95 over the segment after its first SETTLE_S."""


def segment_bounds(schedule) -> list[tuple[float, float]]:
    bounds, start = [], 0.0
    for seg in schedule:
        bounds.append((start, start + seg.duration_s))
        start += seg.duration_s
    return bounds


def segment_metrics(trace: np.ndarray, seg: Segment, start_s: float, end_s: float, period_s: float) -> SegmentMetrics:
    """Metrics of the rows of `trace` (TRACE_FIELDS columns) whose periods lie in [start_s, end_s]."""
    col = {name: trace[:, i] for i, name in enumerate(TRACE_FIELDS)}
    t = col["time_s"]
    inside = (t > start_s + 1e-9) & (t <= end_s + 1e-9)
    settled = inside & (t > start_s + SETTLE_S + 1e-9)
    nan = math.nan
    c = seg.command

    def stats(values, target):
        if not settled.any():
            return nan, nan, nan
        v = values[settled]
        return float(v.mean()), float((v - target).mean()), float(np.sqrt(np.mean((v - target) ** 2)))

    speed = stats(col["forward_speed_mps"], c.forward_mps)
    roll_p95 = float(np.percentile(np.abs(col["roll_rad"][settled]), 95)) if settled.any() else nan
    pitch_p95 = float(np.percentile(np.abs(col["pitch_rad"][settled]), 95)) if settled.any() else nan
    yaw = stats(col["yaw_rate_radps"], c.yaw_rate_radps)
    rows = np.flatnonzero(inside)
    distance = drift = stop = roll95 = pitch95 = nan
    if len(rows):
        first = rows[0] - 1 if rows[0] > 0 else rows[0]
        x0, y0, heading = col["x_m"][first], col["y_m"][first], col["yaw_rad"][first]
        dx, dy = col["x_m"][rows[-1]] - x0, col["y_m"][rows[-1]] - y0
        distance = float(math.hypot(dx, dy))
        if c.yaw_rate_radps == 0.0 and c.forward_mps > 0.0 and distance > 0.5:
            lateral = -dx * math.sin(heading) + dy * math.cos(heading)
            drift = float(abs(lateral) / distance * 10.0)
        if c.is_stop:
            moving = np.abs(col["forward_speed_mps"][rows]) >= STOPPED_MPS
            last_moving = np.flatnonzero(moving)
            settle = 0 if len(last_moving) == 0 else last_moving[-1] + 1
            if settle < len(rows):
                stop = float(t[rows[settle]] - period_s - start_s) if settle else 0.0
                still = rows[settle:]
                roll95 = float(np.percentile(np.abs(col["roll_rad"][still]), 95))
                pitch95 = float(np.percentile(np.abs(col["pitch_rad"][still]), 95))
    return SegmentMetrics(seg.label, c.forward_mps, c.yaw_rate_radps, speed[0], speed[1], speed[2], yaw[0], yaw[1], yaw[2],
                          distance, drift, stop, roll95, pitch95, roll_p95, pitch_p95)


def schedule_metrics(trace: np.ndarray, schedule, period_s: float) -> list[SegmentMetrics]:
    """Metrics of every segment of `schedule` that the trace reached."""
    out = []
    last = float(trace[-1, 0]) if len(trace) else 0.0
    for seg, (start, end) in zip(schedule, segment_bounds(schedule)):
        if start >= last:
            break
        out.append(segment_metrics(trace, seg, start, min(end, last), period_s))
    return out


def trace_row(info: dict) -> tuple:
    """One trace row from the command env's step info."""
    return (info["time_s"], info["command_forward_mps"], info["command_yaw_rate_radps"], info["forward_speed_mps"],
            info["yaw_rate_radps"], info["x_m"], info["y_m"], info["yaw_rad"], info["roll_rad"], info["pitch_rad"])


def summarize_segments(per_episode: list[list[SegmentMetrics]]) -> list[dict]:
    """Per segment label (in schedule order): means over episodes, and the worst episode's |mean error| and drift."""
    out = []
    for i, seg in enumerate(max(per_episode, key=len)):
        rows = [ep[i] for ep in per_episode if len(ep) > i]
        row = {"label": seg.label, "command_forward_mps": seg.command_forward_mps,
               "command_yaw_rate_radps": seg.command_yaw_rate_radps, "episodes": len(rows)}
        for key in ("speed_mean_mps", "speed_error_mean_mps", "speed_rmse_mps", "yaw_rate_mean_radps",
                    "yaw_rate_error_mean_radps", "yaw_rate_rmse_radps", "distance_m", "drift_per_10m_m", "time_to_stop_s",
                    "standing_roll_p95_rad", "standing_pitch_p95_rad", "roll_p95_rad", "pitch_p95_rad"):
            values = np.array([getattr(r, key) for r in rows], dtype=np.float64)
            finite = values[np.isfinite(values)]
            row[key] = float(finite.mean()) if len(finite) else math.nan
            if key in ("speed_error_mean_mps", "yaw_rate_error_mean_radps", "drift_per_10m_m", "time_to_stop_s",
                       "standing_roll_p95_rad", "standing_pitch_p95_rad", "roll_p95_rad", "pitch_p95_rad"):
                row[key + "_worst"] = float(np.abs(finite).max()) if len(finite) else math.nan
            if key == "time_to_stop_s":
                row["never_stopped"] = int(np.sum(~np.isfinite(values)))
        out.append(row)
    return out
