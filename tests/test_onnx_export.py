"""dog-export: the ONNX network computes the numpy policy's Q-values; the contract beside it describes the control
loop; bad files are refused; the decision node acts with an ONNX policy exactly as with the tensors file."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from dog_learning import checkpoint as ckpt
from dog_learning.agent import PRESETS, DQNAgent
from dog_learning.env import EnvConfig
from dog_learning.export import ExportConfig, export
from dqn_decision.onnx_policy import OnnxPolicy, contract_path, observation_layout
from dqn_decision.observation import build_observation, observation_size

torch.set_num_threads(1)


def strict_loads(text):
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The shipped policy and a dueling network on the paper's observation, each exported once."""
    out = tmp_path_factory.mktemp("export")
    agent = DQNAgent(24, 12, dataclasses.replace(PRESETS["tuned"], dueling=True, hidden_sizes=(32, 16)), seed=3)
    dueling = ckpt.save_policy(agent, out / "dueling.safetensors",
                               ckpt.policy_contract(EnvConfig(observation="paper", action_set="paper"), "tuned"))
    return {"shipped": (ckpt.default_policy_path(), export(ExportConfig(out=str(out / "shipped.onnx")))[0]),
            "dueling": (dueling, export(ExportConfig(policy=str(dueling), out=str(out / "dueling.onnx")))[0])}


def _observations(size, n=1000, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.normal(size=(n, size)) * rng.choice([0.1, 1.0, 5.0], size=(n, 1))).astype(np.float32)


@pytest.mark.parametrize("which", ["shipped", "dueling"])
def test_onnxruntime_matches_the_numpy_forward_pass_on_1000_observations(exported, which):
    source, onnx_path = exported[which]
    numpy_policy, onnx_policy = ckpt.load_policy(source), ckpt.load_policy(onnx_path)
    assert isinstance(onnx_policy, OnnxPolicy) and onnx_policy.contract == numpy_policy.contract
    obs = _observations(numpy_policy.contract.observation_size)
    expected, got = numpy_policy.q_values(obs), onnx_policy.q_values(obs)
    assert got.shape == (1000, 12) and got.dtype == np.float32
    # Both are float32 sums taken in different orders: up to 2e-5 apart on inputs scaled by 5 (q-values up to ~7).
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-4)
    assert np.ptp(expected, axis=1).min() > 0, "the network must not be constant"
    one_by_one = [onnx_policy(o) for o in obs[:50]]
    assert one_by_one == [numpy_policy(o) for o in obs[:50]]


def test_the_contract_describes_the_control_loop(exported):
    source, onnx_path = exported["shipped"]
    doc = strict_loads(contract_path(onnx_path).read_text())
    contract = ckpt.load_policy(source).contract
    assert ckpt.PolicyContract.from_json(doc["contract"]) == contract
    assert doc["input"]["shape"] == ["batch", 56] and doc["output"]["shape"] == ["batch", 12]
    assert doc["contract"]["joint_names"][:3] == ["fl_hip", "fl_knee", "fl_ankle"]
    assert doc["contract"]["decision_period_s"] == 0.05 and doc["contract"]["pd_kp_nm_per_rad"] == [300.0] * 12
    assert [(a["phase_rate"], a["stride_m"]) for a in doc["action_table"]][5:7] == [(1.0, 0.1), (1.0, 0.2)]
    # Each block of the layout holds what observation.build_observation puts there.
    q = np.array([0.25, 0.0, 0.0, 0.0], dtype=np.float64)
    q /= np.linalg.norm(q)
    w, x = np.cos(0.1), np.sin(0.1)  # a roll of 0.2 rad
    obs = build_observation("extended", np.full(12, 1.0), np.full(12, 2.0), (w, x, 0.0, 0.0), (3.0, 4.0, 5.0),
                            np.full(12, 6.0), np.full(12, 70.0), phase=0.25, stride_m=0.2)
    blocks = {b["name"]: obs[b["start"]:b["start"] + b["size"]] for b in doc["observation_layout"]}
    assert sum(b["size"] for b in doc["observation_layout"]) == observation_size("extended") == len(obs)
    np.testing.assert_allclose(blocks["joint_targets_now"], 1.0)
    np.testing.assert_allclose(blocks["joint_targets_previous"], 2.0)
    np.testing.assert_allclose(blocks["imu_roll_pitch"], [0.2, 0.0], atol=1e-6)
    np.testing.assert_allclose(blocks["imu_angular_velocity"], [3.0, 4.0, 5.0])
    np.testing.assert_allclose(blocks["joint_positions"], 6.0)
    np.testing.assert_allclose(blocks["joint_velocities_x0.1"], 7.0, rtol=1e-6)
    np.testing.assert_allclose(blocks["phase_sin_cos_stride"], [1.0, 0.0, 0.2], atol=1e-6)
    assert sum(b["size"] for b in observation_layout("paper")) == observation_size("paper")
    paper = strict_loads(contract_path(exported["dueling"][1]).read_text())
    assert len(paper["action_table"]) == 12 and len(paper["action_table"][3]["joint_targets_rad"]) == 12


def test_bad_onnx_files_are_refused(exported, tmp_path):
    _, onnx_path = exported["shipped"]
    blob = onnx_path.read_bytes()
    side = contract_path(onnx_path).read_text()
    (tmp_path / "cut.onnx").write_bytes(blob[: len(blob) // 2])
    contract_path(tmp_path / "cut.onnx").write_text(side)
    with pytest.raises(ckpt.CheckpointError, match="SHA-256"):
        ckpt.load_policy(tmp_path / "cut.onnx")
    (tmp_path / "lonely.onnx").write_bytes(blob)
    with pytest.raises(ckpt.CheckpointError, match="contract is missing"):
        ckpt.load_policy(tmp_path / "lonely.onnx")
    with pytest.raises(ckpt.CheckpointError, match="no such ONNX"):
        ckpt.load_policy(tmp_path / "none.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    doc = json.loads(side)
    doc["onnx_sha256"] = __import__("hashlib").sha256(b"not a model").hexdigest()
    contract_path(tmp_path / "junk.onnx").write_text(json.dumps(doc))
    with pytest.raises(ckpt.CheckpointError, match="not a loadable ONNX model"):
        ckpt.load_policy(tmp_path / "junk.onnx")
    expected = ckpt.policy_contract(EnvConfig(observation="paper"))
    with pytest.raises(ckpt.PolicyContractError, match="observation"):
        ckpt.load_policy(onnx_path, expected)


def test_dog_export_refuses_bad_arguments_clearly(tmp_path, capsys):
    from dog_learning.export import main

    assert main(["--policy", str(tmp_path / "no.safetensors"), "--out", str(tmp_path / "p.onnx")]) == 2
    err = capsys.readouterr().err
    assert "dog-export:" in err and "no such checkpoint" in err
    assert main(["--out", str(tmp_path / "p.bin")]) == 2
    assert "must end in .onnx" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.starts_nodes
def test_decision_node_acts_with_an_onnx_policy_as_with_the_tensors_file(exported):
    from dog_learning.env import BionicDogEnv
    from test_ros_harness import InProcessDog

    _, onnx_path = exported["shipped"]
    with InProcessDog(sim={"auto_reset": False, "episode_s": 1.0, "seed": 5}, decision={"policy": str(onnx_path)}) as dog:
        assert isinstance(dog.decision.policy, OnnxPolicy)
        assert dog.spin_until(lambda: dog.sim.finished and len(dog.probe.reward_terms) == 20, 60.0)
        ros_terms = np.array([v for _, v, _ in dog.probe.reward_terms])
    policy = ckpt.load_policy()  # the same network from the safetensors file, in numpy
    env = BionicDogEnv(config=ckpt.env_config_for(policy.contract, episode_s=1.0))
    obs, _ = env.reset(seed=5)
    rows, done = [], False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        done = terminated or truncated
        rows.append([info["r_forward"], info["r_roll"], info["r_pitch"], info["r_step"], reward])
    np.testing.assert_allclose(ros_terms[:, :5], np.array(rows), rtol=0, atol=1e-9)


def test_dog_export_help(capsys):
    from dog_learning import export

    with pytest.raises(SystemExit):
        export.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert text.startswith("usage: dog-export [-h] ") and " ".join(export.__doc__.split()) + " options:" in text


def test_dog_export_says_what_it_wrote(tmp_path, capsys):
    from dog_learning import export

    out = tmp_path / "p.onnx"
    assert export.main(["--policy", "shipped", "--out", str(out)]) == 0
    assert capsys.readouterr().out == f"dog-export: wrote {out} and {tmp_path / 'p.contract.json'}\n"
