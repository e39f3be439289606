"""Command-tracking figures (dog_learning.command_eval) on a hand-made trace, each recomputed here from the rows a
segment owns by construction: which rows belong to a segment and which count as settled, the errors, the distance
and drift, the time to stop and the attitude once stopped."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dog_common.command import VelocityCommand
from dog_learning.command_eval import SETTLE_S, STOPPED_MPS, TRACE_FIELDS, schedule_metrics, segment_metrics
from dqn_decision.command import Segment

PERIOD_S = 0.25
"""Decision period of the trace: a binary fraction, so that times on its grid are exact."""
SCHEDULE = (
    Segment("warm", 0.25, VelocityCommand(0.2, 0.0)),        # row 0
    Segment("straight 0.5", 3.0, VelocityCommand(0.5, 0.0)),  # rows 1..12; settled: rows 7..12 (t > 0.25 + 1.5)
    Segment("stop", 1.0, VelocityCommand(0.0, 0.0)),          # rows 13..16: moving only in its first row
    Segment("stop", 1.0, VelocityCommand(0.0, 0.0)),          # rows 17..20: never moving
    Segment("turn", 2.0, VelocityCommand(0.3, 0.4)),          # rows 21..28; settled: rows 27, 28
    Segment("stop", 0.5, VelocityCommand(0.0, 0.0)),          # rows 29..30: still moving at its end
    Segment("straight 0.2", 1.0, VelocityCommand(0.2, 0.0)),  # rows 31..34: 0.5 m, exactly
    Segment("after", 1.0, VelocityCommand(0.1, 0.0)),         # starts where the trace ends: not reached
)
ROWS = {0: range(0, 1), 1: range(1, 13), 2: range(13, 17), 3: range(17, 21), 4: range(21, 29), 5: range(29, 31),
        6: range(31, 35)}
SETTLED = {0: [], 1: list(range(7, 13)), 2: [], 3: [], 4: [27, 28], 5: [], 6: []}
N = 35


def _trace() -> np.ndarray:
    t = PERIOD_S * np.arange(1, N + 1)
    command = np.zeros((N, 2))
    for i, rows in ROWS.items():
        command[list(rows)] = SCHEDULE[i].command
    k = np.arange(N, dtype=np.float64)
    speed = 0.45 + 0.013 * np.sin(k)
    speed[list(ROWS[2])] = [STOPPED_MPS, 0.01, 0.02, 0.0]  # exactly at the threshold counts as moving
    speed[list(ROWS[3])] = [0.01, 0.0, 0.03, -0.02]
    speed[list(ROWS[5])] = [0.01, 0.2]
    yaw_rate = 0.05 * np.cos(1.3 * k) + np.where(command[:, 1] > 0, 0.38, 0.0)
    step = 0.05 + 0.005 * k
    step[list(ROWS[2])] = 0.2  # a stop that slides 0.8 m: long enough for a drift, were it measured
    x = np.cumsum(step)
    y = 0.02 * np.sin(0.7 * k)
    x[list(ROWS[6])] = x[30] + np.array([0.1, 0.2, 0.4, 0.5])  # 0.5 m straight ahead of the row before
    y[list(ROWS[6])] = y[30]
    yaw = 0.3 + 0.01 * k
    roll = 0.001 * (k + 1) * (-1.0) ** k
    pitch = 0.002 * ((7 * k) % 11) - 0.004
    columns = {"time_s": t, "command_forward_mps": command[:, 0], "command_yaw_rate_radps": command[:, 1],
               "forward_speed_mps": speed, "yaw_rate_radps": yaw_rate, "x_m": x, "y_m": y, "yaw_rad": yaw,
               "roll_rad": roll, "pitch_rad": pitch}
    return np.stack([columns[name] for name in TRACE_FIELDS], axis=1)


def _p95(values) -> float:
    """The 95th percentile by linear interpolation between order statistics."""
    v = sorted(abs(float(x)) for x in values)
    at = 0.95 * (len(v) - 1)
    low = int(math.floor(at))
    return v[low] + (v[min(low + 1, len(v) - 1)] - v[low]) * (at - low)


@pytest.fixture(scope="module")
def metrics():
    return schedule_metrics(_trace(), SCHEDULE, PERIOD_S)


def test_every_reached_segment_is_measured_in_schedule_order(metrics):
    assert [m.label for m in metrics] == [s.label for s in SCHEDULE[:7]], "the segment starting at the trace's end is not"
    assert [(m.command_forward_mps, m.command_yaw_rate_radps) for m in metrics] == [tuple(s.command) for s in SCHEDULE[:7]]


def test_errors_are_taken_over_the_settled_rows_only(metrics):
    trace = _trace()
    col = {name: trace[:, i] for i, name in enumerate(TRACE_FIELDS)}
    for i in (1, 4):
        m, rows, c = metrics[i], SETTLED[i], SCHEDULE[i].command
        speed, yaw = col["forward_speed_mps"][rows], col["yaw_rate_radps"][rows]
        assert m.speed_mean_mps == pytest.approx(sum(speed) / len(rows), abs=1e-15)
        assert m.speed_error_mean_mps == pytest.approx(sum(speed - c.forward_mps) / len(rows), abs=1e-15)
        assert m.speed_rmse_mps == pytest.approx(math.sqrt(sum((speed - c.forward_mps) ** 2) / len(rows)), abs=1e-15)
        assert m.yaw_rate_mean_radps == pytest.approx(sum(yaw) / len(rows), abs=1e-15)
        assert m.yaw_rate_error_mean_radps == pytest.approx(sum(yaw - c.yaw_rate_radps) / len(rows), abs=1e-15)
        assert m.yaw_rate_rmse_radps == pytest.approx(math.sqrt(sum((yaw - c.yaw_rate_radps) ** 2) / len(rows)),
                                                      abs=1e-15)
        assert m.roll_p95_rad == pytest.approx(_p95(col["roll_rad"][rows]), abs=1e-15)
        assert m.pitch_p95_rad == pytest.approx(_p95(col["pitch_rad"][rows]), abs=1e-15)
    assert SETTLE_S == 1.5 and 6 * PERIOD_S == SETTLE_S, "row 6 ends exactly SETTLE_S into the segment: not settled"


def test_a_segment_shorter_than_the_settling_time_has_no_errors(metrics):
    for i in (0, 2, 3, 5, 6):
        m = metrics[i]
        for value in (m.speed_mean_mps, m.speed_error_mean_mps, m.speed_rmse_mps, m.yaw_rate_mean_radps,
                      m.yaw_rate_error_mean_radps, m.yaw_rate_rmse_radps, m.roll_p95_rad, m.pitch_p95_rad):
            assert math.isnan(value), SCHEDULE[i].label


def test_distance_is_from_the_row_before_the_segment_and_drift_only_on_straight_segments(metrics):
    trace = _trace()
    x, y, yaw = trace[:, TRACE_FIELDS.index("x_m")], trace[:, TRACE_FIELDS.index("y_m")], trace[:, 7]
    for i, rows in ROWS.items():
        before = max(rows[0] - 1, 0)
        dx, dy = x[rows[-1]] - x[before], y[rows[-1]] - y[before]
        assert metrics[i].distance_m == pytest.approx(math.sqrt(dx * dx + dy * dy), abs=1e-15), SCHEDULE[i].label
    dx, dy, heading = x[12] - x[0], y[12] - y[0], yaw[0]
    assert 0.5 < math.hypot(dx, dy) <= 1.5
    lateral = dy * math.cos(heading) - dx * math.sin(heading)
    assert metrics[1].drift_per_10m_m == pytest.approx(abs(lateral) / math.hypot(dx, dy) * 10.0, abs=1e-15)
    assert metrics[6].distance_m == 0.5 and math.isnan(metrics[6].drift_per_10m_m), "0.5 m is too short for a drift"
    assert metrics[2].distance_m > 0.5 and math.isnan(metrics[2].drift_per_10m_m), "a stop has no drift"
    assert math.isnan(metrics[4].drift_per_10m_m), "a turn has no drift"
    assert metrics[0].distance_m == 0.0, "the first segment starts at the first row"


def test_time_to_stop_and_the_attitude_once_stopped(metrics):
    trace = _trace()
    roll, pitch = trace[:, 8], trace[:, 9]
    moved_once, never_moved, still_moving = metrics[2], metrics[3], metrics[5]
    assert moved_once.time_to_stop_s == pytest.approx(PERIOD_S), "stopped from its second row on"
    assert moved_once.standing_roll_p95_rad == pytest.approx(_p95(roll[14:17]), abs=1e-15)
    assert moved_once.standing_pitch_p95_rad == pytest.approx(_p95(pitch[14:17]), abs=1e-15)
    assert never_moved.time_to_stop_s == 0.0
    assert never_moved.standing_roll_p95_rad == pytest.approx(_p95(roll[17:21]), abs=1e-15)
    assert never_moved.standing_pitch_p95_rad == pytest.approx(_p95(pitch[17:21]), abs=1e-15)
    for value in (still_moving.time_to_stop_s, still_moving.standing_roll_p95_rad, still_moving.standing_pitch_p95_rad):
        assert math.isnan(value), "it never stopped"
    for m in (metrics[1], metrics[4], metrics[6]):
        assert math.isnan(m.time_to_stop_s) and math.isnan(m.standing_roll_p95_rad), "not a stop"


def test_a_trace_cut_inside_a_segment_measures_it_up_to_the_cut():
    trace = _trace()[:10]
    cut = schedule_metrics(trace, SCHEDULE, PERIOD_S)
    assert [m.label for m in cut] == ["warm", "straight 0.5"]
    direct = segment_metrics(trace, SCHEDULE[1], 0.25, 2.5, PERIOD_S)
    assert cut[1] == direct and direct.speed_mean_mps == pytest.approx(np.mean(trace[7:10, 3]), abs=1e-15)
    assert schedule_metrics(np.zeros((0, len(TRACE_FIELDS))), SCHEDULE, PERIOD_S) == []
