"""The decision node on another host: two network namespaces joined by a veth pair, DDS over that link only."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest

from stack_harness import kill_all, soak, start
from test_ros_harness import next_domain_id


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True)


class TwoHosts:
    """Namespaces A and B with one veth pair: A has 10.200.N.1, B 10.200.N.2, each its own loopback."""

    def __init__(self) -> None:
        tag = os.getpid() % 200
        self.a, self.b = f"dogA{os.getpid()}", f"dogB{os.getpid()}"
        self.veth_a, self.veth_b = f"vda{tag}", f"vdb{tag}"
        self.ip_a, self.ip_b = f"10.200.{tag}.1", f"10.200.{tag}.2"
        steps = [("netns", "add", self.a), ("netns", "add", self.b),
                 ("link", "add", self.veth_a, "type", "veth", "peer", "name", self.veth_b),
                 ("link", "set", self.veth_a, "netns", self.a), ("link", "set", self.veth_b, "netns", self.b),
                 ("-n", self.a, "addr", "add", f"{self.ip_a}/24", "dev", self.veth_a),
                 ("-n", self.b, "addr", "add", f"{self.ip_b}/24", "dev", self.veth_b),
                 ("-n", self.a, "link", "set", self.veth_a, "up"), ("-n", self.b, "link", "set", self.veth_b, "up"),
                 ("-n", self.a, "link", "set", "lo", "up"), ("-n", self.b, "link", "set", "lo", "up")]
        for step in steps:
            res = _ip(*step)
            if res.returncode != 0:
                self.close()
                raise RuntimeError(f"ip {' '.join(step)}: {res.stderr.strip()}")

    def bytes_on_link(self) -> int:
        """Bytes received on A's end of the link."""
        out = _ip("-n", self.a, "-s", "-j", "link", "show", self.veth_a).stdout
        return int(json.loads(out)[0]["stats64"]["rx"]["bytes"])

    def close(self) -> None:
        _ip("netns", "del", self.a)
        _ip("netns", "del", self.b)


def _hosts_or_skip() -> TwoHosts:
    if os.geteuid() != 0:
        pytest.skip("building network namespaces needs root (ip netns); run the tests as root to include this one")
    if shutil.which("ip") is None:
        pytest.skip("the ip command (iproute2) is not installed")
    try:
        return TwoHosts()
    except RuntimeError as exc:
        pytest.skip(f"network namespaces are not available here: {exc}")


def test_decision_node_in_another_namespace_drives_the_dog(tmp_path):
    hosts = _hosts_or_skip()
    episodes = soak(2, 10)
    episode_s = 3.0 if episodes == 2 else 10.0
    domain = str(next_domain_id())
    stats = tmp_path / "sim_stats.json"

    def env_for(peer: str) -> dict:
        env = dict(os.environ, ROS_DOMAIN_ID=domain, PYTHONUNBUFFERED="1", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   ROS_STATIC_PEERS=peer, FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
        return env

    def in_ns(ns: str, peer: str, package: str, *params: str, log: str) -> subprocess.Popen:
        args = ["ip", "netns", "exec", ns, sys.executable, "-m", f"{package}.node", "--ros-args"]
        for p in params:
            args += ["-p", p]
        return start(args, env_for(peer), tmp_path / log)

    procs = []
    try:
        before = hosts.bytes_on_link()
        procs.append(in_ns(hosts.a, hosts.ip_b, "sim_bridge", "mode:=realtime", f"episode_s:={episode_s}",
                           f"stats_path:={stats}", log="sim.log"))
        procs.append(in_ns(hosts.a, hosts.ip_b, "joint_executor", "mode:=realtime", log="executor.log"))
        procs.append(in_ns(hosts.b, hosts.ip_a, "dqn_decision", log="decision.log"))
        sim_log = tmp_path / "sim.log"
        deadline = time.perf_counter() + 30.0 + episodes * (episode_s + 2.0)
        ended = []
        while time.perf_counter() < deadline:
            ended = re.findall(r"episode \d+ ended \((.*?)\) at t=[\d.]+ s, x=(-?[\d.]+) m", sim_log.read_text())
            if len(ended) >= episodes + 1:
                break
            time.sleep(0.5)
        sim = procs[0]
        os.killpg(sim.pid, signal.SIGTERM)
        sim.wait(timeout=10)
        logs = {p: (tmp_path / p).read_text()[-1500:] for p in ("sim.log", "executor.log", "decision.log")}
        # The first episode may have started before the decision node was discovered: judge the ones after it.
        judged = ended[1:episodes + 1]
        assert len(judged) == episodes, logs
        assert all(reason == "time limit" for reason, _ in judged), judged
        assert all(float(x) > 0.6 * episode_s for _, x in judged), f"distances {judged}"
        figures = json.loads(stats.read_text())
        assert figures["falls"] == 0 and figures["realtime"]["max_effort_age_steps"] == 0
        crossed = hosts.bytes_on_link() - before
        assert crossed > 100_000, f"only {crossed} bytes crossed the link: the nodes did not talk over it"
    finally:
        kill_all(procs)
        hosts.close()
