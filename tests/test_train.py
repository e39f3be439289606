"""Trainer: metrics file, flags from the dataclasses, and a killed-and-resumed run ending bit-identical."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.numpy import load_file

from dog_learning import checkpoint as ckpt
from dog_learning.agent import DQNConfig, preset
from dog_learning.train import METRIC_FIELDS, TrainConfig, build_parser, read_metrics, train

torch.set_num_threads(1)  # one thread is fastest for this small network, and the machine is shared

SMALL = dict(episodes=6, learning_starts=20, buffer_size=500, target_update_episodes=2, hidden_sizes=(32, 32))


def _run(out, **kw):
    config = TrainConfig(out=str(out), episode_s=1.0, checkpoint_every=2, progress=False, tensorboard=False, **kw)
    return train(config, preset("tuned", **SMALL), log=lambda *a: None)


def _state(out: Path) -> dict:
    return load_file(str(out / "checkpoints" / ckpt.checkpoint_name(6)))


def test_short_run_writes_metrics_checkpoints_and_policy(tmp_path):
    result = _run(tmp_path / "a")
    assert result.finished and result.agent.updates > 0
    data = read_metrics(tmp_path / "a" / "metrics.csv")
    assert tuple(data) == METRIC_FIELDS
    np.testing.assert_array_equal(data["episode"], np.arange(6))
    assert np.all(data["steps"] >= 1) and np.all(data["steps"] <= 20)
    assert np.all((data["epsilon"] <= 0.9 + 1e-9) & (data["epsilon"] >= 0.1 - 1e-9))
    assert (tmp_path / "a" / "policy.safetensors").exists() and (tmp_path / "a" / "policy.json").exists()
    assert len(list((tmp_path / "a" / "policies").glob("*.safetensors"))) == 3
    assert len(ckpt.list_checkpoints(tmp_path / "a" / "checkpoints")) == 2  # keep_checkpoints
    ckpt.load_policy(tmp_path / "a" / "policy.safetensors", expected=ckpt.policy_contract(
        __import__("dog_learning.env", fromlist=["EnvConfig"]).EnvConfig(observation="extended", episode_s=1.0)))


def test_out_may_be_a_path(tmp_path):
    config = TrainConfig(out=tmp_path / "p", episode_s=0.5, checkpoint_every=2, progress=False, tensorboard=False)
    result = train(config, preset("tuned", **{**SMALL, "episodes": 2}), log=lambda *a: None)
    assert result.finished
    assert json.loads((tmp_path / "p" / "config.json").read_text())["train"]["out"] == str(tmp_path / "p")


def test_metrics_reader_ignores_a_cut_last_line(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text(",".join(METRIC_FIELDS) + "\n0,1.0,0,0,0,0,nan,0.9,10,0,0.5\n1,2.0,0,0,0,0,0.1,0.8,1")
    data = read_metrics(path)
    assert data["episode"].tolist() == [0.0] and np.isnan(data["mean_loss"][0])


def test_stopped_and_resumed_run_is_bit_identical(tmp_path):
    _run(tmp_path / "full")
    stopped = _run(tmp_path / "cut", stop_after_episodes=3)
    assert not stopped.finished and stopped.episodes_done == 3
    resumed = _run(tmp_path / "cut", resume=True)
    assert resumed.finished
    a, b = _state(tmp_path / "full"), _state(tmp_path / "cut")
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert (tmp_path / "full" / "metrics.csv").read_text() == (tmp_path / "cut" / "metrics.csv").read_text()
    pa = load_file(str(tmp_path / "full" / "policy.safetensors"))
    pb = load_file(str(tmp_path / "cut" / "policy.safetensors"))
    assert all(np.array_equal(pa[k], pb[k]) for k in pa)


def test_sigkilled_subprocess_resumes_to_the_same_weights(tmp_path):
    args = ["--episode-s", "1.0", "--checkpoint-every", "1", "--no-progress", "--no-tensorboard", "--episodes", "12",
            "--learning-starts", "20", "--buffer-size", "500", "--hidden-sizes", "32", "32"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "dog_learning.train", *args]
    subprocess.run(cmd + ["--out", str(tmp_path / "full")], check=True, capture_output=True, env=env, timeout=120)
    proc = subprocess.Popen(cmd + ["--out", str(tmp_path / "kill")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.time() + 60
    while time.time() < deadline and not (tmp_path / "kill" / "checkpoints" / "ckpt_000004.json").exists():
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "kill" / "policy.safetensors").exists(), "the run ended before it was killed"
    subprocess.run(cmd + ["--out", str(tmp_path / "kill"), "--resume"], check=True, capture_output=True, env=env, timeout=120)
    a = load_file(str(tmp_path / "full" / "policy.safetensors"))
    b = load_file(str(tmp_path / "kill" / "policy.safetensors"))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert read_metrics(tmp_path / "kill" / "metrics.csv")["episode"].tolist() == list(range(12))


def test_resume_refuses_other_hyperparameters(tmp_path):
    _run(tmp_path / "r", stop_after_episodes=2)
    config = TrainConfig(out=str(tmp_path / "r"), episode_s=1.0, checkpoint_every=2, progress=False, tensorboard=False, resume=True)
    with pytest.raises(ckpt.PolicyContractError, match="hyperparameters"):
        train(config, preset("tuned", **{**SMALL, "learning_rate": 0.5}), log=lambda *a: None)


def test_every_field_has_a_flag_with_help():
    parser = build_parser()
    actions = {a.dest: a for a in parser._actions}
    for cls in (TrainConfig, DQNConfig):
        for f in dataclasses.fields(cls):
            assert f.name in actions and actions[f.name].help, f.name
    args = parser.parse_args(["--preset", "paper", "--learning-rate", "0.5", "--no-double-dqn", "--hidden-sizes", "64", "64"])
    assert (args.preset, args.learning_rate, args.double_dqn, args.hidden_sizes) == ("paper", 0.5, False, [64, 64])
    assert parser.parse_args([]).gamma is None  # hyperparameters default to the preset's


def test_console_entry_points_declared():
    root = Path(__file__).parents[1]
    learning, decision = (root / "dog_learning" / "setup.py").read_text(), (root / "dqn_decision" / "setup.py").read_text()
    for name, module in (("dog-train", "train"), ("dog-eval", "evaluate"), ("dog-report", "report"), ("dog-video", "video"),
                         ("dog-export", "export"), ("dqn_train", "train_node")):
        assert f"{name} = dog_learning.{module}:main" in learning
    assert "dqn_decision = dqn_decision.node:main" in decision


def test_pure_core_imports_no_rclpy():
    code = ("import sys, dog_learning.agent, dog_learning.checkpoint, dog_learning.train, dog_learning.evaluate;"
            "assert 'rclpy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.skipif(os.environ.get("DOG_SOAK", "") in ("", "0"), reason="a 400-episode run, about 70 s: make soak (DOG_SOAK=1)")
def test_the_tuned_run_reproduces_the_shipped_policy_bit_for_bit(tmp_path):
    """`dog-train --preset tuned --seed 0 --checkpoint-every 25` gives the shipped training metrics and, at episode
    250, the shipped policy's weights, to the bit (what the trainer's overlapping and hand-written gradient keep)."""
    data = ckpt.default_policy_path().parent
    train(TrainConfig(out=str(tmp_path), seed=0, checkpoint_every=25, progress=False, tensorboard=False), preset("tuned"),
          log=lambda *a: None)
    assert (tmp_path / "metrics.csv").read_text() == (data / "training_metrics.csv").read_text()
    ours, shipped = load_file(str(tmp_path / "policies" / "policy_ep000250.safetensors")), load_file(str(data / "policy.safetensors"))
    assert ours.keys() == shipped.keys() and all(np.array_equal(ours[k], shipped[k]) for k in shipped)
