"""The decision node refuses missing, truncated, hostile and mismatched checkpoints, and loads a good one."""

from __future__ import annotations

import pickle

import pytest

from test_ros_harness import InProcessDog


def _policy_file(tmp_path, observation: str = "paper"):
    from dog_learning import checkpoint as ckpt
    from dog_learning.agent import DQNAgent, DQNConfig
    from dog_learning.env import EnvConfig
    from dqn_decision.observation import observation_size

    env_config = EnvConfig(observation=observation)
    agent = DQNAgent(observation_size(observation), 12, DQNConfig(observation=observation, hidden_sizes=(16,)), seed=0)
    return ckpt.save_policy(agent, tmp_path / "policy.safetensors", ckpt.policy_contract(env_config))


def _decision(policy, **params):
    return InProcessDog(decision={"policy": str(policy), **params}, nodes=("decision",), probe=False)


def test_missing_checkpoint_is_refused(tmp_path):
    from dog_learning.checkpoint import CheckpointError

    with pytest.raises(CheckpointError, match="nothing.safetensors|nothing"):
        _decision(tmp_path / "nothing.safetensors")


def test_truncated_checkpoint_is_refused(tmp_path):
    from dog_learning.checkpoint import CheckpointError

    path = _policy_file(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError):
        _decision(path)


class _Hostile:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


@pytest.mark.parametrize("how", ["pickle", "torch.save", "torch.save legacy"])
def test_hostile_pickle_is_refused_and_runs_no_code(tmp_path, how):
    import hashlib
    import json

    import torch

    from dog_learning import checkpoint as ckpt

    marker = tmp_path / "code_ran"
    path = _policy_file(tmp_path)  # a good policy, then its tensors replaced by the hostile file
    if how == "pickle":
        path.write_bytes(pickle.dumps(_Hostile(marker)))
    else:
        torch.save(_Hostile(marker), path, _use_new_zipfile_serialization=how == "torch.save")
    # The sidecar vouches for the hostile bytes (right format, kind, contract and SHA-256), so nothing but the
    # pickle check stands between the file and the loader.
    side = ckpt.sidecar_path(path)
    meta = json.loads(side.read_text())
    meta["tensors_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    side.write_text(json.dumps(meta))
    with pytest.raises(ckpt.CheckpointError, match=r"a pickle / torch\.save file; refused, since unpickling can run code"):
        _decision(path)
    assert not marker.exists(), "the checkpoint's code was run"


def test_contract_mismatch_is_refused(tmp_path):
    from dog_learning.checkpoint import PolicyContractError

    path = _policy_file(tmp_path, observation="extended")
    with pytest.raises(PolicyContractError, match="observation"):
        _decision(path, observation="paper")
    with pytest.raises(PolicyContractError, match="decision_period_s"):
        _decision(path, decision_period_s=0.1)


def test_a_good_checkpoint_drives_the_dog(tmp_path):
    path = _policy_file(tmp_path, observation="extended")
    with InProcessDog(sim={"auto_reset": False, "episode_s": 1.0}, decision={"policy": str(path)}) as dog:
        assert dog.decision.env_config.observation == "extended" and dog.decision.policy is not None
        assert dog.spin_until(lambda: dog.sim.finished, 60.0)
        assert dog.spin_until(lambda: len(dog.probe.rewards) == 20, 10.0)
        assert dog.decision.decisions >= 20
