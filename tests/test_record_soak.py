"""`make soak`: a 60 s realtime run of the three nodes (run_dog.sh) recorded by dog-record loses no event message:
every reward period the sim stamped (reward_terms carries the sim's step) is in the bag, and as many rewards."""

from __future__ import annotations

import signal
import sys
import time

import pytest

from stack_harness import SOAK, kill_all, run_dog, stack_env, start, unique_namespace

pytestmark = pytest.mark.skipif(not SOAK, reason="60 s realtime run: make soak (DOG_SOAK=1)")
RECORD_S = 60.0
PERIOD_STEPS = 25


def test_a_60_s_realtime_recording_drops_no_reward_period(tmp_path):
    from dog_tools.bag import BagReader, decoded

    env = stack_env()
    ns = unique_namespace()
    bag = tmp_path / "soak"
    dog = run_dog(env, ns, tmp_path / "dog.log", "--realtime")
    recorder = None
    try:
        time.sleep(5.0)  # the nodes start and the dog walks
        recorder = start([sys.executable, "-m", "dog_tools.record_node", "--output", str(bag), "--namespace", f"/{ns}",
                          "--progress-period-s", "10"], env, tmp_path / "record.log")
        time.sleep(RECORD_S + 2.0)
        recorder.send_signal(signal.SIGINT)
        assert recorder.wait(timeout=30) == 0, (tmp_path / "record.log").read_text()
    finally:
        kill_all([dog, recorder])
    tags = [int(m.layout.data_offset) for _, _, m in decoded(bag, [f"/{ns}/reward_terms"])]
    gaps = [(a, b) for a, b in zip(tags, tags[1:]) if b > a and b - a != PERIOD_STEPS]
    # The sim's pace depends on the machine's load; the recording must hold every period the sim ran, whatever it was.
    assert len(tags) >= 200 and gaps == [], f"{len(tags)} periods, gaps {gaps[:10]}"
    counts = {}
    first = last = None
    for m in BagReader(bag).messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
        first, last = first or m.log_time_ns, m.log_time_ns
    span_s = (last - first) / 1e9
    assert span_s >= RECORD_S
    assert abs(counts[f"/{ns}/reward"] - counts[f"/{ns}/reward_terms"]) <= 1
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, _, m in decoded(bag, [f"/{ns}/joint_states"])]
    state_gaps = sum(1 for a, b in zip(stamps, stamps[1:]) if b > a + 2_000_000)
    print(f"recorded {len(tags)} reward periods ({len(tags) * 0.05 / span_s:.2f} sim s per wall s) with no gap; "
          f"{len(stamps)} joint states, {state_gaps} gaps in their steps")
