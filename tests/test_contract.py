"""The policy contract by value: what a controller's contract holds, how a sidecar's JSON becomes one, and how a
contract is compared with the one a run expects."""

from __future__ import annotations

import dataclasses

import pytest

from dog_common.robots import BIONIC_DOG
from dqn_decision.actions import LEGACY_STEERING, ActionSetConfig, SteeringConfig
from dqn_decision.contract import (CheckpointError, PolicyContract, PolicyContractError, check_contract, check_robot,
                                   controller_config_for, policy_contract)
from dqn_decision.controller import ControllerConfig
from dqn_decision.gait import TrotConfig

COMMAND = ControllerConfig(task="command", action_set="steering", observation="command")


def test_the_contract_of_the_default_controller():
    c = policy_contract(ControllerConfig(), "tuned")
    assert (c.observation, c.observation_size, c.action_set, c.n_actions) == ("paper", 24, "phase_stride", 12)
    assert c.joint_names == BIONIC_DOG.joint_names and c.decision_period_s == 0.05
    assert (c.pd_kp_nm_per_rad, c.pd_kd_nms_per_rad, c.pd_torque_limit_nm) == ((300.0,) * 12, (8.0,) * 12, (80.0,) * 12)
    assert all(type(v) is float for v in c.pd_kp_nm_per_rad + c.pd_kd_nms_per_rad + c.pd_torque_limit_nm)
    assert c.actions == dataclasses.asdict(ActionSetConfig()) | {"phase_rates": [0.75, 1.0, 1.25],
                                                                "stride_levels_m": [0.0, 0.1, 0.2, 0.3]}
    assert c.trot == dataclasses.asdict(TrotConfig())
    assert (c.preset, c.task, c.steering, c.robot) == ("tuned", "forward", None, "bionic_dog")
    assert policy_contract(ControllerConfig()).preset is None


def test_the_contract_of_the_command_controller_holds_its_steering():
    c = policy_contract(dataclasses.replace(COMMAND, decision_period_s=0.04))
    assert (c.task, c.n_actions, c.observation_size, c.decision_period_s) == ("command", 9, 61, 0.04)
    assert c.steering == dataclasses.asdict(SteeringConfig())
    rebuilt = controller_config_for(c)
    assert dataclasses.replace(rebuilt, pd=COMMAND.pd) == dataclasses.replace(COMMAND, decision_period_s=0.04)
    assert policy_contract(rebuilt) == c
    own = SteeringConfig(stride_correction_m=0.02)
    assert controller_config_for(c, steering=own).steering == own, "an override wins over the contract's"


def test_a_forward_contract_rebuilds_its_controller():
    config = ControllerConfig(observation="extended", decision_period_s=0.1,
                              actions=ActionSetConfig(max_stride_change_m=0.07), trot=TrotConfig(stride_m=0.1))
    rebuilt = controller_config_for(policy_contract(config))
    assert dataclasses.replace(rebuilt, pd=config.pd) == config and isinstance(rebuilt.actions.phase_rates, tuple)
    for gain, value in (("kp_nm_per_rad", 300.0), ("kd_nms_per_rad", 8.0), ("torque_limit_nm", 80.0)):
        assert rebuilt.pd.vector(gain).tolist() == [value] * 12, gain


def test_from_json_reads_a_sidecar_and_fills_what_older_ones_lack():
    current = policy_contract(COMMAND, "tuned").to_json()
    assert PolicyContract.from_json(current) == policy_contract(COMMAND, "tuned")
    old = {k: v for k, v in current.items() if k not in ("preset", "task", "steering", "robot")}
    old["trot"] = {k: v for k, v in old["trot"].items() if k != "gait"}
    added = ("roll_gain_m_per_rad", "max_leg_extension_m")
    old["actions"] = {k: v for k, v in old["actions"].items() if k not in added}
    old["unknown_field"] = 1
    contract = PolicyContract.from_json(old)
    assert (contract.preset, contract.task, contract.steering, contract.robot) == (None, "forward", None, "bionic_dog")
    assert contract.trot["gait"] == "trot" and contract.actions["roll_gain_m_per_rad"] == 0.0
    assert contract.actions["max_leg_extension_m"] == 0.03 and contract.joint_names == BIONIC_DOG.joint_names
    legacy = {k: v for k, v in current["steering"].items() if k not in LEGACY_STEERING}
    filled = PolicyContract.from_json({**current, "steering": legacy}).steering
    assert {k: filled[k] for k in LEGACY_STEERING} == LEGACY_STEERING, "a steering written before its reflexes"
    assert filled["stride_correction_m"] == current["steering"]["stride_correction_m"]
    with pytest.raises(CheckpointError, match=r"^contract lacks \['joint_names', 'observation_size'\]$"):
        PolicyContract.from_json({k: v for k, v in current.items() if k not in ("joint_names", "observation_size")})
    with pytest.raises(CheckpointError, match=r"^contract must be a JSON object, got list$"):
        PolicyContract.from_json([])
    with pytest.raises(CheckpointError, match=r"^contract trot must be a JSON object, got float$"):
        PolicyContract.from_json({**current, "trot": 2.0})
    with pytest.raises(CheckpointError, match=r"^contract actions has unknown keys 'a', 'b' \(not a field of "
                                              r"ActionSetConfig\)$"):
        PolicyContract.from_json({**current, "actions": {**current["actions"], "b": 1, "a": 2}})
    with pytest.raises(CheckpointError, match=r"^contract trot: TrotConfig\.stride_m=0\.9 is out of range$"):
        PolicyContract.from_json({**current, "trot": {**current["trot"], "stride_m": 0.9}})


def test_mismatches_name_each_field_that_differs():
    mine = policy_contract(COMMAND, "tuned")
    assert mine.mismatches(mine) == [] and mine.mismatches(policy_contract(COMMAND)) == [], "expected preset None: any"
    other = dataclasses.replace(mine, decision_period_s=0.05 * (1 + 1e-10), robot="my_dog", preset="fast",
                                steering={**mine.steering, "stride_correction_m": 0.04})
    assert mine.mismatches(other) == [
        "preset: checkpoint has 'tuned', expected 'fast'",
        "steering: checkpoint has " + repr(mine.to_json()["steering"]) + ", expected "
        + repr(other.to_json()["steering"]),
        "robot: checkpoint has 'bionic_dog', expected 'my_dog'"], "a period within 1e-9 of it is the same"
    unset = dataclasses.replace(other, preset=None, decision_period_s=0.0500001)
    assert [m.split(":")[0] for m in mine.mismatches(unset)] == ["decision_period_s", "steering", "robot"]
    forward = policy_contract(ControllerConfig())
    assert [m.split(":")[0] for m in forward.mismatches(dataclasses.replace(forward, pd_kp_nm_per_rad=(300.0,) * 11))] \
        == ["pd_kp_nm_per_rad"]
    assert forward.mismatches(dataclasses.replace(forward, pd_kd_nms_per_rad=(8.0 + 1e-13,) * 12)) == [], \
        "a gain within 1e-12 of it is the same"
    assert [m.split(":")[0] for m in forward.mismatches(dataclasses.replace(forward, n_actions=12.0))] == [], \
        "12 and 12.0 are the same number"
    trot = dict(forward.trot, gait="walk")
    assert [m.split(":")[0] for m in forward.mismatches(dataclasses.replace(forward, trot=trot))] == ["trot"]
    assert [m.split(":")[0] for m in forward.mismatches(dataclasses.replace(forward, task="command"))] == ["task"]
    extra = dataclasses.replace(forward, actions={**forward.actions})
    object.__setattr__(extra, "actions", {**forward.actions, "extra": 1.0})
    assert [m.split(":")[0] for m in forward.mismatches(extra)] == ["actions"], "a key more is a difference"
    assert [m.split(":")[0] for m in forward.mismatches(dataclasses.replace(forward, observation_size=24.5))] == \
        ["observation_size"]


def test_check_contract_names_the_file_and_what_differs():
    mine = policy_contract(ControllerConfig(), "tuned")
    meta = {"contract": mine.to_json()}
    assert check_contract(meta, None, "p.safetensors") == mine
    assert check_contract(meta, policy_contract(ControllerConfig()), "p.safetensors") == mine
    with pytest.raises(PolicyContractError, match=r"^p\.safetensors: policy contract mismatch: decision_period_s: "
                                                  r"checkpoint has 0\.05, expected 0\.1; preset: "):
        check_contract(meta, policy_contract(ControllerConfig(decision_period_s=0.1), "fast"), "p.safetensors")
    with pytest.raises(PolicyContractError,
                       match=r"^p\.safetensors: the policy drives robot 'bionic_dog', not 'my_dog'$"):
        check_contract(meta, dataclasses.replace(mine, robot="my_dog"), "p.safetensors")
    with pytest.raises(CheckpointError, match=r"^p\.safetensors: contract must be a JSON object, got list$"):
        check_contract({"contract": [1]}, None, "p.safetensors")
    with pytest.raises(CheckpointError, match=r"^p\.safetensors: contract lacks \["):
        check_contract({}, None, "p.safetensors")
    for key in ("actions", "trot"):
        with pytest.raises(CheckpointError, match=rf"^p\.safetensors: contract {key} must be a JSON object, got null$"):
            check_contract({"contract": {**mine.to_json(), key: None}}, None, "p.safetensors")


def test_check_robot_takes_the_contracts_robot_or_refuses_another():
    mine = policy_contract(ControllerConfig())
    assert check_robot(mine) == "bionic_dog" and check_robot(mine, "bionic_dog", "here") == "bionic_dog"
    theirs = dataclasses.replace(mine, robot="my_dog")
    with pytest.raises(PolicyContractError, match=r"^p: the policy drives robot 'my_dog', which is not a bundled "
                                                  r"robot: name its spec file \(robot / --robot\)$"):
        check_robot(theirs, "", "p")
    with pytest.raises(PolicyContractError, match=r"^the policy drives robot 'my_dog', which is not a bundled robot"):
        check_robot(theirs)
    with pytest.raises(PolicyContractError, match=r"^p: the policy drives robot 'my_dog', not 'bionic_dog'$"):
        check_robot(theirs, "bionic_dog", "p")
    with pytest.raises(PolicyContractError, match=r"^the policy drives robot 'my_dog', not 'bionic_dog'$"):
        check_robot(theirs, "bionic_dog")
    with pytest.raises(PolicyContractError, match=r"^p: unknown robot 'cat'"):
        check_robot(mine, "cat", "p")
    with pytest.raises(PolicyContractError, match=r"^unknown robot 'cat'"):
        check_robot(mine, "cat")


def test_contract_sections_of_the_wrong_kind_are_named():
    current = policy_contract(COMMAND).to_json()
    for key, value, kind in (("actions", [1, 2], "tuple"), ("steering", 3, "int"), ("steering", "far", "str")):
        with pytest.raises(CheckpointError, match=rf"^contract {key} must be a JSON object, got {kind}$"):
            PolicyContract.from_json({**current, key: value})
    with pytest.raises(CheckpointError, match=r"^contract trot has unknown key 'bogus' \(not a field of TrotConfig\)$"):
        PolicyContract.from_json({**current, "trot": {**current["trot"], "bogus": 1}})
    with pytest.raises(CheckpointError, match=r"^contract steering: SteeringConfig\.stride_correction_m must be finite "
                                              r"and > 0, got 0\.0$"):
        PolicyContract.from_json({**current, "steering": {**current["steering"], "stride_correction_m": 0.0}})


@pytest.fixture(scope="module")
def users_robots(tmp_path_factory):
    """Spec files of two users' robots: my_dog (0.34 m shanks) and short_dog (legs too short for the trot's stance)."""
    from test_robots import _custom_robot

    long_path = _custom_robot(tmp_path_factory.mktemp("long"), lambda xml: xml.replace(
        '_foot" pos="0 0 -0.30"', '_foot" pos="0 0 -0.34"'))
    short = _custom_robot(tmp_path_factory.mktemp("short"), lambda xml: xml.replace(
        '_foot" pos="0 0 -0.30"', '_foot" pos="0 0 -0.20"').replace('_shank" pos="0 0 -0.30"',
                                                                    '_shank" pos="0 0 -0.20"'),
        name="short_dog")
    return str(long_path), str(short)


def test_a_users_robot_is_named_in_its_contract_and_its_legs_checked(users_robots):
    from dqn_decision.onnx_policy import action_table, contract_document

    long_path, short_path = users_robots
    contract = policy_contract(ControllerConfig(robot=long_path, action_set="paper"))
    assert contract.robot == "my_dog" and contract.n_actions == 12
    with pytest.raises(ValueError, match=r"^TrotConfig\.stance_height_m=.* is out of range for short_dog "
                                         r"\(legs reach 0\.52 m\)$"):
        policy_contract(ControllerConfig(robot=short_path))
    table = action_table(contract, long_path)
    bundled = action_table(dataclasses.replace(contract, robot="bionic_dog"))
    assert [row["pose_phase"] for row in table] == [row["pose_phase"] for row in bundled]
    assert table[3]["joint_targets_rad"] != bundled[3]["joint_targets_rad"], "the poses of the user's legs"
    doc = contract_document(contract, b"", "p.onnx", "here", long_path)
    assert doc["action_table"] == table and doc["contract"]["robot"] == "my_dog"
    with pytest.raises(ValueError, match=r"^unknown robot 'my_dog'"):
        contract_document(contract, b"", "p.onnx", "here")
