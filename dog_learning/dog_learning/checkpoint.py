"""Policy and training checkpoints: safetensors tensors + a JSON sidecar with the observation/action contract.

Nothing here unpickles: a file that is not safetensors is refused. Files are written atomically (temp file in the
same folder, flush, fsync, os.replace, fsync of the folder); the sidecar is written last and holds the SHA-256 of
the tensors, so a half-written checkpoint never validates. Loading a policy needs numpy only, not torch.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT = "bionic-dog-dqn"
VERSION = 1
POLICY_FILE = "policy.safetensors"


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

    def to_json(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_json(cls, data: dict) -> "PolicyContract":
        names = {f.name for f in dataclasses.fields(cls)}
        missing = names - set(data) - {"preset", "task", "steering"}
        if missing:
            raise CheckpointError(f"contract lacks {sorted(missing)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items() if k in names}
        if isinstance(values.get("trot"), dict):
            values["trot"] = {"gait": "trot", **values["trot"]}  # contracts written before gaits were selectable
        return cls(**values)

    def __post_init__(self) -> None:
        # Contracts written before the roll reflexes and the heading loop: filled with the settings that reproduce them.
        from dqn_decision.actions import LEGACY_STEERING, ActionSetConfig, SteeringConfig

        if isinstance(self.actions, dict):
            object.__setattr__(self, "actions", {**_asdict_json(ActionSetConfig(**_tuples(self.actions))), **self.actions})
        if isinstance(self.steering, dict):
            full = SteeringConfig(**_tuples({**LEGACY_STEERING, **self.steering}))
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
    """The contract of a policy acting in an env built from `env_config` (an EnvConfig)."""
    from dog_common import robot

    from dqn_decision.actions import make_action_set
    from dqn_decision.observation import observation_size

    pd = env_config.pd
    command = env_config.task == "command"
    return PolicyContract(
        observation=env_config.observation,
        observation_size=observation_size(env_config.observation),
        action_set=env_config.action_set,
        n_actions=make_action_set(env_config.action_set, env_config.trot, env_config.actions, env_config.decision_period_s,
                                  env_config.steering).n,
        joint_names=tuple(robot.JOINT_NAMES),
        decision_period_s=float(env_config.decision_period_s),
        pd_kp_nm_per_rad=tuple(float(v) for v in pd.vector("kp_nm_per_rad")),
        pd_kd_nms_per_rad=tuple(float(v) for v in pd.vector("kd_nms_per_rad")),
        pd_torque_limit_nm=tuple(float(v) for v in pd.vector("torque_limit_nm")),
        actions=json.loads(json.dumps(dataclasses.asdict(env_config.actions))),
        trot=json.loads(json.dumps(dataclasses.asdict(env_config.trot))),
        preset=preset_name,
        task=env_config.task,
        steering=json.loads(json.dumps(dataclasses.asdict(env_config.steering))) if command else None,
    )


def env_config_for(contract: PolicyContract, **overrides):
    """An EnvConfig that satisfies `contract` (episode length, pushes etc. from `overrides`)."""
    from joint_executor.pd import PDGains

    from dqn_decision.actions import ActionSetConfig, SteeringConfig
    from .env import EnvConfig
    from dqn_decision.gait import TrotConfig

    actions = _tuples(contract.actions)
    if contract.steering is not None:
        overrides.setdefault("steering", SteeringConfig(**contract.steering))
    return EnvConfig(
        task=contract.task, action_set=contract.action_set, observation=contract.observation,
        decision_period_s=contract.decision_period_s,
        pd=PDGains(contract.pd_kp_nm_per_rad, contract.pd_kd_nms_per_rad, contract.pd_torque_limit_nm),
        actions=ActionSetConfig(**actions), trot=TrotConfig(**contract.trot), **overrides,
    )


def default_policy_path() -> Path:
    """The policy shipped with the package."""
    return Path(__file__).resolve().parent / "data" / POLICY_FILE


SHIPPED_POLICIES = {"shipped": POLICY_FILE, "robust": "policy_robust.safetensors", "careful": "policy_careful.safetensors",
                    "command": "policy_command.safetensors"}
"""Policies in the package's data/: the default (flat ground), two trained on terrain with randomized dynamics (robust;
careful: a slower walk with the roll reflex, which falls less on steps and slopes and crawls up them), and the
command-following one (velocity commands on cmd_vel, turning with the bound)."""


def named_policy_path(name: str) -> Path | None:
    """The data/ file of a shipped policy's name (shipped, robust, careful, command), or None for any other name."""
    return default_policy_path().with_name(SHIPPED_POLICIES[name]) if name in SHIPPED_POLICIES else None


# --------------------------------------------------------------------- files
def sidecar_path(path) -> Path:
    """The JSON sidecar of a tensors file (or the sidecar itself)."""
    return Path(path).with_suffix(".json")


def tensors_path(path) -> Path:
    return Path(path).with_suffix(".safetensors")


def write_atomic(path, data: bytes) -> None:
    """Write `data` to `path` so that a crash leaves either the old file or the new one, never a mix."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp"
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _save_pair(path, tensors: dict[str, np.ndarray], sidecar: dict) -> Path:
    from safetensors.numpy import save

    path = tensors_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = save({k: np.ascontiguousarray(v) for k, v in tensors.items()})
    write_atomic(path, blob)
    sidecar = {"format": FORMAT, "version": VERSION, "tensors_file": path.name,
               "tensors_sha256": hashlib.sha256(blob).hexdigest(), **sidecar}
    write_atomic(sidecar_path(path), (json.dumps(sidecar, indent=1, default=_json_scalar) + "\n").encode())
    return path


def _json_scalar(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def _load_pair(path, kind: str) -> tuple[dict[str, np.ndarray], dict]:
    from safetensors.numpy import load

    path = tensors_path(path)
    side = sidecar_path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    if not side.is_file():
        raise CheckpointError(f"{side}: the checkpoint's JSON sidecar is missing (incomplete write?)")
    try:
        meta = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{side}: unreadable sidecar ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise CheckpointError(f"{side}: not a {FORMAT} v{VERSION} sidecar")
    if meta.get("kind") not in (kind, "training") or (kind == "training" and meta.get("kind") != "training"):
        raise CheckpointError(f"{side}: holds a {meta.get('kind')!r} checkpoint, a {kind!r} one is needed")
    blob = path.read_bytes()
    if blob[:1] == b"\x80" or blob[:2] == b"PK":
        raise CheckpointError(f"{path}: a pickle / torch.save file; refused, since unpickling can run code")
    if hashlib.sha256(blob).hexdigest() != meta.get("tensors_sha256"):
        raise CheckpointError(f"{path}: contents do not match the sidecar's SHA-256 (truncated or corrupted)")
    try:
        tensors = load(blob)
    except Exception as exc:  # safetensors raises its own error type for malformed headers
        raise CheckpointError(f"{path}: not a valid safetensors file ({exc})") from None
    for name, array in tensors.items():
        if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
            raise CheckpointError(f"{path}: tensor {name!r} holds non-finite values")
    return tensors, meta


def _check_contract(meta: dict, expected: PolicyContract | None, where) -> PolicyContract:
    contract = PolicyContract.from_json(meta.get("contract") or {})
    if expected is not None:
        problems = contract.mismatches(expected)
        if problems:
            raise PolicyContractError(f"{where}: policy contract mismatch: " + "; ".join(problems))
    return contract


# --------------------------------------------------------------------- greedy policy (numpy)
class GreedyPolicy:
    """The greedy (ε = 0) action of a trained Q-network, computed in numpy: callable obs → action index."""

    def __init__(self, weights: list[tuple[np.ndarray, np.ndarray]], head: tuple[np.ndarray, np.ndarray],
                 value: tuple[np.ndarray, np.ndarray] | None, contract: PolicyContract, meta: dict | None = None) -> None:
        self.layers = [(w.T.astype(np.float32).copy(), b.astype(np.float32)) for w, b in weights]
        self.head = (head[0].T.astype(np.float32).copy(), head[1].astype(np.float32))
        self.value = None if value is None else (value[0].T.astype(np.float32).copy(), value[1].astype(np.float32))
        self.contract = contract
        self.meta = meta or {}
        self.name = "DQN"
        in_size = self.layers[0][0].shape[0] if self.layers else self.head[0].shape[0]
        if in_size != contract.observation_size or self.head[0].shape[1] != contract.n_actions:
            raise CheckpointError(f"network {in_size}→{self.head[0].shape[1]} does not fit the contract "
                                  f"{contract.observation_size}→{contract.n_actions}")

    def q_values(self, obs) -> np.ndarray:
        h = np.asarray(obs, dtype=np.float32)
        if h.shape[-1] != self.contract.observation_size:
            raise ValueError(f"observation of size {h.shape[-1]}, the policy needs {self.contract.observation_size}")
        for w, b in self.layers:
            h = np.maximum(h @ w + b, 0.0)
        q = h @ self.head[0] + self.head[1]
        if self.value is not None:
            q = (h @ self.value[0] + self.value[1]) + q - q.mean(axis=-1, keepdims=True)
        return q

    def __call__(self, obs) -> int:
        return int(np.argmax(self.q_values(obs)))

    def reset(self) -> None:
        pass


def _network_from(tensors: dict[str, np.ndarray], prefix: str, contract: PolicyContract, meta: dict) -> GreedyPolicy:
    try:
        hidden = [int(h) for h in meta["network"]["hidden_sizes"]]
        dueling = bool(meta["network"]["dueling"])
        layers = [(tensors[f"{prefix}body.{2 * i}.weight"], tensors[f"{prefix}body.{2 * i}.bias"]) for i in range(len(hidden))]
        head = (tensors[f"{prefix}head.weight"], tensors[f"{prefix}head.bias"])
        value = (tensors[f"{prefix}value.weight"], tensors[f"{prefix}value.bias"]) if dueling else None
    except (KeyError, TypeError) as exc:
        raise CheckpointError(f"checkpoint lacks network entry {exc}") from None
    return GreedyPolicy(layers, head, value, contract, meta)


def load_policy(path=None, expected: PolicyContract | None = None) -> GreedyPolicy:
    """The greedy policy in `path` (a policy or training checkpoint; default: the shipped policy).

    Raises CheckpointError for a missing/truncated/non-finite/non-safetensors file and PolicyContractError when
    the file's contract differs from `expected`. A `.onnx` file is run by onnxruntime (dqn_decision.onnx_policy).
    """
    if path is not None and Path(path).suffix == ".onnx":
        from dqn_decision.onnx_policy import OnnxPolicy

        return OnnxPolicy(path, expected)
    path = tensors_path(path if path is not None else default_policy_path())
    tensors, meta = _load_pair(path, "policy")
    contract = _check_contract(meta, expected, path)
    prefix = "q." if meta["kind"] == "training" else ""
    return _network_from(tensors, prefix, contract, meta)


def save_policy(agent, path, contract: PolicyContract, extra: dict | None = None) -> Path:
    """The online network of `agent` as a small policy file (+ sidecar)."""
    tensors = {k: v.detach().cpu().numpy() for k, v in agent.q.state_dict().items()}
    return _save_pair(path, tensors, {"kind": "policy", "contract": contract.to_json(), "network": _network_meta(agent),
                                      "dqn": dataclasses.asdict(agent.config), "extra": extra or {}})


def _network_meta(agent) -> dict:
    return {"obs_size": agent.obs_size, "n_actions": agent.n_actions,
            "hidden_sizes": list(agent.config.hidden_sizes), "dueling": agent.config.dueling}


# --------------------------------------------------------------------- training state
def save_training_checkpoint(agent, path, contract: PolicyContract | None, extra: dict | None = None) -> Path:
    """Everything a resumed run needs: both networks, Adam state, replay buffer, counters and RNG states."""
    import torch

    if agent._pending:
        raise RuntimeError("training checkpoints are taken between episodes (n-step buffer not empty)")
    tensors = {f"q.{k}": v.detach().cpu().numpy() for k, v in agent.q.state_dict().items()}
    tensors.update({f"target.{k}": v.detach().cpu().numpy() for k, v in agent.target.state_dict().items()})
    opt = agent.optimizer.state_dict()
    for i, state in opt["state"].items():
        for key, value in state.items():
            tensors[f"opt.{i}.{key}"] = torch.as_tensor(value).detach().cpu().numpy().reshape(-1) if key == "step" else value.detach().cpu().numpy()
    tensors.update({f"replay.{k}": v for k, v in agent.replay.arrays().items()})
    tensors["rng.torch"] = torch.get_rng_state().numpy()
    meta = {
        "kind": "training",
        "contract": contract.to_json() if contract is not None else None,
        "network": _network_meta(agent),
        "dqn": dataclasses.asdict(agent.config),
        "seed": agent.seed,
        "counters": {"steps": agent.steps, "updates": agent.updates, "episodes": agent.episodes},
        "replay": {"pos": agent.replay.pos, "size": agent.replay.size, "capacity": agent.replay.capacity},
        "rng_numpy": agent.rng.bit_generator.state,
        "optimizer_param_groups": opt["param_groups"],
        "extra": extra or {},
    }
    return _save_pair(path, tensors, meta)


def load_training_checkpoint(agent, path, expected: PolicyContract | None = None) -> dict:
    """Restore `agent` from a training checkpoint; returns the checkpoint's `extra`."""
    import torch

    tensors, meta = _load_pair(path, "training")
    if meta.get("contract") is not None:
        _check_contract(meta, expected, path)
    if meta["dqn"] != json.loads(json.dumps(dataclasses.asdict(agent.config))):
        raise PolicyContractError(f"{path}: trained with other hyperparameters than this run's")
    net = meta["network"]
    if (net["obs_size"], net["n_actions"]) != (agent.obs_size, agent.n_actions):
        raise PolicyContractError(f"{path}: network {net['obs_size']}→{net['n_actions']}, agent {agent.obs_size}→{agent.n_actions}")
    to_t = lambda a: torch.from_numpy(np.array(a)).to(agent.device)  # noqa: E731
    try:
        agent.q.load_state_dict({k[2:]: to_t(v) for k, v in tensors.items() if k.startswith("q.")})
        agent.target.load_state_dict({k[7:]: to_t(v) for k, v in tensors.items() if k.startswith("target.")})
        state = {}
        for key, value in tensors.items():
            m = re.fullmatch(r"opt\.(\d+)\.(\w+)", key)
            if m:
                i, name = int(m.group(1)), m.group(2)
                t = torch.from_numpy(np.array(value))
                state.setdefault(i, {})[name] = t.reshape(()) if name == "step" else t.to(agent.device)
        agent.optimizer.load_state_dict({"state": state, "param_groups": meta["optimizer_param_groups"]})
        agent.replay.restore({k[7:]: v for k, v in tensors.items() if k.startswith("replay.")}, meta["replay"]["pos"])
        torch.set_rng_state(torch.from_numpy(np.array(tensors["rng.torch"])))
        agent.rng.bit_generator.state = meta["rng_numpy"]
        counters = meta["counters"]
        agent.steps, agent.updates, agent.episodes = int(counters["steps"]), int(counters["updates"]), int(counters["episodes"])
    except (KeyError, RuntimeError, ValueError, TypeError) as exc:
        raise CheckpointError(f"{path}: incomplete training checkpoint ({exc})") from None
    agent._pending.clear()
    return meta.get("extra", {})


CHECKPOINT_RE = re.compile(r"ckpt_(\d+)\.json$")


def checkpoint_name(episode: int) -> str:
    return f"ckpt_{episode:06d}.safetensors"


def list_checkpoints(folder) -> list[Path]:
    """Training checkpoints in `folder`, newest first (by episode)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := CHECKPOINT_RE.fullmatch(p.name))]
    return [tensors_path(p) for _, p in sorted(found, reverse=True)]


def prune_checkpoints(folder, keep: int) -> None:
    """Remove all but the `keep` newest training checkpoints in `folder` (at least one stays)."""
    for old in list_checkpoints(folder)[max(keep, 1):]:
        for p in (sidecar_path(old), old):  # sidecar first: a half-removed checkpoint never validates
            p.unlink(missing_ok=True)


def latest_valid_checkpoint(folder) -> Path | None:
    """The newest training checkpoint in `folder` whose files validate; older ones are tried when it does not."""
    for path in list_checkpoints(folder):
        try:
            _load_pair(path, "training")
        except CheckpointError:
            continue
        return path
    return None
