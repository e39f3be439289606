"""ONNX policies by value: a hand-built linear network run by onnxruntime, the contract document written beside it,
its action table, and each file that is refused."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from dqn_decision.actions import PaperPoseActions, SteeringConfig
from dqn_decision.contract import CheckpointError, PolicyContractError, policy_contract
from dqn_decision.controller import ControllerConfig
from dqn_decision.observation import observation_layout
from dqn_decision.onnx_policy import (FORMAT, INPUT_NAME, OUTPUT_NAME, VERSION, OnnxPolicy, action_table,
                                      contract_document, contract_path)
from dqn_decision.policy import load_policy

CONTRACT = policy_contract(ControllerConfig())
WEIGHTS = (np.arange(24 * 12, dtype=np.float32).reshape(24, 12) % 7 - 3) / 4
BIAS = np.linspace(-1, 1, 12, dtype=np.float32)


def linear_model(n_in=24, n_out=12, input_name=INPUT_NAME, output_name=OUTPUT_NAME, negated_first=False) -> bytes:
    """q = x·W + b as an ONNX model with a batch dimension (after an output "negated" = −q when `negated_first`)."""
    from onnx import TensorProto, helper, numpy_helper

    nodes = [helper.make_node("MatMul", [input_name, "W"], ["xw"]), helper.make_node("Add", ["xw", "b"], [output_name])]
    outputs = [helper.make_tensor_value_info(output_name, TensorProto.FLOAT, ["batch", n_out])]
    if negated_first:
        nodes.append(helper.make_node("Neg", [output_name], ["negated"]))
        outputs.insert(0, helper.make_tensor_value_info("negated", TensorProto.FLOAT, ["batch", n_out]))
    graph = helper.make_graph(
        nodes, "linear", [helper.make_tensor_value_info(input_name, TensorProto.FLOAT, ["batch", n_in])], outputs,
        [numpy_helper.from_array(WEIGHTS[:n_in, :n_out].copy(), "W"),
         numpy_helper.from_array(BIAS[:n_out].copy(), "b")])
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8).SerializeToString()


def write(tmp_path, blob=None, contract=CONTRACT, name="p.onnx", **changes):
    blob = linear_model() if blob is None else blob
    path = tmp_path / name
    path.write_bytes(blob)
    doc = {**contract_document(contract, blob, name, "hand-made"), **changes}
    contract_path(path).write_text(json.dumps(doc))
    return path, doc


def test_the_policy_runs_the_network_on_one_observation_or_a_batch(tmp_path):
    path, doc = write(tmp_path)
    policy = load_policy(path, CONTRACT)
    assert isinstance(policy, OnnxPolicy) and policy.name == "DQN (ONNX)" and policy.meta == doc
    assert policy.contract == CONTRACT
    obs = np.linspace(-1, 1, 24)
    np.testing.assert_allclose(policy.q_values(obs), obs.astype(np.float32) @ WEIGHTS + BIAS, rtol=1e-5, atol=1e-6)
    assert policy(obs) == int(np.argmax(obs.astype(np.float32) @ WEIGHTS + BIAS))
    batch = np.random.default_rng(0).normal(size=(2, 3, 24))
    q = policy.q_values(batch)
    assert q.shape == (2, 3, 12)
    np.testing.assert_allclose(q, batch.astype(np.float32) @ WEIGHTS + BIAS, rtol=1e-5, atol=1e-5)
    policy.reset()
    two, _ = write(tmp_path, linear_model(negated_first=True), name="two.onnx")
    np.testing.assert_allclose(load_policy(two).q_values(obs), obs.astype(np.float32) @ WEIGHTS + BIAS, rtol=1e-5,
                               atol=1e-6), "the output named q_values, whatever comes before it"
    with pytest.raises(ValueError, match=r"^observation of size 23, the policy needs 24$"):
        policy.q_values(np.zeros(23))


def test_the_contract_document_describes_the_files(tmp_path):
    blob = linear_model()
    doc = contract_document(CONTRACT, blob, "p.onnx", "from here")
    assert (doc["format"], doc["version"], doc["onnx_file"], doc["source"]) == (FORMAT, VERSION, "p.onnx", "from here")
    assert (FORMAT, VERSION, INPUT_NAME, OUTPUT_NAME) == ("bionic-dog-dqn-onnx", 1, "observation", "q_values")
    assert doc["onnx_sha256"] == hashlib.sha256(blob).hexdigest()
    assert doc["input"] == {"name": "observation", "dtype": "float32", "shape": ["batch", 24]}
    assert doc["output"] == {"name": "q_values", "dtype": "float32", "shape": ["batch", 12],
                             "meaning": "Q-value of each action; the greedy action is the argmax"}
    assert doc["observation_layout"] == observation_layout("paper") and doc["contract"] == CONTRACT.to_json()
    assert doc["action_table"] == action_table(CONTRACT)
    assert contract_path(tmp_path / "p.onnx") == tmp_path / "p.contract.json"


def test_the_action_table_decodes_each_action_set():
    rates = [(row["index"], row["phase_rate"], row["stride_m"]) for row in action_table(CONTRACT)]
    assert len(rates) == 12 and rates[0] == (0, 0.75, 0.0) and rates[5] == (5, 1.0, 0.1)
    assert rates[11] == (11, 1.25, 0.3)
    paper = policy_contract(ControllerConfig(action_set="paper"))
    poses = PaperPoseActions(ControllerConfig().trot, ControllerConfig().actions, 0.05).poses
    table = action_table(paper)
    assert [row["pose_phase"] for row in table] == [i / 12 for i in range(12)]
    assert [row["index"] for row in table] == list(range(12))
    np.testing.assert_array_equal([row["joint_targets_rad"] for row in table], poses)
    command = ControllerConfig(task="command", action_set="steering", observation="command",
                               steering=SteeringConfig(turn_gait="bound", bound_turn_correction_m=0.04))
    steering = action_table(policy_contract(command))
    assert len(steering) == 9 and steering[0] == {
        "index": 0, "stride_correction": -1, "turn_correction": -1, "stride_correction_m": -0.03,
        "turn_correction_m": -0.015, "bound_turn_correction_m": -0.04}
    assert steering[5] == {"index": 5, "stride_correction": 0, "turn_correction": 1, "stride_correction_m": 0.0,
                           "turn_correction_m": 0.015, "bound_turn_correction_m": 0.04}


def test_files_that_are_not_an_onnx_policy_of_the_contract_are_refused(tmp_path):
    path, doc = write(tmp_path)
    for change, message in (({"format": "other"}, "not a bionic-dog-dqn-onnx v1 contract"),
                            ({"version": 2}, "not a bionic-dog-dqn-onnx v1 contract")):
        write(tmp_path, **change)
        with pytest.raises(CheckpointError, match=rf"p\.contract\.json: {message}$"):
            OnnxPolicy(path)
    contract_path(path).write_text("[1, 2]")
    with pytest.raises(CheckpointError, match=r"p\.contract\.json: not a bionic-dog-dqn-onnx v1 contract$"):
        OnnxPolicy(path)
    contract_path(path).write_text("{")
    with pytest.raises(CheckpointError, match=r"p\.contract\.json: unreadable contract \("):
        OnnxPolicy(path)
    contract_path(path).write_bytes(b"\xff\xfe")
    with pytest.raises(CheckpointError, match=r"p\.contract\.json: unreadable contract \("):
        OnnxPolicy(path)
    write(tmp_path)
    with pytest.raises(PolicyContractError, match=r"p\.onnx: policy contract mismatch: decision_period_s"):
        OnnxPolicy(path, policy_contract(ControllerConfig(decision_period_s=0.1)))
    for blob, message in ((linear_model(input_name="x"), "the model must take 'observation' and give 'q_values'"),
                          (linear_model(output_name="q"), "the model must take 'observation' and give 'q_values'"),
                          (linear_model(n_out=11), r"network \['batch', 24\]→\['batch', 11\] does not fit the "
                                                   r"contract 24→12"),
                          (linear_model(n_in=23), r"network \['batch', 23\]→\['batch', 12\] does not fit the "
                                                  r"contract 24→12")):
        write(tmp_path, blob)
        with pytest.raises(CheckpointError, match=rf"p\.onnx: {message}$"):
            OnnxPolicy(path)
    write(tmp_path, b"not a model")
    with pytest.raises(CheckpointError, match=r"p\.onnx: not a loadable ONNX model \("):
        OnnxPolicy(path)
    write(tmp_path, onnx_sha256="0" * 64)
    with pytest.raises(CheckpointError, match=r"p\.onnx: contents do not match the contract's SHA-256 \(truncated or "
                                              r"another file\)$"):
        OnnxPolicy(path)
    with pytest.raises(CheckpointError, match=r"none\.onnx: no such ONNX policy file$"):
        OnnxPolicy(tmp_path / "none.onnx")
    (tmp_path / "lonely.onnx").write_bytes(linear_model())
    with pytest.raises(CheckpointError, match=r"lonely\.contract\.json: the ONNX policy's contract is missing$"):
        OnnxPolicy(tmp_path / "lonely.onnx")
