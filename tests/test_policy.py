"""Policy files by name and by kind: the shipped names, and an .onnx path run by onnxruntime under the same contract
check as a tensors file."""

from __future__ import annotations

import pytest

from dqn_decision.contract import PolicyContractError, policy_contract
from dqn_decision.controller import ControllerConfig
from dqn_decision.onnx_policy import OnnxPolicy
from dqn_decision.policy import SHIPPED_POLICIES, default_policy_path, load_policy, named_policy_path


def test_the_shipped_policies_by_name():
    data = default_policy_path().parent
    assert default_policy_path() == data / "policy.safetensors" and data.name == "data"
    assert {name: named_policy_path(name) for name in SHIPPED_POLICIES} == {
        "shipped": data / "policy.safetensors", "robust": data / "policy_robust.safetensors",
        "careful": data / "policy_careful.safetensors", "command": data / "policy_command.safetensors"}
    assert all(path.is_file() for path in map(named_policy_path, SHIPPED_POLICIES))
    for other in ("trot", "steering", "policy.safetensors", ""):
        assert named_policy_path(other) is None


def test_an_onnx_path_is_an_onnx_policy_checked_against_the_expected_contract(tmp_path):
    from test_onnx_policy import CONTRACT, write

    path, _ = write(tmp_path)
    policy = load_policy(str(path), CONTRACT)
    assert isinstance(policy, OnnxPolicy) and policy.contract == CONTRACT
    with pytest.raises(PolicyContractError, match=r"p\.onnx: policy contract mismatch: decision_period_s"):
        load_policy(path, policy_contract(ControllerConfig(decision_period_s=0.1)))
