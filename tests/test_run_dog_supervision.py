"""run_dog.sh as a supervisor: the bash version it needs, no restart on status 2, the restart limit and its reset.

Most tests run it with DOG_PYTHON set to a stand-in for the nodes (a bash script that lives and exits as each test
plans), so that they check the script's decisions in a second or two; one runs the real nodes with a bad parameter.
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

from stack_harness import RUN_DOG, kill_all, run_dog, stack_env
from test_ros_harness import unique_namespace

FAKE_NODE = r"""#!/usr/bin/env bash
# Stands in for "python -m MODULE --ros-args ...": the n-th start of MODULE follows the n-th word of $FAKE_<MODULE>
# (dots as underscores; the last word for later starts): "forever", or "SECONDS:STATUS" (live that long, then exit).
module="$2"
key="${module//./_}"
count="$FAKE_DIR/$key.count"
n=$(( $(cat "$count" 2>/dev/null || echo 0) + 1 ))
echo "$n" > "$count"
echo "start $module $n" >> "$FAKE_DIR/events.log"
plan_var="FAKE_$key"
read -r -a plan <<< "${!plan_var:-forever}"
step="${plan[$((n - 1))]:-${plan[-1]}}"
trap 'echo "term $module $n" >> "$FAKE_DIR/events.log"; exit 0' TERM
if [ "$step" = forever ]; then
  while :; do sleep 0.05 & wait $!; done
fi
sleep "${step%%:*}" & wait $!
exit "${step#*:}"
"""


def run_fake(tmp_path: Path, *args: str, timeout: float = 20.0, **plans: str) -> tuple[int, str, list[str]]:
    """run_dog.sh over the stand-in nodes; its status, its output and the stand-ins' start/stop events."""
    fake = tmp_path / "fake_python"
    fake.write_text(FAKE_NODE)
    fake.chmod(0o755)
    env = dict(os.environ, DOG_PYTHON=str(fake), FAKE_DIR=str(tmp_path))
    for module, plan in plans.items():
        env[f"FAKE_{module}"] = plan
    proc = subprocess.Popen(["bash", str(RUN_DOG), "--respawn-delay", "0.05", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    finally:
        kill_all([proc])  # the script and every stand-in it started, should it hang
    events = (tmp_path / "events.log").read_text().splitlines() if (tmp_path / "events.log").exists() else []
    return proc.returncode, out, events


def starts(events: list[str], module: str) -> int:
    return sum(1 for e in events if e.startswith(f"start {module} "))


def test_a_node_that_exits_with_status_2_is_not_restarted(tmp_path):
    code, out, events = run_fake(tmp_path, dqn_decision_node="0.3:2")
    assert code == 2, out
    assert "run_dog.sh: dqn_decision exited with status 2; stopping the others" in out
    assert "restarting" not in out and starts(events, "dqn_decision.node") == 1
    assert {"term sim_bridge.node 1", "term joint_executor.node 1"} <= set(events), "the others were stopped"


def test_a_node_that_keeps_dying_stops_the_stack_after_max_restarts(tmp_path):
    code, out, events = run_fake(tmp_path, "--max-restarts", "3", dqn_decision_node="0.1:1")
    assert code == 1, out
    assert "run_dog.sh: dqn_decision exited with status 1 after 3 restarts; stopping the others" in out
    assert [int(m) for m in re.findall(r"restart (\d) of 3", out)] == [1, 2, 3]
    assert starts(events, "dqn_decision.node") == 4 and starts(events, "sim_bridge.node") == 1
    assert {"term sim_bridge.node 1", "term joint_executor.node 1"} <= set(events)


def test_the_restart_count_starts_again_after_a_healthy_run(tmp_path):
    """Two quick deaths use up --max-restarts 2; a run longer than --healthy-after resets the count, so two more
    restarts follow before the limit stops the stack (without the reset it would stop at the third death)."""
    code, out, events = run_fake(tmp_path, "--max-restarts", "2", "--healthy-after", "1.0",
                                 sim_bridge_node="0.1:1 0.1:1 1.5:1 0.1:1 0.1:1 0.1:1")
    assert code == 1, out
    assert re.search(r"sim_bridge ran 1\.\d s \(healthy after 1\.0 s\): its restart count starts again", out), out
    assert [int(m) for m in re.findall(r"restart (\d) of 2", out)] == [1, 2, 1, 2]
    assert "sim_bridge exited with status 1 after 2 restarts" in out
    assert starts(events, "sim_bridge.node") == 5


def test_short_runs_do_not_reset_the_count(tmp_path):
    code, out, events = run_fake(tmp_path, "--max-restarts", "2", "--healthy-after", "5",
                                 sim_bridge_node="0.1:1 0.1:1 1.0:1")
    assert code == 1 and "starts again" not in out and starts(events, "sim_bridge.node") == 3, out


@pytest.mark.parametrize("value", ["0", "0.0", "soon", "-1", "1.2.3", ""])
def test_bad_healthy_after_is_refused(tmp_path, value):
    code, out, events = run_fake(tmp_path, "--healthy-after", value)
    assert code == 2 and f"--healthy-after needs seconds > 0, got '{value}'" in out and not events


def test_the_usage_names_the_healthy_period_and_the_bash_it_needs():
    out = subprocess.run(["bash", str(RUN_DOG), "--help"], capture_output=True, text=True, timeout=10).stdout
    assert "--healthy-after S" in out and "(default 60)" in out and "Needs bash >= 5.1" in out


@pytest.mark.parametrize("version", ["5.0.17(1)-release", "4.4.20(1)-release", "3.2.57(1)-release"])
def test_an_older_bash_is_refused_with_the_reason(version):
    """The script's own check, fed an older bash's BASH_VERSION (a child bash sets its own, so it is set in the shell
    that sources the script)."""
    proc = subprocess.run(["bash", "-c", f"BASH_VERSION='{version}'; source '{RUN_DOG}' --help"],
                          capture_output=True, text=True, timeout=10)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == f"run_dog.sh: needs bash >= 5.1 (for wait -n -p); this is bash {version}\n"


@pytest.mark.parametrize("version", ["5.1.0(1)-release", "5.2.15(1)-release", "6.0.0(1)-release", "10.0.0(1)-release"])
def test_bash_5_1_and_later_pass_the_check(version):
    proc = subprocess.run(["bash", "-c", f"BASH_VERSION='{version}'; source '{RUN_DOG}' --no-such-flag"],
                          capture_output=True, text=True, timeout=10)
    assert proc.returncode == 2 and proc.stderr == "run_dog.sh: unknown argument --no-such-flag\n"


def test_sh_is_refused_with_the_reason():
    """Started with sh (dash here), the script says what it needs before any bash syntax."""
    proc = subprocess.run(["sh", str(RUN_DOG)], capture_output=True, text=True, timeout=10)
    assert proc.returncode == 2 and proc.stderr == "run_dog.sh: needs bash >= 5.1 (for wait -n -p); this is not bash\n"


def test_a_real_node_with_a_bad_parameter_stops_the_stack_without_a_restart(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("/**/sim_bridge:\n  ros__parameters:\n    mode: warp\n")
    log = tmp_path / "run_dog.log"
    proc = run_dog(stack_env(), unique_namespace(), log, "--params", str(params))
    try:
        assert proc.wait(timeout=60) == 2
        text = log.read_text()
        assert "mode must be one of" in text, text[-2000:]
        assert "run_dog.sh: sim_bridge exited with status 2; stopping the others" in text
        assert "restarting it in" not in text
    finally:
        kill_all([proc])
