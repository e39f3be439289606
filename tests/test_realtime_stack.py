"""What users run, as processes: run_dog.sh in realtime under load, ros2 calls and killed nodes; start orders; stops.

Short versions run in `make test`; `make soak` runs the long ones (DOG_SOAK=1): 20 SIGKILLs per mode, 30 + 30
stops, 50 ros2 calls, all six start orders (walking and in train mode).
"""

from __future__ import annotations

import itertools
import os
import random
import signal
import sys
import time

import pytest

from stack_harness import (RUN_DOG, SOAK, Watcher, child_pid, cpu_hogs, kill_all, node, ros2, run_dog, soak, stack_env, start,
                           traceback_lines, unique_namespace)

WALK_AGAIN_TIMEOUT_S = 20.0
"""Liveness only: how long after a kill the dog must walk again. The time it takes (target 5 s) is measured by
bench/bench_realtime_stress.py, not asserted here."""

DOG_TOPICS = {"joint_states": "sensor_msgs/msg/JointState", "imu": "sensor_msgs/msg/Imu", "odom": "nav_msgs/msg/Odometry",
              "reward": "std_msgs/msg/Float32", "reward_terms": "std_msgs/msg/Float64MultiArray",
              "joint_targets": "std_msgs/msg/Float64MultiArray", "joint_efforts": "std_msgs/msg/Float64MultiArray"}


def _check_cli_call(env: dict, ns: str, i: int, exact: bool = True) -> str | None:
    """One ros2 call of the rotation (topic list -t, topic info -v, topic echo --once); the miss, or None.

    `exact`: the subscriber count must be the executor's and the decision node's (a SIGKILLed node's endpoints
    stay in the graph until its lease runs out, so not right after kills).
    """
    kind = i % 3
    if kind == 0:
        res = ros2(env, "topic", "list", "-t")
        missing = [t for t, ty in DOG_TOPICS.items() if f"/{ns}/{t} [{ty}]" not in res.stdout]
        return f"topic list -t missed {missing}" if missing else None
    if kind == 1:
        res = ros2(env, "topic", "info", "-v", f"/{ns}/joint_states")
        subs = "Subscription count: 2" in res.stdout if exact else "Subscription count: 0" not in res.stdout
        ok = "Publisher count: 1" in res.stdout and subs and res.stdout.count("Node name: sim_bridge") == 1
        return None if ok else f"topic info -v: {res.stdout[:300]!r} {res.stderr[-300:]!r}"
    res = ros2(env, "topic", "echo", "--once", f"/{ns}/reward")
    return None if res.returncode == 0 and res.stdout.startswith("data: ") else f"topic echo --once: {res.stdout!r} {res.stderr!r}"


def test_realtime_under_load_cli_calls_and_kills_never_falls(tmp_path):
    """run_dog.sh in realtime with a CPU hog per core, ros2 calls every 2 s, SIGKILLs of the decision and executor."""
    env, ns = stack_env(), unique_namespace()
    log = tmp_path / "run_dog.log"
    dog = run_dog(env, ns, log)
    watcher = Watcher(env, ns)
    hogs = []
    try:
        assert watcher.spin_until(lambda: watcher.x > 1.0, 60.0), f"no walking: {log.read_text()[-2000:]}"
        hogs = cpu_hogs(os.cpu_count() or 2, 120.0)
        misses, calls = [], 0
        next_call = time.perf_counter()
        kills = soak(2, 5)
        walk_again = []
        for k in range(kills + 1):
            # Walk 3 s with a ros2 call every 2 s, then kill the decision node (the executor the last time).
            until = time.perf_counter() + 3.0
            while time.perf_counter() < until:
                if time.perf_counter() >= next_call:
                    miss = _check_cli_call(env, ns, calls, exact=False)
                    calls += 1
                    if miss:
                        misses.append(miss)
                    next_call = time.perf_counter() + 2.0
                watcher.spin(0.1)
            package = "dqn_decision" if k < kills else "joint_executor"
            pid = child_pid(dog, package)
            assert pid is not None, f"{package} is not running: {log.read_text()[-2000:]}"
            os.kill(pid, signal.SIGKILL)
            if package == "dqn_decision":
                took = watcher.walking_again(WALK_AGAIN_TIMEOUT_S)
                assert took is not None, f"not walking again after the kill: {log.read_text()[-2000:]}"
                walk_again.append(took)
        assert watcher.spin_until(lambda: watcher.diag("watchdog_trips") >= 1, 10.0), \
            "a killed executor puts the drives in damping"
        # The dog may slide while it sinks in damping: judge the walking once the drives are back.
        assert watcher.spin_until(lambda: watcher.diag("damping") == 0.0, 20.0), "the respawned executor ends the damping"
        assert watcher.walking_again(20.0) is not None, "walking again under the respawned executor"
        # The sim logs each episode's end: a policy fall as "ended (fell)", one in damping with its reason.
        def falls_logged():
            text = log.read_text()
            return text, text.count("ended (fell)"), text.count("ended (fell with the drives in damping")

        deadline = time.perf_counter() + 5.0
        text, policy_falls, damping_falls = falls_logged()
        while watcher.falls != policy_falls + damping_falls and time.perf_counter() < deadline:
            watcher.spin(0.1)  # a fell flag can arrive before the sim's log line is written
            text, policy_falls, damping_falls = falls_logged()
        assert text.count("restarting it in") == kills + 1 and text.count("restarted (pid") == kills + 1
        assert watcher.falls == policy_falls + damping_falls, "the log and the fell flags agree"
        assert policy_falls == 0, f"{policy_falls} falls outside the damping state"
        assert watcher.diag("max_effort_age_steps") == 0, "a step integrated with efforts older than its state"
        assert not misses, misses
        assert calls >= 3
        assert not traceback_lines(text), traceback_lines(text)
    finally:
        kill_all(hogs)
        watcher.close()
        kill_all([dog])


def test_ros2_stand_in_sees_the_running_stack(tmp_path):
    """Consecutive one-shot calls beside the running dog: none misses a topic, an endpoint or a message."""
    env, ns = stack_env(), unique_namespace()
    dog = run_dog(env, ns, tmp_path / "run_dog.log")
    watcher = Watcher(env, ns)
    try:
        assert watcher.spin_until(lambda: watcher.x > 0.3, 60.0)
        watcher.close()
        n = soak(6, 50)
        misses = [m for m in (_check_cli_call(env, ns, i) for i in range(n)) if m]
        assert not misses, f"{len(misses)} of {n} calls missed: {misses}"
    finally:
        kill_all([dog])


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_decision_sigkills_at_random_moments_hold_then_walk(tmp_path, mode):
    env, ns = stack_env(), unique_namespace()
    log = tmp_path / "run_dog.log"
    args = ["--max-restarts", "100"] + (["--lockstep"] if mode == "lockstep" else [])
    dog = run_dog(env, ns, log, *args)
    watcher = Watcher(env, ns)
    rng = random.Random(int(os.environ.get("DOG_KILL_SEED", "0")))
    try:
        assert watcher.spin_until(lambda: watcher.x > 0.5, 60.0)
        kills = soak(2 if mode == "realtime" else 1, 20)
        took = []
        for _ in range(kills):
            watcher.spin(rng.uniform(0.3, 2.0))
            pid = child_pid(dog, "dqn_decision")
            assert pid is not None, log.read_text()[-2000:]
            os.kill(pid, signal.SIGKILL)
            t = watcher.walking_again(WALK_AGAIN_TIMEOUT_S if mode == "realtime" else 30.0)
            assert t is not None, f"not walking again: {log.read_text()[-2000:]}"
            took.append(t)
        print(f"{mode}: {kills} kills, {watcher.falls} falls, walking again after (s): {sorted(round(t, 1) for t in took)}")
        assert watcher.falls == 0, f"{watcher.falls} falls in {kills} kills"
    finally:
        watcher.close()
        kill_all([dog])


ORDERS = list(itertools.permutations(("sim_bridge", "joint_executor", "dqn_decision")))
WALK_ORDERS = ORDERS if SOAK else [("sim_bridge", "joint_executor", "dqn_decision"),
                                   ("joint_executor", "dqn_decision", "sim_bridge"),
                                   ("dqn_decision", "sim_bridge", "joint_executor")]
"""All six orders in `make soak`; in `make test` three, each node first (and last) once."""


@pytest.mark.parametrize("order", WALK_ORDERS, ids=["-".join(p[:1] for p in o) for o in WALK_ORDERS])
def test_any_start_order_ends_in_a_walking_dog(tmp_path, order):
    env, ns = stack_env(udp_only=False), unique_namespace()
    params = {"sim_bridge": ["mode:=realtime"], "joint_executor": ["mode:=realtime"], "dqn_decision": []}
    procs = []
    watcher = Watcher(env, ns)
    try:
        for i, package in enumerate(order):
            if i:
                watcher.spin(1.0)
            procs.append(node(package, env, ns, *params[package], log=tmp_path / f"{package}.log"))
        assert watcher.spin_until(lambda: watcher.x > 0.5, 30.0), {p: (tmp_path / f"{p}.log").read_text()[-800:] for p in order}
        assert watcher.falls == 0
    finally:
        watcher.close()
        kill_all(procs)


TRAIN_ORDERS = ORDERS if SOAK else [("dqn_decision", "sim_bridge", "joint_executor"), ("sim_bridge", "joint_executor", "dqn_decision")]


@pytest.mark.parametrize("order", TRAIN_ORDERS, ids=["-".join(p[:1] for p in o) for o in TRAIN_ORDERS])
def test_any_start_order_ends_in_a_training_run(tmp_path, order):
    env, ns = stack_env(udp_only=False), unique_namespace()
    out = tmp_path / "train"
    params = {"sim_bridge": ["auto_reset:=false", "episode_s:=1.0"], "joint_executor": [],
              "dqn_decision": ["mode:=train", "train_episodes:=3", "train_checkpoint_every:=1",
                               "train_keep_checkpoints:=2", f"train_output_dir:={out}"]}
    procs = []
    logs = {p: tmp_path / f"{p}.log" for p in order}
    try:
        for i, package in enumerate(order):
            if i:
                time.sleep(2.0)
            procs.append(node(package, env, ns, *params[package], log=logs[package]))
        deadline = time.perf_counter() + 60.0
        while time.perf_counter() < deadline and "train episode 3:" not in logs["dqn_decision"].read_text():
            time.sleep(0.2)
        text = logs["dqn_decision"].read_text()
        assert "train episode 3:" in text, {p: logs[p].read_text()[-1000:] for p in order}
        wanted = ["ckpt_000002.safetensors", "ckpt_000003.safetensors"]

        def kept():
            return sorted(p.name for p in (out / "checkpoints").glob("*.safetensors"))

        # The episode's log line comes just before its checkpoint is written and the old ones pruned.
        deadline = time.perf_counter() + 10.0
        while time.perf_counter() < deadline and kept() != wanted:
            time.sleep(0.1)
        assert kept() == wanted, "only the newest checkpoints stay"
    finally:
        kill_all(procs)


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm", "ctrl-c-background"])
def test_run_dog_sh_stops_cleanly_every_time(tmp_path, how):
    """ctrl-c-background: run_dog.sh started in the background by a script ignores SIGINT; its nodes do not."""
    env = stack_env()
    stops = soak(2, 30) if how != "ctrl-c-background" else soak(1, 10)
    for i in range(stops):
        ns = unique_namespace()
        log = tmp_path / f"run_dog_{i}.log"
        if how == "ctrl-c-background":
            # The script that started it ignores SIGINT too, so that it waits for run_dog.sh's own status.
            dog = start(["bash", "-c", f"trap '' INT; '{RUN_DOG}' --namespace {ns} & wait $!"], env, log)
        else:
            dog = run_dog(env, ns, log)
        watcher = Watcher(env, ns)
        try:
            assert watcher.spin_until(lambda: watcher.x > 0.1, 60.0), log.read_text()[-1000:]
            watcher.close()
            if how.startswith("ctrl-c"):
                os.killpg(dog.pid, signal.SIGINT)  # as a terminal does: the whole foreground group
            else:
                dog.send_signal(signal.SIGTERM)
            assert dog.wait(timeout=15) == 0, log.read_text()[-2000:]
            text = log.read_text()
            assert not traceback_lines(text), f"stop {i}: {traceback_lines(text)}"
            assert "restarting it in" not in text, "a stop is not a death to respawn"
        finally:
            kill_all([dog])


def test_twelve_gains_from_a_parameter_file_and_ros2_param_set(tmp_path):
    env, ns = stack_env(udp_only=False), unique_namespace()
    params = tmp_path / "gains.yaml"
    kp = [300.0] * 11 + [320.0]
    params.write_text("/**/joint_executor:\n  ros__parameters:\n"
                      f"    kp_nm_per_rad: {kp}\n    kd_nms_per_rad: 9\n")
    log = tmp_path / "executor.log"
    proc = start([sys.executable, "-m", "joint_executor.node", "--ros-args", "--params-file", str(params),
                  "-r", f"__ns:=/{ns}"], env, log)
    try:
        res = ros2(env, "param", "get", f"/{ns}/joint_executor", "kp_nm_per_rad")
        assert res.stdout.strip() == f"Double values are: array('d', {kp})", (res.stdout, res.stderr, log.read_text())
        res = ros2(env, "param", "get", f"/{ns}/joint_executor", "kd_nms_per_rad")
        assert res.stdout.strip() == "Integer value is: 9", "an integer in the file is taken as the number it is"
        res = ros2(env, "param", "set", f"/{ns}/joint_executor", "kp_nm_per_rad", str([250.0] * 12))
        assert res.returncode == 0 and res.stdout.strip() == "Set parameter successful", res
        res = ros2(env, "param", "set", f"/{ns}/joint_executor", "kp_nm_per_rad", "0.0")
        assert res.returncode == 1
        assert res.stderr.strip() == ("Setting parameter failed: parameter kp_nm_per_rad: every value must lie in "
                                      "[200, 600], got 0.0")
        res = ros2(env, "param", "get", f"/{ns}/joint_executor", "kp_nm_per_rad")
        assert res.stdout.strip() == f"Double values are: array('d', {[250.0] * 12})", "the refused value left no trace"
    finally:
        kill_all([proc])
