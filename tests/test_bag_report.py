"""dog-report --bag: the gait figures of a recorded run; the kinematics rebuilt from the bag's odometry and joint
states are those of the run itself."""

import json
import math

import numpy as np
import pytest

from dog_learning.bag_report import episodes_from_bag, recording
from dog_learning.report import main as report_main
from dog_tools.bag import BagWriter
from dog_common.params import step_to_stamp

NS = "/dog"


def _env_episode(seconds: float, seed: int):
    """An open-loop trot episode of the env: its gait recording and the qpos of every physics step."""
    from dog_learning.env import BionicDogEnv, EnvConfig
    from dqn_decision.policies import OpenLoopTrot

    env = BionicDogEnv(EnvConfig(episode_s=seconds), record=True)
    qpos = []
    record = env.recorder.record
    env.recorder.record = lambda physics: (qpos.append(physics.data.qpos.copy()), record(physics))
    policy = OpenLoopTrot(env)
    obs, _ = env.reset(seed=seed)
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        done = terminated or truncated
    return env.recorder.arrays(), np.array(qpos)


def _write_bag(folder, episodes, order=None, nan_steps=()):
    """The sim node's messages for each episode: odometry and joint states every step, reward terms every period
    (joints in `order`, indices into JOINT_NAMES, when given; the joint states of `nan_steps` hold a NaN)."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from dog_common.robots import BIONIC_DOG as robot

    bag = BagWriter(folder)
    for topic, kind in (("odom", "nav_msgs/msg/Odometry"), ("joint_states", "sensor_msgs/msg/JointState"),
                        ("reward_terms", "std_msgs/msg/Float64MultiArray")):
        bag.add_topic(f"{NS}/{topic}", kind)
    t_ns = 1_700_000_000_000_000_000
    for qpos in episodes:
        for step, q in enumerate(qpos):
            t_ns += 2_000_000
            sec, nanosec = step_to_stamp(step)
            index = list(order) if order is not None else list(range(robot.num_joints))
            angles = [float(q[7 + j]) for j in index]
            if step in nan_steps:
                angles[3] = float("nan")
            joints = JointState(name=[robot.joint_names[j] for j in index], position=angles)
            odom = Odometry()
            for msg in (joints, odom):
                msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            p, o = odom.pose.pose.position, odom.pose.pose.orientation
            p.x, p.y, p.z = (float(v) for v in q[:3])
            o.w, o.x, o.y, o.z = (float(v) for v in q[3:7])
            bag.write(f"{NS}/joint_states", serialize_message(joints), t_ns)
            bag.write(f"{NS}/odom", serialize_message(odom), t_ns)
            if step and step % 25 == 0:
                terms = Float64MultiArray(data=[0.0] * 7)
                terms.layout.data_offset = step
                bag.write(f"{NS}/reward_terms", serialize_message(terms), t_ns)
    bag.close()


@pytest.fixture(scope="module")
def trot_runs():
    """Two open-loop trot episodes of the env: their gait recordings and qpos."""
    first, first_q = _env_episode(0.4, seed=1)
    second, second_q = _env_episode(1.0, seed=2)
    return [first, second], [first_q, second_q]


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory, trot_runs):
    recordings, qpos = trot_runs
    folder = tmp_path_factory.mktemp("bags") / "trot"
    _write_bag(folder, qpos)
    return folder, recordings


def test_the_bag_gives_back_the_runs_kinematics(run_bag):
    folder, env_recordings = run_bag
    episodes = episodes_from_bag(folder, NS)
    assert len(episodes) == 2
    for episode, env_rec in zip(episodes, env_recordings):
        rec = recording(episode)
        assert len(rec["time_s"]) == len(env_rec["time_s"])
        np.testing.assert_allclose(rec["time_s"], env_rec["time_s"], atol=1e-9)
        for key in ("torso_m", "rpy_rad"):
            np.testing.assert_allclose(rec[key], env_rec[key], atol=1e-9, err_msg=key)
        # After mj_step MuJoCo's body and site positions are those of the step's start (the qpos before it), so the
        # env's feet and hips lag its qpos by one step; the bag's are computed from the qpos itself.
        for key in ("feet_m", "hips_m"):
            np.testing.assert_allclose(rec[key][:-1], env_rec[key][1:], atol=1e-9, err_msg=key)


def test_dog_report_bag_draws_the_gait_figures(run_bag, tmp_path, capsys):
    folder, env_recordings = run_bag
    assert report_main(["--bag", str(folder), "--out", str(tmp_path / "rep")]) == 0
    assert "figures in" in capsys.readouterr().out
    for name in ("displacement.png", "height.png", "foot_trajectory.png", "attitude.png"):
        data = (tmp_path / "rep" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name

    def refuse(name):
        raise ValueError(name)

    summary = json.loads((tmp_path / "rep" / "summary.json").read_text(), parse_constant=refuse)
    assert summary["episode"] == 1 and summary["episodes_in_bag"] == 2, "the longest episode by default"
    env = env_recordings[1]
    assert summary["gait"]["distance_m"] == pytest.approx(env["torso_m"][-1, 0] - env["torso_m"][0, 0], abs=1e-9)
    assert summary["gait"]["fell"] is False
    assert summary["samples"] == len(env_recordings[1]["time_s"])


def test_bad_bags_are_refused_clearly(run_bag, tmp_path, capsys):
    folder, _ = run_bag
    assert report_main(["--bag", str(tmp_path / "missing")]) == 2
    assert "no such bag" in capsys.readouterr().err
    assert report_main(["--bag", str(folder), "--namespace", "/cat"]) == 2
    assert "no /cat/odom" in capsys.readouterr().err
    assert report_main(["--bag", str(folder), "--episode", "5"]) == 2
    assert "the bag holds 2" in capsys.readouterr().err


def test_joint_states_are_matched_by_name_and_a_nan_state_is_skipped_with_a_warning(run_bag, trot_runs, tmp_path):
    folder, _ = run_bag
    recordings, qpos = trot_runs
    shuffled = [5, 0, 11, 3, 8, 1, 10, 2, 7, 4, 9, 6]
    _write_bag(tmp_path / "shuffled", qpos, order=shuffled, nan_steps=(7,))
    warnings = []
    episodes = episodes_from_bag(tmp_path / "shuffled", NS, warn=warnings.append)
    assert any("2 messages on /dog/joint_states skipped" in w and "not finite" in w for w in warnings), warnings
    plain = episodes_from_bag(folder, NS, warn=lambda _: None)
    assert len(episodes) == len(plain) == 2
    for got, want in zip(episodes, plain):
        rec, ref = recording(got), recording(want)
        keep = np.isin(want["stamps_ns"], got["stamps_ns"])
        assert keep.sum() == len(keep) - 1, "the NaN step is left out"
        for key in ("time_s", "torso_m", "feet_m", "hips_m"):
            np.testing.assert_allclose(rec[key], ref[key][keep], atol=1e-12, err_msg=f"{key}: joints matched by name")


def test_a_damaged_bag_is_reported_on_what_was_recovered(run_bag, tmp_path, capsys):
    import shutil

    folder, _ = run_bag
    bag = tmp_path / "cut"
    shutil.copytree(folder, bag, ignore=shutil.ignore_patterns("report"))
    path = next(bag.glob("*.mcap"))
    data = path.read_bytes()
    path.write_bytes(data[:len(data) * 3 // 4])
    assert report_main(["--bag", str(bag), "--out", str(tmp_path / "rep")]) == 0
    err = capsys.readouterr().err
    assert "dog-report: warning:" in err and "damaged bag" in err and "Traceback" not in err
    path.write_bytes(data[:200])  # nothing but the header and part of a chunk
    assert report_main(["--bag", str(bag), "--out", str(tmp_path / "rep2")]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_messages_that_do_not_decode_are_skipped_and_counted(tmp_path, capsys):
    bag = BagWriter(tmp_path / "garbage")
    bag.add_topic(f"{NS}/odom", "nav_msgs/msg/Odometry")
    bag.add_topic(f"{NS}/joint_states", "sensor_msgs/msg/JointState")
    for i in range(5):
        bag.write(f"{NS}/odom", b"\x00\x01\x00\x00" + bytes([255]) * (8 + i), 10**18 + i)
        bag.write(f"{NS}/joint_states", b"\x00\x01\x00\x00\xff\xff\xff\x7f", 10**18 + i)
    bag.close()
    assert report_main(["--bag", str(tmp_path / "garbage")]) == 2
    err = capsys.readouterr().err
    assert "10 messages that do not decode skipped" in err and "no /dog/odom with matching" in err


def test_the_bag_figures_show_the_recorded_episode(tmp_path, monkeypatch):
    import numpy as np

    from dog_common.robots import BIONIC_DOG
    from dog_learning import bag_report as module
    from dog_learning.figures import LEG, foot_relative
    from figure_spec import capture_figures

    drawn = capture_figures(monkeypatch, module)
    rng = np.random.default_rng(3)
    n = 30
    t = np.arange(n) * 0.002 + 4.0
    torso = np.c_[1.0 + 0.6 * (t - 4.0), rng.normal(size=n) * 0.01, 0.7 + 0.01 * rng.normal(size=n)]
    hips = np.repeat(torso[:, None, :], 4, axis=1)
    feet = hips + rng.normal(size=(n, 4, 3)) * 0.05
    rec = {"time_s": t, "torso_m": torso, "rpy_rad": rng.normal(size=(n, 3)) * 0.02, "hips_m": hips, "feet_m": feet}
    paths = module.bag_figures(rec, tmp_path, "episode 2")
    assert [p.name for p in paths] == ["displacement.png", "height.png", "foot_trajectory.png", "attitude.png"]
    assert all(drawn[p.name]["size"] == (7.0, 3.5) and drawn[p.name]["closed"] and p.exists() for p in paths)
    (disp,) = drawn["displacement.png"]["axes"]
    (line,) = disp["lines"]
    assert line["x"] == t.tolist() and line["y"] == (torso[:, 0] - 1.0).tolist() and line["label"] == "episode 2"
    assert (disp["xlabel"], disp["ylabel"], disp["title"]) == ("sim time (s)", "x (m)", "Forward displacement")
    assert disp["legend"]["texts"] == ["episode 2"]
    (height,) = drawn["height.png"]["axes"]
    line, home = height["lines"]
    assert line["y"] == torso[:, 2].tolist() and home["y"] == [BIONIC_DOG.geometry.home_torso_height_m] * 2
    assert (home["color"], home["lw"], home["style"], home["label"]) == ("k", 0.6, ":", "home height")
    assert (height["xlabel"], height["ylabel"], height["title"]) == ("sim time (s)", "z (m)", "Torso height")
    assert height["legend"]["texts"] == ["episode 2", "home height"]
    (foot,) = drawn["foot_trajectory.png"]["axes"]
    (line,) = foot["lines"]
    x, z = foot_relative(rec, LEG)
    assert (line["x"], line["y"], line["lw"], line["label"]) == (x.tolist(), z.tolist(), 0.8, "episode 2")
    assert (foot["xlabel"], foot["ylabel"], foot["title"]) == (
        "toe x relative to hip (m)", "toe height (m)", f"Foot trajectory ({BIONIC_DOG.leg_names[LEG]} leg, x–z)")
    assert foot["legend"]["texts"] == ["episode 2"]
    (att,) = drawn["attitude.png"]["axes"]
    roll, pitch = att["lines"]
    assert (roll["x"], roll["y"], roll["label"]) == (t.tolist(), rec["rpy_rad"][:, 0].tolist(), "roll")
    assert (pitch["x"], pitch["y"], pitch["label"]) == (t.tolist(), rec["rpy_rad"][:, 1].tolist(), "pitch")
    assert (att["xlabel"], att["ylabel"], att["title"]) == ("sim time (s)", "angle (rad)", "Roll and pitch (episode 2)")
    assert att["legend"]["texts"] == ["roll", "pitch"]


def test_a_recording_from_hand_made_samples():
    import numpy as np

    from dog_common.robots import BIONIC_DOG
    from dog_learning.bag_report import CONTACT_MARGIN_M
    from sim_bridge.physics import DogPhysics

    physics = DogPhysics()
    physics.reset(seed=0)
    home_q = physics.data.qpos[7:].copy()
    toe_z = physics.foot_positions_world_m[:, 2].min()
    torso_z = physics.data.qpos[2]
    radius = BIONIC_DOG.geometry.foot_radius_m
    touching = torso_z - toe_z + radius + 0.5 * CONTACT_MARGIN_M  # toes within the margin above touching
    lifted = touching + 0.2
    pose = lambda z: np.array([0.0, 0.0, z, 1.0, 0.0, 0.0, 0.0])  # noqa: E731
    stamps = [1_500_000_000, 2_000_000_000, 3_000_000_000]
    episode = {"stamps_ns": stamps, "poses": {stamps[0]: pose(touching), stamps[1]: pose(1.0), stamps[2]: pose(lifted)},
               "joints": {stamps[0]: home_q, stamps[1]: home_q[:11], stamps[2]: home_q}}
    rec = recording(episode)
    assert rec["time_s"].tolist() == [1.5, 3.0], "the sample without 12 joint angles is skipped, the next one kept"
    assert rec["torso_m"][:, 2].tolist() == [touching, lifted]
    assert rec["contacts"].tolist() == [[True] * 4, [False] * 4]


def test_the_bag_summary_gives_the_episodes_figures(run_bag, tmp_path):
    import shutil

    from dog_common import strict_json
    from dog_learning.bag_report import CONTACT_MARGIN_M, BagReportConfig, bag_report
    from dog_learning.metrics import gait_metrics
    from dog_tools.bag import BagError

    folder, _ = run_bag
    episodes = episodes_from_bag(folder, NS)
    out = bag_report(BagReportConfig(bag=str(folder), episode=0, out=str(tmp_path / "a" / "b")))
    assert out == tmp_path / "a" / "b"
    summary = json.loads((out / "summary.json").read_text())
    rec = recording(episodes[0])
    gait = json.loads(strict_json.dumps(gait_metrics(rec, episodes[0]["fell"]).as_dict()))
    assert summary == {"bag": str(folder), "episode": 0, "episodes_in_bag": 2, "samples": len(rec["time_s"]),
                       "sim_time_s": [float(rec["time_s"][0]), float(rec["time_s"][-1])], "gait": gait,
                       "contacts": f"estimated: toe centre within {CONTACT_MARGIN_M} m of its radius above the ground"}
    md = (out / "summary.md").read_text().splitlines()
    assert md[0] == f"# Recorded run: `{folder}`, episode 0 of 2"
    assert md[2].startswith(f"{len(rec['time_s'])} samples from {rec['time_s'][0]:.3f} to {rec['time_s'][-1]:.3f} s")
    assert f"| forward speed (m/s) | {gait['forward_speed_mps']:.3f} |" in md
    longest = int(np.argmax([len(e["stamps_ns"]) for e in episodes]))
    assert json.loads((bag_report(BagReportConfig(bag=str(folder), out=str(out))) / "summary.json").read_text())[
        "episode"] == longest, "the longest episode by default"
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    assert bag_report(BagReportConfig(bag=str(copy), episode=1)) == copy / "report", "beside the bag by default"
    mcap = next(copy.glob("*.mcap"))
    assert bag_report(BagReportConfig(bag=str(mcap), episode=1)) == copy / "report", "a bare .mcap: its folder"
    for bad in (2, -2):
        with pytest.raises(BagError) as refused:
            bag_report(BagReportConfig(bag=str(folder), episode=bad))
        assert str(refused.value) == f"{folder}: episode {bad} asked for, the bag holds 2 (0..1)"


def test_the_foot_is_drawn_relative_to_its_hip_in_the_heading_frame():
    from dog_common.robots import BIONIC_DOG
    from dog_learning.figures import foot_relative

    yaw = np.array([0.0, math.pi / 2])
    feet = np.zeros((2, 4, 3))
    hips = np.zeros((2, 4, 3))
    feet[:, 1] = [[0.3, 0.1, 0.05], [0.2, 0.4, 0.06]]
    hips[:, 1] = [[0.1, 0.0, 0.5], [0.1, 0.1, 0.5]]
    rec = {"rpy_rad": np.c_[np.zeros((2, 2)), yaw], "feet_m": feet, "hips_m": hips}
    x, z = foot_relative(rec, 1)
    assert x.tolist() == pytest.approx([0.2, 0.3]), "0.2 m ahead; then 0.3 m ahead of a hip facing +y"
    assert z.tolist() == pytest.approx([0.05 - BIONIC_DOG.geometry.foot_radius_m, 0.06 - BIONIC_DOG.geometry.foot_radius_m])


def test_dog_report_bag_prints_the_summary_and_where_the_figures_are(run_bag, tmp_path, capsys):
    from dog_learning import bag_report as module

    folder, _ = run_bag
    out = tmp_path / "rep"
    assert module.main(["--bag", str(folder), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed == (out / "summary.md").read_text() + "\n" + f"figures in {out}\n"
    with pytest.raises(SystemExit):
        module.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert text.startswith("usage: dog-report --bag [-h] ") and " ".join(module.__doc__.split()) in text
