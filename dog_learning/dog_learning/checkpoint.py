"""Training checkpoints (networks, optimizer, replay buffer, counters, RNG states) and the policy files a run writes.

Both are safetensors tensors + a JSON sidecar written by dqn_decision.policy (atomic, SHA-256-checked, no pickle).
The policy-file names used across the learning code (load_policy, policy_contract, ...) are imported here from the
decision runtime, which owns the format.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np

from dqn_decision.contract import (CheckpointError, PolicyContract, PolicyContractError, check_contract,  # noqa: F401
                                   check_robot, controller_config_for, policy_contract)
from dqn_decision.controller import CONTROLLER_FIELDS
from dqn_decision.network import GreedyPolicy  # noqa: F401
from dqn_decision.policy import (POLICY_FILE, SHIPPED_POLICIES, default_policy_path, load_pair,  # noqa: F401
                                 load_policy, named_policy_path, save_pair, sidecar_path, tensors_path, write_atomic)

from .env import EnvConfig


def env_config_for(contract: PolicyContract, robot: str = "", **overrides) -> EnvConfig:
    """An EnvConfig that satisfies `contract` (episode length, pushes etc. from `overrides`) on `robot` (a name or a
    spec file of the contract's robot; empty = its name)."""
    overrides["robot"] = check_robot(contract, robot)
    controller = controller_config_for(contract, **{k: v for k, v in overrides.items() if k in CONTROLLER_FIELDS})
    return EnvConfig.from_controller(controller, **{k: v for k, v in overrides.items() if k not in CONTROLLER_FIELDS})


def save_policy(agent, path, contract: PolicyContract, extra: dict | None = None) -> Path:
    """The online network of `agent` as a small policy file (+ sidecar)."""
    tensors = {k: v.detach().cpu().numpy() for k, v in agent.q.state_dict().items()}
    return save_pair(path, tensors, {"kind": "policy", "contract": contract.to_json(), "network": _network_meta(agent),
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
    return save_pair(path, tensors, meta)


def load_training_checkpoint(agent, path, expected: PolicyContract | None = None) -> dict:
    """Restore `agent` from a training checkpoint; returns the checkpoint's `extra`."""
    import torch

    tensors, meta = load_pair(path, "training")
    if meta.get("contract") is not None:
        check_contract(meta, expected, path)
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
            load_pair(path, "training")
        except CheckpointError:
            continue
        return path
    return None
