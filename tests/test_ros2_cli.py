"""Tests for the `ros2` command-line stand-in in tools/ros2cli_shim."""

import importlib.util
import itertools
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')

ROOT = Path(__file__).resolve().parents[1]
SHIM_DIR = ROOT / 'tools' / 'ros2cli_shim'
SHIM = SHIM_DIR / 'ros2_shim.py'
LAUNCHER = SHIM_DIR / 'ros2'
_counter = itertools.count()


def _load_shim():
    """Import ros2_shim.py as a module."""
    spec = importlib.util.spec_from_file_location('ros2_shim', SHIM)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


shim = _load_shim()


class Graph:
    """A private ROS domain for one test: environment, topic prefix and shim runner."""

    def __init__(self, monkeypatch):
        n = next(_counter)
        self.domain = 50 + (os.getpid() + n) % 50
        monkeypatch.setenv('ROS_DOMAIN_ID', str(self.domain))
        monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.env = dict(os.environ)
        self.env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
        self.prefix = f'/shim_test_{os.getpid()}_{n}'

    def run(self, *args, timeout=30):
        """Run the shim to completion and return the CompletedProcess."""
        return subprocess.run([sys.executable, str(SHIM), *args], env=self.env,
                              capture_output=True, text=True, timeout=timeout)

    def start(self, *args):
        """Start the shim in the background."""
        return subprocess.Popen([sys.executable, str(SHIM), *args], env=self.env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


class Peer:
    """An rclpy node in its own Context, spun by a background thread."""

    def __init__(self, domain):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('shim_test_peer', context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def _spin(self):
        while not self._stop.is_set() and self.ctx.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def publish_every(self, msg_type, topic, period, msg, qos=10):
        """Publish `msg` on `topic` every `period` seconds."""
        pub = self.node.create_publisher(msg_type, topic, qos)
        self.node.create_timer(period, lambda: pub.publish(msg))
        return pub

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=5)
        self.executor.shutdown(timeout_sec=1)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def graph(monkeypatch):
    """Give the test its own domain id and topic prefix."""
    return Graph(monkeypatch)


def test_echo_float32_once(graph):
    """`topic echo TOPIC TYPE --once` prints one message as YAML and exits."""
    from std_msgs.msg import Float32

    topic = graph.prefix + '/t'
    with Peer(graph.domain) as peer:
        peer.publish_every(Float32, topic, 0.1, Float32(data=1.5))
        res = graph.run('topic', 'echo', topic, 'std_msgs/msg/Float32', '--once', '--timeout', '20')
    assert res.returncode == 0, res.stderr
    assert res.stdout == 'data: 1.5\n---\n'


def test_echo_joint_state_discovers_type_and_best_effort(graph):
    """Echo without a type finds it in the graph and receives from a best-effort publisher."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    topic = graph.prefix + '/joint_states'
    msg = JointState(name=['fl_hip', 'fl_knee'], position=[0.5, -1.25])
    msg.header.stamp.sec = 7
    msg.header.stamp.nanosec = 5
    msg.header.frame_id = 'base'
    with Peer(graph.domain) as peer:
        peer.publish_every(JointState, topic, 0.05, msg, qos_profile_sensor_data)
        res = graph.run('topic', 'echo', topic, '--once', '--timeout', '20')
        field = graph.run('topic', 'echo', topic, '--once', '--timeout', '20', '--field', 'header.stamp')
    assert res.returncode == 0, res.stderr
    assert res.stdout == (
        'header:\n  stamp:\n    sec: 7\n    nanosec: 5\n  frame_id: base\n'
        'name:\n- fl_hip\n- fl_knee\nposition:\n- 0.5\n- -1.25\nvelocity: []\neffort: []\n---\n')
    assert field.returncode == 0, field.stderr
    assert field.stdout == 'sec: 7\nnanosec: 5\n---\n'


def test_topic_list_shows_types(graph):
    """`topic list -t` shows a published topic with its type in brackets."""
    from std_msgs.msg import Float32

    topic = graph.prefix + '/reward'
    with Peer(graph.domain) as peer:
        peer.publish_every(Float32, topic, 0.1, Float32(data=0.25))
        res = graph.run('topic', 'list', '-t', '--spin-time', '3')
        plain = graph.run('topic', 'list', '--spin-time', '3')
    assert res.returncode == 0, res.stderr
    assert f'{topic} [std_msgs/msg/Float32]' in res.stdout.splitlines()
    assert topic in plain.stdout.splitlines()


def test_pub_once_is_received(graph):
    """`topic pub --once` waits for the subscriber, publishes once and exits."""
    from std_msgs.msg import Float64MultiArray

    topic = graph.prefix + '/cmd'
    got = []
    with Peer(graph.domain) as peer:
        peer.node.create_subscription(Float64MultiArray, topic, got.append, 10)
        res = graph.run('topic', 'pub', '--once', topic, 'std_msgs/Float64MultiArray',
                        '{data: [1.0, 2.0]}')
        deadline = time.monotonic() + 3
        while not got and time.monotonic() < deadline:
            time.sleep(0.05)
    assert res.returncode == 0, res.stderr
    assert 'publishing #1: std_msgs.msg.Float64MultiArray(' in res.stdout
    assert len(got) == 1
    assert list(got[0].data) == [1.0, 2.0]


def test_hz_reports_rate(graph):
    """`topic hz --duration` prints ros2cli-style rate lines near the publisher's 20 Hz."""
    from std_msgs.msg import Float32

    topic = graph.prefix + '/hz'
    with Peer(graph.domain) as peer:
        peer.publish_every(Float32, topic, 0.05, Float32(data=1.0))
        start = time.monotonic()
        res = graph.run('topic', 'hz', topic, '--duration', '4', '--window', '50')
        elapsed = time.monotonic() - start
    assert res.returncode == 0, res.stderr
    rates = [float(r) for r in re.findall(r'^average rate: (\d+\.\d{3})$', res.stdout, re.M)]
    assert rates, res.stdout
    assert 15.0 < rates[-1] < 25.0
    assert re.search(r'^\tmin: \d+\.\d{3}s max: \d+\.\d{3}s std dev: \d+\.\d{5}s window: \d+$',
                     res.stdout, re.M)
    assert elapsed < 10


def test_topic_info_counts(graph):
    """`topic info` prints the type and the publisher and subscription counts."""
    from std_msgs.msg import Float32

    topic = graph.prefix + '/info'
    with Peer(graph.domain) as peer:
        peer.publish_every(Float32, topic, 0.1, Float32())
        res = graph.run('topic', 'info', topic)
        verbose = graph.run('topic', 'info', topic, '-v')
    assert res.returncode == 0, res.stderr
    assert res.stdout == 'Type: std_msgs/msg/Float32\nPublisher count: 1\nSubscription count: 0\n'
    assert 'Node name: shim_test_peer' in verbose.stdout
    assert 'Reliability: RELIABLE' in verbose.stdout


def test_unknown_topic_info_fails(graph):
    """`topic info` on a topic nobody uses exits 1 with one line."""
    res = graph.run('topic', 'info', graph.prefix + '/nobody', '--spin-time', '0.5')
    assert res.returncode == 1
    assert res.stderr.strip() == f"Unknown topic '{graph.prefix}/nobody'"


def test_unknown_commands_exit_2(graph):
    """Unsupported commands and verbs print one line naming what is supported and exit 2."""
    for args in (['frobnicate'], ['topic', 'frob'], ['service', 'list']):
        res = graph.run(*args)
        assert res.returncode == 2
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1
        assert args[-1] in lines[0] and 'ros2 topic' in lines[0]


def test_help_exits_0(graph):
    """`--help` works at every level and documents the hz extension."""
    for args in (['--help'], ['topic', '--help'], ['topic', 'echo', '--help'], []):
        res = graph.run(*args)
        assert res.returncode == 0, res.stderr
        assert 'usage: ros2' in res.stdout
    assert '--duration' in graph.run('topic', 'hz', '--help').stdout


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_signal_exits_quietly(graph, signum):
    """SIGTERM or Ctrl-C while echoing ends the process with status 0 and nothing on stderr."""
    proc = graph.start('topic', 'echo', graph.prefix + '/quiet', 'std_msgs/msg/Float32')
    time.sleep(1.5)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert err == ''


def test_launcher_prefers_real_ros2(tmp_path):
    """The launcher hands over to another `ros2` on PATH."""
    real = tmp_path / 'real'
    real.mkdir()
    (real / 'ros2').write_text('#!/bin/sh\necho "REAL $*"\n')
    (real / 'ros2').chmod(0o755)
    env = dict(os.environ, PATH=f'{SHIM_DIR}:{real}:/usr/bin:/bin')
    env.pop('ROS2_SHIM', None)
    res = subprocess.run([str(LAUNCHER), 'topic', 'list'], env=env, capture_output=True, text=True,
                         timeout=10)
    assert res.stdout == 'REAL topic list\n'


def test_launcher_falls_back_to_shim(tmp_path):
    """Without another `ros2`, the launcher runs ros2_shim.py next to it with the python next to it."""
    bin_dir = tmp_path / 'bin'
    bin_dir.mkdir()
    shutil.copy(LAUNCHER, bin_dir / 'ros2')
    shutil.copy(SHIM, bin_dir / 'ros2_shim.py')
    (bin_dir / 'python').symlink_to(sys.executable)
    env = dict(os.environ, PATH=f'{bin_dir}:/usr/bin:/bin')
    env.pop('ROS2_SHIM', None)
    res = subprocess.run(['ros2', '--help'], env=env, capture_output=True, text=True, timeout=20)
    assert res.returncode == 0, res.stderr
    assert 'stand-in' in res.stdout
    res = subprocess.run(['ros2', 'bag', 'play'], env=env, capture_output=True, text=True, timeout=20)
    assert res.returncode == 2


def test_message_to_yaml_shapes():
    """Floats keep repr precision, fixed arrays become lists, strings quote only when YAML needs it."""
    from sensor_msgs.msg import Imu, JointState

    imu = Imu()
    imu.orientation.w = 1.0
    imu.orientation_covariance[0] = 0.1
    text = shim.message_to_yaml(imu)
    assert 'orientation:\n  x: 0.0\n  y: 0.0\n  z: 0.0\n  w: 1.0\n' in text
    assert 'orientation_covariance:\n- 0.1\n- 0.0\n' in text
    assert "frame_id: ''" in text
    assert "orientation_covariance: '<array type: double[9]>'" in shim.message_to_yaml(imu, no_arr=True)

    js = JointState(name=['a: b', 'fl_hip'], effort=[float('nan')])
    text = shim.message_to_yaml(js)
    assert "- 'a: b'\n- fl_hip\n" in text
    assert 'effort:\n- .nan\n' in text
    assert "name: '<sequence type: string, length: 2>'" in shim.message_to_yaml(js, no_arr=True)
    assert shim.message_to_yaml(js, truncate_length=1).count('...') == 2


def test_set_message_fields_nested():
    """YAML values fill nested messages, sequences of messages and typed arrays."""
    from std_msgs.msg import Float64MultiArray

    msg = Float64MultiArray()
    setters = []
    shim.set_message_fields(
        msg, {'layout': {'dim': [{'label': 'joints', 'size': 2, 'stride': 2}], 'data_offset': 1},
              'data': [1, 2.5]}, setters)
    assert msg.layout.dim[0].label == 'joints' and msg.layout.dim[0].size == 2
    assert msg.layout.data_offset == 1
    assert list(msg.data) == [1.0, 2.5]
    with pytest.raises(AttributeError):
        shim.set_message_fields(msg, {'nope': 1}, setters)
    assert shim.get_message_class('std_msgs/Float32') is shim.get_message_class('std_msgs/msg/Float32')
