"""The nodes as separate processes: run_dog.sh observed by a probe, SIGKILL of the decision node, clean exits."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stack_harness import _default_sigint
from test_ros_harness import Probe, isolated_env, unique_namespace

ROOT = Path(__file__).resolve().parents[1]
RUN_DOG = ROOT / "ros_ws" / "run_dog.sh"


class ProbeProcess:
    """A probe node in this process, on the DDS domain of `env`."""

    def __init__(self, env: dict, namespace: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.probe = Probe(self.context, namespace)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.probe.node)

    def spin_until(self, done, timeout_s: float) -> bool:
        deadline = time.perf_counter() + timeout_s
        while time.perf_counter() < deadline and not done():
            self.executor.spin_once(timeout_sec=0.05)
        return bool(done())

    def close(self) -> None:
        self.probe.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


def _start(args: list[str], env: dict) -> subprocess.Popen:
    # A session of its own, so that cleanup can kill run_dog.sh together with the nodes it started.
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
                            start_new_session=True, preexec_fn=_default_sigint)


def _node(package: str, env: dict, namespace: str, *params: str) -> subprocess.Popen:
    args = [sys.executable, "-m", f"{package}.node", "--ros-args", "-r", f"__ns:=/{namespace}"]
    for p in params:
        args += ["-p", p]
    return _start(args, env)


def _kill_all(procs) -> None:
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(timeout=10)


def _x(probe) -> float:
    return probe.odom_xyz[-1][1] if probe.odom_xyz else 0.0


def _sim_s(probe) -> float:
    return probe.odom_xyz[-1][0] if probe.odom_xyz else 0.0


def test_run_dog_sh_walks_and_stops_cleanly():
    env, ns = isolated_env(), unique_namespace()
    proc = _start(["bash", str(RUN_DOG), "--namespace", ns], env)
    pp = ProbeProcess(env, ns)
    try:
        probe = pp.probe
        assert pp.spin_until(lambda: _x(probe) > 1.0, 60.0), f"no forward progress; x={_x(probe):.3f}"
        assert probe.joint_names == tuple(__import__("dog_common.robots", fromlist=["x"]).BIONIC_DOG.joint_names)
        # Each topic is matched on its own, so imu may arrive some time after odom.
        assert pp.spin_until(lambda: probe.imu > 0 and probe.joint_states > 0, 10.0), (probe.imu, probe.joint_states)
        assert pp.spin_until(lambda: len(probe.reward_terms) >= 40, 30.0)
        tags = [tag for tag, _, _ in probe.reward_terms]
        steps = [b - a for a, b in zip(tags, tags[1:]) if b > a]
        assert steps and all(d == 25 for d in steps), f"one reward per 25 physics steps (the decision rate); got {set(steps)}"
        low = [(t, z) for t, _, _, z in probe.odom_xyz if z <= 0.4]
        assert not low, f"the torso dropped below 0.4 m: first at t={low[0][0]:.3f} s, z={low[0][1]:.3f} m"
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=10)
        assert proc.returncode == 0, out
        assert "Traceback" not in out
    finally:
        pp.close()
        _kill_all([proc])


def test_decision_sigkill_holds_then_a_restarted_decision_node_resumes():
    env, ns = isolated_env(udp_only=True), unique_namespace()
    long_episode = "episode_s:=1000.0"
    sim = _node("sim_bridge", env, ns, long_episode, "status_period_s:=0.0")
    executor = _node("joint_executor", env, ns, "target_timeout_s:=0.3")
    decision = _node("dqn_decision", env, ns)
    procs = [sim, executor, decision]
    pp = ProbeProcess(env, ns)
    try:
        probe = pp.probe
        assert pp.spin_until(lambda: _x(probe) > 0.5, 60.0), "the dog did not start walking"
        decision.send_signal(signal.SIGKILL)
        decision.wait(timeout=10)
        killed_at = len(probe.odom_xyz)
        sim_s_at_kill, x_kill = _sim_s(probe), _x(probe)
        # The probe may lag the sim, so judge the hold over a window well after the kill, in sim time.
        kept_running = pp.spin_until(lambda: _sim_s(probe) > sim_s_at_kill + 1.0, 60.0)
        assert sim.poll() is None and executor.poll() is None
        assert kept_running, "the sim must keep running while the executor holds"
        sim_s_hold, x_hold = _sim_s(probe), _x(probe)
        assert pp.spin_until(lambda: _sim_s(probe) > sim_s_hold + 1.0, 60.0), "the sim stopped while holding"
        after = probe.odom_xyz[killed_at:]
        assert after and min(z for _, _, _, z in after) > 0.5, "the dog fell while holding"
        # Walking on covers about 1 m per sim-s; a held dog settles and may creep a few centimetres (in-process, 60 holds
        # from random moments moved up to 0.044 m between 1 and 2 s after the hold: bench/probes/probe_hold_creep.py).
        moved = [round(x - x_hold, 3) for _, x, _, _ in probe.odom_xyz[killed_at:]][::25]
        assert abs(_x(probe) - x_hold) < 0.2, f"the executor holds a pose; the dog must not walk on: {moved}"
        assert x_hold - x_kill < 1.5
        x_hold = _x(probe)
        decision = _node("dqn_decision", env, ns)
        procs.append(decision)
        assert pp.spin_until(lambda: _x(probe) > x_hold + 0.5, 60.0), "a restarted decision node must resume walking"
        assert min(z for _, _, _, z in probe.odom_xyz[killed_at:]) > 0.4
        for p in (decision, executor, sim):
            p.send_signal(signal.SIGTERM)
            p.wait(timeout=2.0)
            assert p.returncode == 0, p.communicate()[0]
    finally:
        pp.close()
        _kill_all(procs)


@pytest.mark.parametrize("package", ["sim_bridge", "joint_executor", "dqn_decision"])
def test_console_script_exits_0_on_ctrl_c(package):
    env = isolated_env()
    script = Path(sys.executable).with_name(package)
    assert script.exists(), f"console script {script} is not installed"
    proc = _start([str(script), "--ros-args", "-r", f"__ns:=/{unique_namespace()}", "-p", "mode:=realtime" if package != "dqn_decision" else "mode:=run"], env)
    try:
        out_ready = _wait_for_line(proc, "mode", 30.0)
        assert out_ready, "the node did not start"
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=2.0)
        assert proc.returncode == 0
    finally:
        _kill_all([proc])


def _wait_for_line(proc, text: str, timeout_s: float) -> bool:
    fd = proc.stdout.fileno()
    os.set_blocking(fd, False)
    deadline = time.perf_counter() + timeout_s
    seen = b""
    while time.perf_counter() < deadline and proc.poll() is None:
        try:
            seen += os.read(fd, 65536)
        except BlockingIOError:
            pass
        if text.encode() in seen:
            return True
        time.sleep(0.05)
    return False


def test_a_bad_parameter_stops_the_node_with_a_clear_error():
    env = isolated_env()
    proc = _node("sim_bridge", env, unique_namespace(), "mode:=warp")
    try:
        out, _ = proc.communicate(timeout=30)
        assert proc.returncode == 2
        assert "mode must be one of" in out
    finally:
        _kill_all([proc])


def test_run_dog_sh_command_runs_the_shipped_command_policy(tmp_path):
    """--command without --policy: the command-following DQN (what make demo's --patrol implies), standing until cmd_vel."""
    from stack_harness import run_dog

    env, ns = isolated_env(udp_only=True), unique_namespace()
    log = tmp_path / "run_dog.log"
    proc = run_dog(env, ns, log, "--command", "--lockstep")
    try:
        deadline = time.perf_counter() + 60.0
        while time.perf_counter() < deadline and "t=  1.00 s" not in log.read_text():
            time.sleep(0.1)
        text = log.read_text()
        assert f"[{ns}.dqn_decision]: run mode, policy command, observation command, action set steering" in text, text[-2000:]
        assert f"[{ns}.sim_bridge]: lockstep mode" in text and "episodes of 600.0 s" in text, text[-2000:]
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        _kill_all([proc])


def test_run_dog_sh_flags_and_its_status_when_a_node_dies_for_good(tmp_path):
    from stack_harness import child_pid, run_dog

    env, ns = isolated_env(udp_only=True), unique_namespace()
    params = tmp_path / "params.yaml"
    params.write_text("/**/sim_bridge:\n  ros__parameters:\n    mode: realtime\n    status_period_s: 0.25\n"
                      "/**/joint_executor:\n  ros__parameters:\n    mode: realtime\n")
    log = tmp_path / "run_dog.log"
    proc = run_dog(env, ns, log, "--lockstep", "--policy", "trot", "--params", str(params), "--no-respawn")
    try:
        deadline = time.perf_counter() + 60.0
        while time.perf_counter() < deadline and "t=  1.00 s" not in log.read_text():
            time.sleep(0.1)
        text = log.read_text()
        assert f"[{ns}.sim_bridge]: lockstep mode" in text and f"[{ns}.joint_executor]: lockstep mode" in text, \
            "--lockstep overrides the file's realtime"
        assert f"[{ns}.dqn_decision]: run mode, open-loop trot" in text, "--policy trot"
        assert "t=  0.25 s" in text and "t=  0.50 s" in text, "--params: the file's status_period_s"
        os.kill(child_pid(proc, "dqn_decision"), signal.SIGKILL)
        assert proc.wait(timeout=15) == 137, "with --no-respawn a node's death stops all, with its status"
        assert "run_dog.sh: dqn_decision exited with status 137; stopping the others" in log.read_text()
    finally:
        _kill_all([proc])
    bad = run_dog(env, unique_namespace(), tmp_path / "bad.log", "--respawn-delay", "soon")
    assert bad.wait(timeout=10) == 2 and "--respawn-delay needs seconds" in (tmp_path / "bad.log").read_text()
    for laps in ("0", "two"):
        bad = run_dog(env, unique_namespace(), tmp_path / "bad.log", "--patrol", laps)
        assert bad.wait(timeout=10) == 2 and "--patrol needs a whole number of laps" in (tmp_path / "bad.log").read_text()
