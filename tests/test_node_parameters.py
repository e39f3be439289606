"""The nodes' parameters as docs/parameters.md lists them, and the policy a decision node's settings pick, by value."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from pathlib import Path

import pytest

from dog_common.params import markdown_table
from dqn_decision.actions import SteeringConfig
from dqn_decision.contract import PolicyContractError, controller_config_for, policy_contract
from dqn_decision.controller import ControllerConfig
from dqn_decision.node_config import DecisionNodeConfig, PatrolNodeConfig
from dqn_decision.node_config import parameter_specs as decision_specs
from dqn_decision.node_config import patrol_parameter_specs, resolve_policy
from dqn_decision.policy import load_policy, named_policy_path, sidecar_path
from joint_executor.node_config import parameter_specs as executor_specs
from sim_bridge.node_config import parameter_specs as sim_specs

DOC = Path(__file__).resolve().parents[1] / "docs" / "parameters.md"


@pytest.mark.parametrize("node, specs", [("sim_bridge", sim_specs), ("joint_executor", executor_specs),
                                         ("dqn_decision", decision_specs), ("dog_patrol", patrol_parameter_specs)])
def test_docs_parameter_tables_are_the_nodes_parameters(node, specs):
    assert f"## {node}\n\n{markdown_table(specs())}\n" in DOC.read_text(), (
        f"docs/parameters.md's {node} parameter table differs from the node's")


def changeable(specs) -> set[str]:
    return {s.name for s in specs() if not s.read_only}


def test_the_parameters_changeable_while_a_node_runs():
    sim = changeable(sim_specs)
    assert {"realtime_factor", "status_period_s", "reward.k_forward", "command_reward.k_track_forward"} <= sim
    assert not {"mode", "robot", "terrain", "max_forward_mps"} & sim
    assert all(n.startswith(("reward.", "command_reward.")) for n in sim - {"realtime_factor", "status_period_s"})
    executor = changeable(executor_specs)
    assert executor == {"target_timeout_s", "hold_after_s", "target_tolerance_rad", "max_target_age_steps",
                        "kp_nm_per_rad", "kd_nms_per_rad", "torque_limit_nm"}
    assert changeable(decision_specs) == set() and changeable(patrol_parameter_specs) == set()


def test_the_decision_node_takes_the_robot_period_and_command_limits_but_no_controller_internals():
    names = [s.name for s in decision_specs()]
    assert "robot" in names and "decision_period_s" in names and "max_forward_mps" in names
    assert not {"observation_noise", "task", "trot", "actions"} & set(names) - {"observation"}
    assert len(names) == len(set(names))
    patrol = [s.name for s in patrol_parameter_specs()]
    assert {"rate_hz", "odom_timeout_s", "lookahead_m"} <= set(patrol)


@pytest.mark.parametrize("observation, action_set", [("auto", "auto"), ("extended", "auto"), ("auto", "paper"),
                                                     ("paper", "phase_stride")])
def test_the_trot_acts_in_the_base_controller_with_the_asked_observation_and_actions(observation, action_set):
    base = ControllerConfig(observation="paper", action_set="phase_stride")
    policy, config = resolve_policy(DecisionNodeConfig(policy="trot", observation=observation, action_set=action_set),
                                    base)
    assert policy is None
    assert config == dataclasses.replace(base, observation="paper" if observation == "auto" else observation,
                                         action_set="phase_stride" if action_set == "auto" else action_set)


@pytest.mark.parametrize("name, gait", [("steering", "trot"), ("steering_bound", "bound")])
def test_the_open_loop_steering_maps_are_the_command_task_turning_with_their_gait(name, gait):
    base = ControllerConfig()
    policy, config = resolve_policy(DecisionNodeConfig(policy=name, observation="paper"), base)
    assert policy is None
    assert config == dataclasses.replace(base, task="command", observation="command", action_set="steering",
                                         steering=SteeringConfig(turn_gait=gait))


def test_a_shipped_policy_acts_in_its_contracts_controller():
    policy, config = resolve_policy(DecisionNodeConfig(policy="robust"), ControllerConfig())
    contract = load_policy(named_policy_path("robust")).contract
    assert policy.contract == contract
    expected = controller_config_for(contract)
    assert (config.trot, config.actions, config.observation, config.action_set) == (
        expected.trot, expected.actions, expected.observation, expected.action_set)
    assert contract.mismatches(policy_contract(config)) == []
    by_path, same = resolve_policy(DecisionNodeConfig(policy=str(named_policy_path("robust"))), ControllerConfig())
    assert same == config and by_path.contract == contract


def test_the_command_policy_acts_in_its_own_controller_for_the_base_robot():
    policy, config = resolve_policy(DecisionNodeConfig(policy="command", observation="command"), ControllerConfig())
    assert config == controller_config_for(policy.contract, robot="bionic_dog")
    assert config.task == "command"


@pytest.mark.parametrize("setting, value", [("observation", "extended"), ("action_set", "phase_stride")])
def test_a_command_policy_refuses_another_observation_or_action_set(setting, value):
    path = named_policy_path("command")
    have = getattr(load_policy(path).contract, setting)
    with pytest.raises(PolicyContractError, match=rf"^{path}: the policy's {setting} is {have!r}, not {value!r}$"):
        resolve_policy(DecisionNodeConfig(policy="command", **{setting: value}), ControllerConfig())


def test_a_policy_in_another_controller_than_its_contract_is_refused_naming_the_difference():
    path = named_policy_path("shipped")
    with pytest.raises(PolicyContractError, match=rf"^{path}: policy contract mismatch: .*observation"):
        resolve_policy(DecisionNodeConfig(policy="shipped", observation="paper"), ControllerConfig())


def test_a_policy_of_another_robot_is_refused_naming_the_parameter():
    with pytest.raises(PolicyContractError, match=r"\(parameter robot\): the policy drives robot 'bionic_dog', not 'go1'$"):
        resolve_policy(DecisionNodeConfig(policy="shipped"), ControllerConfig(robot="go1"))


def test_a_policy_takes_its_observation_and_actions_over_the_base_controllers_when_they_are_auto():
    base = ControllerConfig(observation="paper", action_set="paper")
    policy, config = resolve_policy(DecisionNodeConfig(policy="shipped"), base)
    assert (config.observation, config.action_set) == (policy.contract.observation, policy.contract.action_set) == (
        "extended", "phase_stride")


def test_a_contract_mismatch_names_every_difference():
    path = named_policy_path("shipped")
    problems = ("observation: checkpoint has 'extended', expected 'paper'; observation_size: checkpoint has 56, "
                "expected 24; action_set: checkpoint has 'phase_stride', expected 'paper'")
    with pytest.raises(PolicyContractError, match=rf"^{re.escape(f'{path}: policy contract mismatch: {problems}')}$"):
        resolve_policy(DecisionNodeConfig(policy="shipped", observation="paper", action_set="paper"), ControllerConfig())
    with pytest.raises(PolicyContractError, match=r"action_set: checkpoint has 'phase_stride', expected 'paper'$"):
        resolve_policy(DecisionNodeConfig(policy="shipped", action_set="paper"), ControllerConfig())


def test_a_command_policy_for_a_users_robot_acts_on_that_robots_spec_file(tmp_path):
    from test_robots import _custom_robot

    spec = _custom_robot(tmp_path)
    source = named_policy_path("command")
    target = tmp_path / "mine.safetensors"
    shutil.copyfile(source, target)
    sidecar = json.loads(sidecar_path(source).read_text())
    sidecar["contract"]["robot"] = "my_dog"
    sidecar["tensors_file"] = target.name
    sidecar_path(target).write_text(json.dumps(sidecar))
    policy, config = resolve_policy(DecisionNodeConfig(policy=str(target)), ControllerConfig(robot=str(spec)))
    assert policy.contract.robot == "my_dog" and config.robot == str(spec) and config.task == "command"


def test_decision_mode_is_run_or_train():
    with pytest.raises(ValueError, match=r"^mode must be one of \('run', 'train'\), got 'fly'$"):
        DecisionNodeConfig(mode="fly")


@pytest.mark.parametrize("name, bad, rule", [("rate_hz", 0.0, "> 0"), ("stop_for_s", -0.1, ">= 0"),
                                             ("odom_timeout_s", 0.0, "> 0"), ("diagnostics_period_s", -1.0, ">= 0")])
def test_each_patrol_node_setting_is_refused_by_name(name, bad, rule):
    with pytest.raises(ValueError, match=rf"^{name} must be a finite number {rule}, got {bad!r}$"):
        PatrolNodeConfig(**{name: bad})


def test_the_patrol_node_may_stop_at_once_and_publish_no_diagnostics():
    config = PatrolNodeConfig(stop_for_s=0.0, diagnostics_period_s=0.0)
    assert (config.stop_for_s, config.diagnostics_period_s) == (0.0, 0.0)
    with pytest.raises(ValueError, match=r"^executor must be one of \('events', 'single'\), got 'multi'$"):
        PatrolNodeConfig(executor="multi")
