"""Realtime pacing without ROS: stale efforts make sim time wait, lag is slipped, the watchdog damps, figures add up."""

from __future__ import annotations

import math

import pytest

from sim_bridge.realtime import DAMPED, LATE, STEP, WAIT, RealtimePacer, RealtimeStats

DT = 0.002


def pacer(**kw) -> RealtimePacer:
    args = dict(dt_s=DT, realtime_factor=1.0, max_catch_up_steps=5, max_effort_age_steps=1, effort_timeout_s=0.5)
    args.update(kw)
    p = RealtimePacer(**args)
    p.start(0.0)
    return p


def run(p: RealtimePacer, now: float, step: int, answer_lag: int | None = 0) -> int:
    """Take every step due at `now`; efforts computed from state k arrive `answer_lag` steps later (None: never)."""
    taken = 0
    while True:
        action, value = p.due(now, step)
        if action in (WAIT, LATE):
            return taken
        p.stepped(now, None if action == DAMPED else int(value))
        step += 1
        taken += 1
        if answer_lag == 0:
            p.offer(step, step, now)


def test_a_step_uses_efforts_only_up_to_the_allowed_age():
    p = pacer(max_effort_age_steps=1)
    p.offer(0, 0, 0.0)
    assert p.due(0.0, 0) == (STEP, 0.0)
    p.stepped(0.0, 0)
    assert p.due(0.002, 1) == (STEP, 1.0), "one step old is allowed"
    p.stepped(0.002, 1)
    action, left = p.due(0.004, 2)
    assert action == LATE and left == pytest.approx(0.5 - 0.004), "two steps old: sim time waits"
    p.offer(2, 2, 0.0041)
    assert p.due(0.0041, 2) == (STEP, 0.0)


def test_age_zero_is_strict_lockstep_and_future_tags_are_ignored():
    p = pacer(max_effort_age_steps=0)
    p.offer(0, 0, 0.0)
    p.stepped(0.0, 0)
    assert p.due(0.002, 1)[0] == LATE
    assert not p.offer(5, 1, 0.002) and p.effort_tag == 0, "efforts from a later state (another episode) are not used"
    assert p.due(0.002, 1)[0] == LATE
    assert not p.fresh(0, 1) and p.fresh(1, 1)


def test_nothing_is_due_before_the_tick():
    p = pacer()
    p.offer(0, 0, 0.0)
    p.stepped(0.0, 0)
    action, wait = p.due(0.0005, 1)
    assert action == WAIT and wait == pytest.approx(0.0015)


def test_lag_beyond_the_catch_up_limit_is_slipped_and_counted():
    p = pacer(max_catch_up_steps=5)
    p.offer(0, 0, 0.0)
    # The efforts came 0.1 s late: 50 ticks are due; 5 may be caught up, the other 45 are given up.
    assert run(p, 0.1, 0) == 6
    assert p.stats.slipped_steps == 45
    assert p.next_tick_wall == pytest.approx(0.1 + DT)


def test_no_slip_when_steps_keep_up():
    p = pacer()
    p.offer(0, 0, 0.0)
    step = 0
    for i in range(1000):
        step += run(p, i * DT + 1e-9, step)
    assert step == 1000 and p.stats.slipped_steps == 0 and p.stats.max_effort_age_steps == 0


def test_watchdog_damps_after_the_timeout_and_fresh_efforts_end_it():
    p = pacer(effort_timeout_s=0.5)
    p.offer(0, 0, 0.0)
    p.stepped(0.0, 0)
    p.stepped(0.002, 1)
    assert p.due(0.3, 2)[0] == LATE
    assert p.due(0.51, 2) == (DAMPED, 0.0) and p.damping and p.stats.watchdog_trips == 1
    step = 2 + run(p, 0.6, 2, answer_lag=None)
    assert step > 2 and p.stats.damped_steps == step - 2, "in damping the world runs on the wall clock"
    assert not p.offer(0, step, 0.6), "stale efforts do not end the damping"
    assert p.damping
    assert p.offer(step, step, 0.6), "fresh efforts end it"
    assert not p.damping and p.due(0.7, step)[0] == STEP
    assert p.stats.watchdog_trips == 1


def test_realtime_factor_windows_and_mean():
    p = pacer(realtime_factor=1.0, max_catch_up_steps=5)
    p.offer(0, 0, 0.0)
    step, t = 0, 0.0
    while t < 3.01:
        stalled = 1.2 <= t < 1.4  # the executor answers nothing for 0.2 s of the second window
        step += run(p, t, step, answer_lag=None if stalled else 0)
        if not stalled:
            p.offer(step, step, t)
        t += DT
    st = p.stats
    assert st.windows == 3
    assert st.rtf_min == pytest.approx(0.8, abs=0.02), "the stalled window ran 0.8 s of sim time"
    assert st.rtf_last == pytest.approx(1.0, abs=0.01)
    assert st.slipped_steps == pytest.approx(100 - 5 - 2, abs=2), "the stall's lag beyond the catch-up limit"
    assert p.stats.rtf_mean(t, DT) == pytest.approx(step * DT / t)
    p.set_realtime_factor(2.0)
    assert p.tick_s == pytest.approx(DT / 2)


def test_stats_pause_excludes_waiting_time():
    st = RealtimeStats(window_s=1.0)
    st.resume(0.0)
    for i in range(250):
        st.stepped(i * DT, DT, 0)
    st.pause(0.5)
    st.resume(10.0)
    for i in range(250):
        st.stepped(10.0 + i * DT, DT, 1)
    assert st.rtf_mean(10.5, DT) == pytest.approx(1.0)
    assert st.max_effort_age_steps == 1
    summary = st.summary(10.5, DT)
    assert summary["steps"] == 500 and summary["rtf_min_window"] is None, "no whole window: not judged"
    assert all(v is None or math.isfinite(v) for v in summary.values() if isinstance(v, float))


def test_the_statistics_file_figures_of_a_known_run():
    st = RealtimeStats(window_s=0.1)
    assert math.isnan(st.rtf_mean(0.0, DT)), "no wall time yet"
    st.resume(0.0)
    for i in range(1, 201):  # twice real time: a 2 ms step every wall millisecond
        st.stepped(i * 0.001, DT, None if i % 10 == 0 else i % 3)
        if i == 100:
            assert (st.windows, st.rtf_last) == (1, pytest.approx(2.0)), "the first window: 100 steps in 0.1 s"
            assert st.window_max_age_steps == 2
    assert st.rtf_mean(0.25, DT) == pytest.approx(200 * DT / 0.25), "the clock still runs"
    st.pause(0.2)
    st.slipped_steps, st.late_waits, st.watchdog_trips = 3, 4, 5
    assert st.summary(9.0, DT) == pytest.approx({
        "steps": 200, "running_wall_s": 0.2, "rtf_mean": 2.0, "rtf_min_window": 2.0, "rtf_last_window": 2.0,
        "windows": 2, "window_s": 0.1, "slipped_steps": 3, "late_waits": 4, "max_effort_age_steps": 2,
        "damped_steps": 20, "watchdog_trips": 5})


def test_the_watchdog_counts_from_the_start_and_damping_steps_carry_no_age():
    p = pacer(effort_timeout_s=0.5)
    p.start(5.0)
    assert p.running
    assert p.due(5.4, 0) == (LATE, pytest.approx(0.1)), "0.5 s from the start, not from time 0"
    p.late()
    p.late()
    assert p.stats.late_waits == 2
    assert p.due(5.5, 0) == (DAMPED, 0.0)
    assert p.due(5.6, 0) == (DAMPED, 0.0)
    assert p.offer(0, 0, 5.6) is True and p.offer(0, 0, 5.61) is False, "only the first fresh efforts end damping"
    assert p.due(6.2, 5)[0] == DAMPED and p.stats.watchdog_trips == 2, "0.5 s without fresh efforts again"


def test_a_new_pacer_waits_for_its_first_efforts_and_a_new_episode_forgets_the_last_ones():
    p = RealtimePacer(dt_s=0.002, realtime_factor=1.0, max_catch_up_steps=5, max_effort_age_steps=1, effort_timeout_s=0.5)
    assert not p.running and not p.damping
    assert p.due(0.2, 0) == (LATE, pytest.approx(0.3)), "no efforts yet: late, the watchdog counted from wall time 0"
    assert p.offer(0, 0, 0.25) is False and p.due(0.25, 0) == (STEP, 0.0)
    p.new_episode()
    assert p.due(0.26, 0)[0] == LATE, "the last episode's efforts are not this one's"
    assert p.offer(0, 0, 0.27) is False and p.due(0.27, 0) == (STEP, 0.0), "the first efforts of the new episode"
    p.start(1.0)
    assert p.running and p.due(0.999, 0) == (WAIT, pytest.approx(0.001))
    p.stop(1.5)
    assert not p.running


def test_the_running_wall_time_adds_up_the_segments_the_clock_ran():
    stats = RealtimeStats(window_s=1.0)
    assert (stats.running_wall_s, stats.window_max_age_steps, stats.windows) == (0.0, 0, 0)
    p = RealtimePacer(dt_s=0.002, realtime_factor=1.0, max_catch_up_steps=5, max_effort_age_steps=1, effort_timeout_s=0.5)
    p.start(1.0)
    p.stop(3.5)
    p.stop(4.0)
    assert p.stats.running_wall_s == 2.5, "a second stop adds nothing"
    p.start(10.0)
    p.stop(11.25)
    assert p.stats.running_wall_s == 3.75


def test_each_window_reports_the_largest_effort_age_within_it():
    stats = RealtimeStats(window_s=1.0)
    stats.resume(0.0)
    for i in range(1, 5):
        stats.stepped(0.2 * i, 0.002, 0)
    stats.stepped(1.0, 0.002, 0)
    assert stats.windows == 1 and stats.window_max_age_steps == 0, "ages of 0 only"
    stats.stepped(1.5, 0.002, 3)
    stats.stepped(2.0, 0.002, 0)
    assert stats.windows == 2 and stats.window_max_age_steps == 3
    stats.stepped(3.0, 0.002, 0)
    assert stats.windows == 3 and stats.window_max_age_steps == 0, "each window starts again from 0"
