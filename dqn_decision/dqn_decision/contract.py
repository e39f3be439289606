"""The policy contract: what a policy was trained against (its inputs, its outputs and the control loop around it)."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass

from dog_common.robots import DEFAULT_ROBOT, get_robot
from joint_executor.pd import PDGains

from .actions import LEGACY_STEERING, ActionSetConfig, SteeringConfig, make_action_set
from .controller import ControllerConfig
from .gait import TrotConfig
from .observation import observation_size


class CheckpointError(ValueError):
    """A checkpoint that is missing, truncated, corrupted, not safetensors, or holds non-finite values."""


class PolicyContractError(CheckpointError):
    """A checkpoint whose observation/action contract differs from the one expected."""


@dataclass(frozen=True)
class PolicyContract:
    """What a policy was trained against: its inputs, its outputs and the control loop around it."""

    observation: str
    observation_size: int
    action_set: str
    n_actions: int
    joint_names: tuple[str, ...]
    decision_period_s: float
    pd_kp_nm_per_rad: tuple[float, ...]
    pd_kd_nms_per_rad: tuple[float, ...]
    pd_torque_limit_nm: tuple[float, ...]
    actions: dict
    """ActionSetConfig values (phase rates, stride levels, ...)."""
    trot: dict
    """TrotConfig values of the generator the actions drive."""
    preset: str | None = None
    """Hyperparameter preset the policy was trained with (None in an expected contract = any)."""
    task: str = "forward"
    """forward or command (EnvConfig.task)."""
    steering: dict | None = None
    """SteeringConfig values (the command task's map, its reflexes and corrections); None for the forward task."""
    robot: str = DEFAULT_ROBOT
    """Name of the robot the policy drives (RobotSpec.name); contracts written before robots were values are the paper's dog's."""

    def to_json(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_json(cls, data: dict) -> "PolicyContract":
        if not isinstance(data, dict):
            raise CheckpointError(f"contract must be a JSON object, got {type(data).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        missing = names - set(data) - {"preset", "task", "steering", "robot"}
        if missing:
            raise CheckpointError(f"contract lacks {sorted(missing)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items() if k in names}
        for key in ("actions", "trot", "steering"):
            # null is kept, so that a comparison with an expected contract lists it (check_contract refuses it then)
            if values.get(key) is not None and not isinstance(values[key], dict):
                raise CheckpointError(f"contract {key} must be a JSON object, got {type(values[key]).__name__}")
        if isinstance(values["trot"], dict):
            values["trot"] = {"gait": "trot", **values["trot"]}  # contracts written before gaits were selectable
        return cls(**values)

    def __post_init__(self) -> None:
        # Contracts written before the roll reflexes and the heading loop: filled with the settings that reproduce them.
        if isinstance(self.actions, dict):
            object.__setattr__(self, "actions", {**_asdict_json(_config(ActionSetConfig, self.actions, "actions")),
                                                 **self.actions})
        if isinstance(self.trot, dict):
            _config(TrotConfig, self.trot, "trot")
        if isinstance(self.steering, dict):
            full = _config(SteeringConfig, {**LEGACY_STEERING, **self.steering}, "steering")
            object.__setattr__(self, "steering", {**_asdict_json(full), **self.steering})

    def mismatches(self, expected: "PolicyContract") -> list[str]:
        """'field: have X, expected Y' for each field that differs (expected preset None matches any)."""
        have, want = self.to_json(), expected.to_json()
        out = []
        for key, value in want.items():
            if key == "preset" and value is None:
                continue
            if not _close(have.get(key), value):
                out.append(f"{key}: checkpoint has {have.get(key)!r}, expected {value!r}")
        return out


def _tuples(values: dict) -> dict:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}


def _config(cls, values: dict, key: str):
    """`cls(**values)` for the contract's `key`; CheckpointError naming what does not fit."""
    unknown = sorted(set(values) - {f.name for f in dataclasses.fields(cls)})
    if unknown:
        raise CheckpointError(f"contract {key} has unknown key{'s' if len(unknown) > 1 else ''} "
                              f"{', '.join(map(repr, unknown))} (not a field of {cls.__name__})")
    try:
        return cls(**_tuples(values))
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"contract {key}: {exc}") from None


def _asdict_json(config) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(config)))


def _close(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, (int, float)) and isinstance(b, (int, float)) and math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    return a == b


def policy_contract(env_config, preset_name: str | None = None) -> PolicyContract:
    """The contract of a policy run by a controller built from `env_config` (a ControllerConfig or an EnvConfig)."""
    pd = env_config.pd
    command = env_config.task == "command"
    robot = get_robot(env_config.robot)
    return PolicyContract(
        observation=env_config.observation,
        observation_size=observation_size(env_config.observation, robot),
        action_set=env_config.action_set,
        n_actions=make_action_set(env_config.action_set, env_config.trot, env_config.actions, env_config.decision_period_s,
                                  env_config.steering, robot).n,
        joint_names=robot.joint_names,
        decision_period_s=float(env_config.decision_period_s),
        pd_kp_nm_per_rad=tuple(float(v) for v in pd.vector("kp_nm_per_rad")),
        pd_kd_nms_per_rad=tuple(float(v) for v in pd.vector("kd_nms_per_rad")),
        pd_torque_limit_nm=tuple(float(v) for v in pd.vector("torque_limit_nm")),
        actions=json.loads(json.dumps(dataclasses.asdict(env_config.actions))),
        trot=json.loads(json.dumps(dataclasses.asdict(env_config.trot))),
        preset=preset_name,
        task=env_config.task,
        steering=json.loads(json.dumps(dataclasses.asdict(env_config.steering))) if command else None,
        robot=robot.name,
    )


def controller_config_for(contract: PolicyContract, **overrides) -> ControllerConfig:
    """The ControllerConfig that satisfies `contract` (steering and the rest may be given in `overrides`)."""
    if contract.steering is not None:
        overrides.setdefault("steering", SteeringConfig(**contract.steering))
    overrides.setdefault("robot", contract.robot)
    return ControllerConfig(
        task=contract.task, action_set=contract.action_set, observation=contract.observation,
        decision_period_s=contract.decision_period_s,
        pd=PDGains(contract.pd_kp_nm_per_rad, contract.pd_kd_nms_per_rad, contract.pd_torque_limit_nm),
        actions=ActionSetConfig(**_tuples(contract.actions)), trot=TrotConfig(**contract.trot), **overrides,
    )


def check_robot(contract: PolicyContract, robot: str = "", where="") -> str:
    """The robot to run `contract`'s policy on: `robot` (a name or a spec file), or the contract's own when empty;
    PolicyContractError when `robot` is another than the one the policy drives."""
    if not robot:
        try:
            get_robot(contract.robot)
        except ValueError:
            raise PolicyContractError(f"{where}{': ' if where else ''}the policy drives robot {contract.robot!r}, which is "
                                      "not a bundled robot: name its spec file (robot / --robot)") from None
        return contract.robot
    try:
        name = get_robot(robot).name
    except ValueError as exc:
        raise PolicyContractError(f"{where}{': ' if where else ''}{exc}") from None
    if name != contract.robot:
        raise PolicyContractError(f"{where}{': ' if where else ''}the policy drives robot {contract.robot!r}, not {name!r}")
    return robot


def check_contract(meta: dict, expected: PolicyContract | None, where) -> PolicyContract:
    """The contract in a policy file's metadata; PolicyContractError when it differs from `expected`."""
    try:
        contract = PolicyContract.from_json(meta.get("contract") or {})
    except CheckpointError as exc:
        raise CheckpointError(f"{where}: {exc}") from None
    if expected is not None and contract.robot != expected.robot:
        raise PolicyContractError(f"{where}: the policy drives robot {contract.robot!r}, not {expected.robot!r}")
    if expected is not None:
        problems = contract.mismatches(expected)
        if problems:
            raise PolicyContractError(f"{where}: policy contract mismatch: " + "; ".join(problems))
    for key in ("actions", "trot"):
        if not isinstance(getattr(contract, key), dict):
            raise CheckpointError(f"{where}: contract {key} must be a JSON object, got null")
    return contract
