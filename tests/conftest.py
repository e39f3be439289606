"""Shared test set-up: offscreen rendering, localhost-only DDS discovery, and the groups of a parallel run."""

import os
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

settings.register_profile("test", max_examples=50, deadline=None, derandomize=True, database=None)
settings.register_profile("fuzz", max_examples=10_000, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("DOG_HYPOTHESIS_PROFILE", "test"))
"""Property tests: 50 fixed cases each in `make test`, 10,000 random ones each in `make fuzz`."""

WALL_CLOCK_FILES = frozenset({
    "test_hostile_messages.py",
    "test_realtime_stack.py", "test_realtime_nodes.py", "test_netns.py", "test_record_soak.py", "test_ros_multiprocess.py",
    "test_ros_nodes.py", "test_ros_harness.py", "test_decision_tracking.py", "test_bag.py", "test_viewer.py",
    "test_ros2_cli.py", "test_resubscribe.py", "test_layout.py", "test_patrol_safety.py",
    "test_run_dog_supervision.py",
})
"""Test files that pace nodes by the wall clock (realtime mode, kills, `ros2` calls, recording, the live view) or start
node processes (the decision node's imports)."""


MUTATION_RUN = os.environ.get("DOG_MUTATION") == "1"
"""Set by tools/mutation/run.sh: mutmut runs each mutant's tests in a process forked from one that ran them all."""


def pytest_collection_modifyitems(config, items):
    """Groups for `pytest -n N --dist loadgroup` (make test): the wall-clock tests run one at a time on one worker,
    beside the others (each file on one worker). In a mutation run, the tests that start ROS nodes are skipped: DDS
    in a forked process hangs."""
    skip = pytest.mark.skip(reason="starts ROS nodes, which hang in mutmut's forked processes")
    for item in items:
        name = Path(str(item.fspath)).name
        item.add_marker(pytest.mark.xdist_group("wall_clock" if name in WALL_CLOCK_FILES else name))
        if MUTATION_RUN and item.get_closest_marker("starts_nodes"):
            item.add_marker(skip)


@pytest.fixture(autouse=True)
def _ieee_subnormals_after_each_test():
    """A training run in the test process leaves torch's flush-to-zero mode on (as dog-train runs); the next test
    gets IEEE subnormals back, which hypothesis's float strategies and MuJoCo's recorded digests assume."""
    yield
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_flush_denormal(False)
