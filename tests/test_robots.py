"""The robot as a value: the registry, specs read from their model, a user's MJCF + YAML robot, leg kinematics."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG, DEFAULT_ROBOT, ROBOTS, LegKinematics, get_robot


def _custom_robot(tmp_path, xml_edit=None, **spec_edits):
    """A copy of the bundled model and a YAML spec for it (name my_dog), optionally edited."""
    import yaml

    xml = BIONIC_DOG.model_file.read_text()
    if xml_edit is not None:
        xml = xml_edit(xml)
    (tmp_path / "my_dog.xml").write_text(xml)
    spec = {"name": "my_dog", "model": "my_dog.xml", "leg_layout": "pitch_pitch_pitch",
            "legs": [{"name": leg.name, "left": leg.left, "front": leg.front, "joints": list(leg.joints),
                      "foot_site": leg.foot_site, "foot_geom": leg.foot_geom} for leg in BIONIC_DOG.legs],
            "paper_joint_names": list(BIONIC_DOG.paper_joint_names), **spec_edits}
    path = tmp_path / "my_dog.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def test_the_registry_holds_the_papers_dog_as_the_default():
    assert DEFAULT_ROBOT == "bionic_dog" and ROBOTS[DEFAULT_ROBOT] is BIONIC_DOG is get_robot()
    assert get_robot("bionic_dog") is BIONIC_DOG and get_robot(BIONIC_DOG) is BIONIC_DOG
    with pytest.raises(ValueError, match=r"^unknown robot 'go7': one of \('bionic_dog', 'go1', 'go2'\) or a spec file \(\.yaml\)$"):
        get_robot("go7")
    assert BIONIC_DOG.joint_names[:3] == ("fl_hip", "fl_knee", "fl_ankle") and BIONIC_DOG.leg_is_left == (True, False, True, False)
    assert BIONIC_DOG.paper_joint_names[:4] == ("fl_hip", "fr_hip", "hl_hip", "hr_hip")


def test_a_spec_file_may_end_in_yml(tmp_path):
    path = _custom_robot(tmp_path)
    yml = path.rename(path.with_suffix(".yml"))
    assert get_robot(str(yml)).name == "my_dog"


def test_geometry_is_read_from_the_model():
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(BIONIC_DOG.model_file))
    g = BIONIC_DOG.geometry
    for i, leg in enumerate(BIONIC_DOG.legs):
        thigh = model.jnt_bodyid[model.joint(leg.joints[0]).id]
        assert np.array_equal(g.hip_offsets_m[i], model.body_pos[thigh])
    assert np.array_equal(g.hip_offsets_m, [[0.33, 0.17, 0], [0.33, -0.17, 0], [-0.33, 0.17, 0], [-0.33, -0.17, 0]])
    kin = BIONIC_DOG.kinematics
    assert (kin.thigh_m, kin.shank_m, kin.foot_m, g.foot_radius_m) == (0.30, 0.30, 0.12, 0.025)
    assert g.home_torso_height_m == 0.70 and np.array_equal(g.home_joint_positions_rad, model.key("home").qpos[7:])
    assert not g.hip_offsets_m.flags.writeable


def test_a_moved_hip_in_the_model_moves_the_robots_hips(tmp_path):
    from sim_bridge.physics import DogPhysics

    path = _custom_robot(tmp_path, lambda xml: xml.replace('name="fl_thigh" pos="0.33 0.17 0"', 'name="fl_thigh" pos="0.31 0.17 0"'))
    spec = get_robot(str(path))
    assert spec.name == "my_dog" and spec.geometry.hip_offsets_m[0, 0] == 0.31 and spec.geometry.hip_offsets_m[1, 0] == 0.33
    physics = DogPhysics(robot=spec)
    rot = physics.data.xmat[physics.torso_body_id].reshape(3, 3)
    assert np.allclose(physics.hip_positions_world_m[0], physics.data.xpos[physics.torso_body_id] + rot @ [0.31, 0.17, 0.0])


def test_a_users_robot_from_mjcf_and_yaml_runs_like_the_bundled_one(tmp_path):
    from dog_learning.env import BionicDogEnv, EnvConfig

    path = _custom_robot(tmp_path)
    trajectories = []
    for robot in ("bionic_dog", str(path)):
        env = BionicDogEnv(EnvConfig(robot=robot, episode_s=1.0))
        env.reset(seed=3)
        for k in range(20):
            obs, reward, *_ = env.step(k % env.action_space.n)
        trajectories.append((obs.copy(), reward, env.physics.data.qpos.copy()))
    (a_obs, a_r, a_q), (b_obs, b_r, b_q) = trajectories
    assert np.array_equal(a_obs, b_obs) and a_r == b_r and np.array_equal(a_q, b_q)


def test_a_policy_for_another_robot_is_refused(tmp_path):
    from dqn_decision.contract import PolicyContractError, policy_contract
    from dqn_decision.controller import ControllerConfig
    from dqn_decision.node_config import resolve_policy
    from dqn_decision.node_config import DecisionNodeConfig
    from dqn_decision.policy import load_policy, named_policy_path

    path = _custom_robot(tmp_path)
    mine = policy_contract(ControllerConfig(robot=str(path)))
    assert mine.robot == "my_dog" and mine.joint_names == BIONIC_DOG.joint_names
    with pytest.raises(PolicyContractError, match=r"policy_robust.safetensors: the policy drives robot 'bionic_dog', not 'my_dog'$"):
        load_policy(named_policy_path("robust"), expected=mine)
    with pytest.raises(PolicyContractError, match=r"command.safetensors \(parameter robot\): the policy drives robot 'bionic_dog', not 'my_dog'$"):
        resolve_policy(DecisionNodeConfig(policy="command"), ControllerConfig(robot=str(path)))


def test_shipped_policies_written_before_robots_were_values_are_the_papers_dogs():
    import json

    from dqn_decision.policy import load_policy, named_policy_path, sidecar_path

    for name in ("shipped", "robust", "careful", "command"):
        path = named_policy_path(name)
        assert "robot" not in json.loads(sidecar_path(path).read_text())["contract"]
        assert load_policy(path).contract.robot == "bionic_dog"


@pytest.mark.parametrize("edit, message", [
    ({"wings": 2}, r"unknown robot spec keys \['wings'\]"),
    ({"legs": "four"}, r"legs must be a list of mappings"),
    ({"model": "nowhere.xml"}, r"model file .*nowhere\.xml does not exist"),
    ({"physics_dt_s": 0.004}, r"my_dog: the model's timestep 0\.002 is not physics_dt_s 0\.004"),
    ({"torque_limit_nm": 40.0}, r"the model's actuator ranges .* are not ±torque_limit_nm 40\.0"),
    ({"stance_height_m": 0.6}, r"stance_height_m 0\.6 is not the home keyframe's torso height 0\.7 less the foot radius 0\.025"),
    ({"leg_layout": "roll_pitch_pitch"}, r"roll_pitch_pitch legs need the thigh joint beside the abduction axis"),
])
def test_a_bad_spec_file_is_refused_with_its_path_and_the_reason(tmp_path, edit, message):
    path = _custom_robot(tmp_path, **edit)
    with pytest.raises(ValueError, match=rf"^{path}: .*{message}"):
        get_robot(str(path))


def test_a_spec_file_with_legs_that_skip_a_joint_is_refused(tmp_path):
    path = _custom_robot(tmp_path)
    text = path.read_text().replace("- fl_ankle", "- fr_ankle", 1)
    path.write_text(text)
    with pytest.raises(ValueError, match="joint names repeat"):
        get_robot(str(path))


def test_unreadable_spec_files_are_refused(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    with pytest.raises(ValueError, match=rf"^{broken}: unreadable robot spec"):
        get_robot(str(broken))
    listed = tmp_path / "list.yaml"
    listed.write_text("- a\n- b\n")
    with pytest.raises(ValueError, match=rf"^{listed}: a robot spec is a YAML mapping$"):
        get_robot(str(listed))


def test_planar_leg_kinematics_round_trip():
    kin = BIONIC_DOG.kinematics
    rng = np.random.default_rng(0)
    for _ in range(200):
        x, z = rng.uniform(-0.25, 0.25), rng.uniform(-0.65, -0.35)
        q = kin.ik_planar(x, z)
        assert np.allclose(kin.fk_planar(*q), (x, z), atol=1e-9)
        assert abs(sum(q)) < 1e-12, "the foot segment stays vertical"
        for leg in range(4):
            assert kin.ik(leg, x, 0.7, z) == q, "a pitch-only leg ignores y"
            assert np.allclose(kin.fk(leg, *q), (x, 0.0, z), atol=1e-9)


def test_abduction_leg_kinematics_round_trip():
    # A Unitree-like leg: the thigh joint 8 cm to the side of the abduction axis, thigh and calf 0.213 m.
    links = np.zeros((4, 3, 3))
    for leg, side in enumerate((1, -1, 1, -1)):
        links[leg] = [[0.0, side * 0.08, 0.0], [0.0, 0.0, -0.213], [0.0, 0.0, -0.213]]
    kin = LegKinematics("roll_pitch_pitch", links)
    assert kin.reach_m == pytest.approx(0.426)
    rng = np.random.default_rng(1)
    for _ in range(300):
        leg = int(rng.integers(4))
        target = (rng.uniform(-0.15, 0.15), rng.uniform(-0.08, 0.08), rng.uniform(-0.35, -0.18))
        q = kin.ik(leg, *target)
        assert np.allclose(kin.fk(leg, *q), target, atol=1e-9), (leg, target, q)
        assert q[2] < 0, "the knee bends backwards"
    # Zero angles put the foot straight under the thigh joint, one leg length down.
    assert np.allclose(kin.fk(0, 0.0, 0.0, 0.0), (0.0, 0.0, -0.426))
    roll, _, _ = kin.ik(0, 0.0, 0.05, -0.3)
    assert roll > 0 and math.isfinite(roll), "moving the left foot further left rolls the leg outwards"


def test_a_run_checkpointed_before_the_packages_were_split_resumes_exactly(tmp_path):
    """tests/data/legacy_run: 2 of 3 episodes of a small tuned run, written by the code of three packages (dqn_decision
    held the trainer); resumed here it gives what that code's own resume gave (tests/data/legacy_run_resumed)."""
    import subprocess
    import sys
    from pathlib import Path

    from safetensors.numpy import load_file

    data = Path(__file__).parent / "data"
    run = tmp_path / "run"
    shutil.copytree(data / "legacy_run", run)
    flags = ["--preset", "tuned", "--checkpoint-every", "1", "--episode-s", "0.5", "--no-progress", "--no-tensorboard",
             "--buffer-size", "64", "--hidden-sizes", "16", "--learning-starts", "12", "--batch-size", "8",
             "--episodes", "3", "--seed", "0"]
    subprocess.run([sys.executable, "-m", "dog_learning.train", *flags, "--out", str(run), "--resume"], check=True,
                   capture_output=True, timeout=120)
    want = data / "legacy_run_resumed"
    assert (run / "metrics.csv").read_text() == (want / "metrics.csv").read_text()
    for ours, theirs in ((run / "checkpoints" / "ckpt_000003.safetensors", want / "ckpt_000003.safetensors"),
                         (run / "policy.safetensors", want / "policy.safetensors")):
        a, b = load_file(str(ours)), load_file(str(theirs))
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in b), ours.name


def test_the_papers_dog_defaults_are_its_specs():
    """The config dataclasses' defaults are the default robot's spec; EnvConfig.for_robot builds another robot's."""
    from dog_learning.env import EnvConfig
    from joint_executor.node_config import ExecutorNodeConfig, gain_ranges
    from sim_bridge.node_config import EpisodeConfig

    assert EnvConfig.for_robot() == EnvConfig() == EnvConfig.for_robot("bionic_dog")
    config, episode = EnvConfig(), EpisodeConfig()
    assert (config.fall_height_m, episode.fall_height_m, config.fall_angle_rad) == (0.40, 0.40, 0.7)
    assert (config.reward.stride_min_m, config.reward.stride_max_m) == BIONIC_DOG.stride_band_m == (0.08, 0.15)
    assert (config.pd.kp_nm_per_rad, config.pd.kd_nms_per_rad, config.pd.torque_limit_nm) == (300.0, 8.0, 80.0)
    assert config.trot.stance_height_m == 0.70 - 0.025 and config.decision_period_s == ExecutorNodeConfig().decision_period_s
    assert gain_ranges() == {"kp_nm_per_rad": (200.0, 600.0), "kd_nms_per_rad": (2.0, 12.0), "torque_limit_nm": (40.0, 80.0)}


def test_another_robot_gets_its_own_defaults(tmp_path):
    from dog_learning.env import BionicDogEnv, EnvConfig

    path = _custom_robot(tmp_path, fall_height_m=0.35, stride_band_m=[0.05, 0.1], pd_kp_nm_per_rad=250.0,
                         payload_kg=[0.0, 1.0])
    config = EnvConfig.for_robot(str(path), episode_s=2.0)
    assert (config.fall_height_m, config.reward.stride_min_m, config.pd.kp_nm_per_rad) == (0.35, 0.05, 250.0)
    assert config.randomization.payload_kg == (0.0, 1.0) and config.episode_s == 2.0
    assert BionicDogEnv(config).pd.kp[0] == 250.0


def test_a_users_robot_through_the_command_line(tmp_path):
    """dog-urdf, dog-train, dog-eval and dog-export with --robot SPEC.yaml; a policy for another robot is refused."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    spec = _custom_robot(tmp_path)
    bin_dir = Path(sys.executable).parent

    def run(*args):
        return subprocess.run([str(bin_dir / args[0]), *args[1:]], capture_output=True, text=True, timeout=300, cwd=tmp_path)

    urdf = run("dog-urdf", "--robot", str(spec), "-o", str(tmp_path / "my.urdf"))
    assert urdf.returncode == 0, urdf.stderr
    assert 'link name="fl_toe"' in (tmp_path / "my.urdf").read_text()
    train = run("dog-train", "--robot", str(spec), "--preset", "tuned", "--episodes", "1", "--seed", "0", "--out",
                str(tmp_path / "run"), "--episode-s", "0.5", "--no-progress", "--no-tensorboard")
    assert train.returncode == 0, train.stderr[-2000:]
    policy = tmp_path / "run" / "policy.safetensors"
    assert json.loads(policy.with_suffix(".json").read_text())["contract"]["robot"] == "my_dog"
    ok = run("dog-eval", "--robot", str(spec), "--policy", str(policy), "--episodes", "1", "--episode-s", "0.5", "--json")
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert json.loads(ok.stdout[ok.stdout.index("{"):])["config"]["robot"] == str(spec)
    unnamed = run("dog-eval", "--policy", str(policy), "--episodes", "1", "--episode-s", "0.5")
    assert unnamed.returncode == 2 and "drives robot 'my_dog', which is not a bundled robot: name its spec file" in unnamed.stderr
    assert "Traceback" not in unnamed.stderr
    for command in (["dog-eval", "--episodes", "1", "--episode-s", "0.5"], ["dog-export", "--out", str(tmp_path / "p.onnx")]):
        refused = run(*command, "--robot", str(spec), "--policy", "shipped")
        assert refused.returncode == 2 and "the policy drives robot 'bionic_dog', not 'my_dog'" in refused.stderr, refused.stderr
        assert "Traceback" not in refused.stderr
    exported = run("dog-export", "--robot", str(spec), "--policy", str(policy), "--out", str(tmp_path / "mine.onnx"))
    assert exported.returncode == 0, exported.stderr
