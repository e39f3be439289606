"""Checkpoints: round trip, atomic pair, and a clear error for every kind of bad file."""

import json
import os
import pickle

import numpy as np
import pytest
import torch

from dqn_decision import checkpoint as ckpt
from dqn_decision.agent import PRESETS, DQNAgent
from dqn_decision.env import EnvConfig

torch.set_num_threads(1)  # one thread is fastest for this small network, and the machine is shared


def _agent(observation="extended", dueling=False):
    import dataclasses

    cfg = dataclasses.replace(PRESETS["tuned"], observation=observation, dueling=dueling)
    size = 56 if observation == "extended" else 24
    return DQNAgent(size, 12, cfg, seed=3), ckpt.policy_contract(EnvConfig(observation=observation), "tuned")


@pytest.mark.parametrize("dueling", [False, True])
def test_policy_round_trip_matches_torch(tmp_path, dueling):
    agent, contract = _agent(dueling=dueling)
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    policy = ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="extended")))
    obs = np.random.default_rng(0).normal(size=(7, 56)).astype(np.float32)
    np.testing.assert_allclose(policy.q_values(obs), agent.q_values(obs), rtol=1e-5, atol=1e-5)
    assert all(policy(o) == agent.act(o, epsilon=0.0) for o in obs)
    assert policy.contract == contract
    side = json.loads(ckpt.sidecar_path(path).read_text())
    assert side["contract"]["observation"] == "extended" and side["contract"]["joint_names"][0] == "fl_hip"
    assert side["contract"]["decision_period_s"] == 0.05 and side["contract"]["pd_kp_nm_per_rad"][0] == 300.0
    assert not list(tmp_path.glob(".*.tmp"))


def test_training_checkpoint_is_also_a_policy(tmp_path):
    agent, contract = _agent()
    path = tmp_path / "ckpt_000001.safetensors"
    agent.save(path, contract)
    obs = np.ones(56, dtype=np.float32)
    assert ckpt.load_policy(path)(obs) == agent.act(obs, 0.0)
    assert ckpt.latest_valid_checkpoint(tmp_path) == path


def test_missing_file(tmp_path):
    with pytest.raises(ckpt.CheckpointError, match="no such"):
        ckpt.load_policy(tmp_path / "nope.safetensors")


def test_missing_sidecar(tmp_path):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    ckpt.sidecar_path(path).unlink()
    with pytest.raises(ckpt.CheckpointError, match="sidecar is missing"):
        ckpt.load_policy(path)


def test_truncated_file(tmp_path):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ckpt.CheckpointError, match="truncated"):
        ckpt.load_policy(path)
    # Even when the sidecar's hash is made to agree, a cut safetensors file is refused.
    side = json.loads(ckpt.sidecar_path(path).read_text())
    import hashlib

    side["tensors_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    ckpt.sidecar_path(path).write_text(json.dumps(side))
    with pytest.raises(ckpt.CheckpointError, match="not a valid safetensors"):
        ckpt.load_policy(path)


def test_non_finite_weights(tmp_path):
    agent, contract = _agent()
    with torch.no_grad():
        agent.q.head.weight[0, 0] = float("nan")
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    with pytest.raises(ckpt.CheckpointError, match="non-finite"):
        ckpt.load_policy(path)


def test_contract_mismatch(tmp_path):
    agent, contract = _agent(observation="paper")
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    with pytest.raises(ckpt.PolicyContractError, match="observation"):
        ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="extended")))
    with pytest.raises(ckpt.PolicyContractError, match="decision_period_s"):
        ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="paper", decision_period_s=0.1)))
    with pytest.raises(ckpt.PolicyContractError, match="preset"):
        ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="paper"), "paper"))
    assert ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="paper"))).contract.preset == "tuned"


class _Exploit:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.mark.parametrize("how", ["pickle", "torch.save"])
def test_pickle_file_is_refused_and_runs_nothing(tmp_path, how):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    marker = tmp_path / "pwned"
    payload = {"weights": _Exploit(str(marker))}
    if how == "pickle":
        path.write_bytes(pickle.dumps(payload))
    else:
        torch.save(payload, path)
    with pytest.raises(ckpt.CheckpointError, match="pickle"):
        ckpt.load_policy(path)
    assert not marker.exists()


def test_latest_valid_skips_a_half_written_checkpoint(tmp_path):
    agent, contract = _agent()
    good = tmp_path / ckpt.checkpoint_name(5)
    agent.save(good, contract)
    bad = tmp_path / ckpt.checkpoint_name(10)
    agent.save(bad, contract)
    bad.write_bytes(bad.read_bytes()[:100])
    (tmp_path / ckpt.checkpoint_name(15)).write_bytes(b"no sidecar")
    assert ckpt.latest_valid_checkpoint(tmp_path) == good


def test_write_atomic_keeps_old_file_when_writing_fails(tmp_path, monkeypatch):
    target = tmp_path / "f.bin"
    ckpt.write_atomic(target, b"old")

    def boom(*a):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError):
        ckpt.write_atomic(target, b"new")
    assert target.read_bytes() == b"old"
    assert not list(tmp_path.glob(".*.tmp"))


def test_shipped_policy_loads_with_the_default_contract():
    path = ckpt.default_policy_path()
    assert path.exists() and ckpt.sidecar_path(path).exists(), "the shipped policy is missing from the package data"
    policy = ckpt.load_policy(expected=ckpt.policy_contract(EnvConfig(observation=policy_observation(path))))
    assert 0 <= policy(np.zeros(policy.contract.observation_size, dtype=np.float32)) < 12


def policy_observation(path):
    return json.loads(ckpt.sidecar_path(path).read_text())["contract"]["observation"]
