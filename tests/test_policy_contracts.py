"""Policies as the commands take them: the shipped names everywhere, sidecar errors as one clear line (exit 2), and the
exported command policy's contract (all its inputs, its own steering corrections, sizes checked at export)."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from dog_learning import checkpoint as ckpt
from dog_learning.agent import PRESETS, DQNAgent
from dog_learning.env import EnvConfig
from dqn_decision.actions import SteeringConfig
from dqn_decision.contract import CheckpointError, PolicyContract
from dqn_decision.observation import observation_layout, observation_size

torch.set_num_threads(1)

COMMAND_ENV = dict(task="command", action_set="steering", observation="command")
SMALL = dataclasses.replace(PRESETS["tuned"], hidden_sizes=(16,))


def _metrics_csv(run):
    """A run folder with a three-episode metrics.csv, as dog-report reads it."""
    from dog_learning.train import METRIC_FIELDS

    run.mkdir(exist_ok=True)
    rows = [",".join(METRIC_FIELDS)] + [",".join(str(v) for v in (e, 1.0, 1.0, 0, 0, 0, 0.5, 0.9, 10, 0, 0.1))
                                        for e in range(3)]
    (run / "metrics.csv").write_text("\n".join(rows) + "\n")
    return run


def _cli(name, tmp_path):
    """(main, arguments before --policy) of each command that takes a policy."""
    if name == "dog-export":
        from dog_learning.export import main

        return main, ["--out", str(tmp_path / "p.onnx")]
    if name == "dog-eval":
        from dog_learning.evaluate import main

        return main, ["--episodes", "1"]
    if name == "dog-video":
        from dog_learning.video import main

        return main, ["--out", str(tmp_path / "v.gif")]
    from dog_learning.report import main

    return main, [str(_metrics_csv(tmp_path / "run"))]


CLIS = ("dog-export", "dog-eval", "dog-video", "dog-report")


@pytest.mark.parametrize("cli", CLIS)
def test_every_command_that_takes_a_policy_takes_the_shipped_names(cli, tmp_path, monkeypatch, capsys):
    """Each name reaches the loader as its data/ file (the loader is stopped there, so nothing runs)."""
    main, args = _cli(cli, tmp_path)
    seen = []

    def load(path=None, expected=None):
        seen.append(ckpt.tensors_path(path))
        raise CheckpointError(f"{path}: stopped here")

    monkeypatch.setattr(ckpt, "load_policy", load)
    for name in ckpt.SHIPPED_POLICIES:
        assert main([*args, "--policy", name]) == 2
    assert seen == [ckpt.named_policy_path(n) for n in ckpt.SHIPPED_POLICIES]
    assert all(path.is_file() for path in seen)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == len(ckpt.SHIPPED_POLICIES) and all(line.startswith(f"{cli}: ") for line in err), err


def _sidecar_with(tmp_path, where: str, key: str, value):
    """A valid command policy whose sidecar's contract[where][key] is set to `value`."""
    contract = ckpt.policy_contract(EnvConfig(**COMMAND_ENV), "tuned")
    path = ckpt.save_policy(DQNAgent(61, 9, SMALL, seed=0), tmp_path / "odd.safetensors", contract)
    side = ckpt.sidecar_path(path)
    meta = json.loads(side.read_text())
    meta["contract"][where][key] = value
    side.write_text(json.dumps(meta))
    return path


@pytest.mark.parametrize("where", ["actions", "trot", "steering"])
def test_an_unknown_key_in_a_sidecar_is_a_checkpoint_error_naming_it(where, tmp_path):
    path = _sidecar_with(tmp_path, where, "bogus_gain", 1.0)
    with pytest.raises(CheckpointError, match=rf"contract {where} has unknown key 'bogus_gain'"):
        ckpt.load_policy(path)


@pytest.mark.parametrize("where, key, value, words", [
    ("actions", "max_stride_change_m", -1.0, "contract actions: action-set values must be finite and >= 0"),
    ("steering", "turn_gait", "gallop", "turn_gait must be one of"),
    ("steering", "stride_correction_m", "far", "contract steering"),
])
def test_a_bad_value_in_a_sidecar_is_a_checkpoint_error(where, key, value, words, tmp_path):
    with pytest.raises(CheckpointError, match=words):
        ckpt.load_policy(_sidecar_with(tmp_path, where, key, value))


def test_a_contract_of_the_wrong_shape_is_a_checkpoint_error():
    good = ckpt.policy_contract(EnvConfig(**COMMAND_ENV)).to_json()
    for bad, words in (([], "contract must be a JSON object"), ({**good, "actions": [1, 2]}, "contract actions must be"),
                       ({**good, "trot": 2.0}, "contract trot must be"), ({**good, "steering": 3}, "contract steering must be")):
        with pytest.raises(CheckpointError, match=words):
            PolicyContract.from_json(bad)


def test_a_null_actions_or_trot_is_refused_when_no_contract_is_expected(tmp_path):
    for where in ("actions", "trot"):
        path = _sidecar_with(tmp_path, where, "stride_m", 0.1)
        meta = json.loads(ckpt.sidecar_path(path).read_text())
        meta["contract"][where] = None
        ckpt.sidecar_path(path).write_text(json.dumps(meta))
        with pytest.raises(CheckpointError, match=rf"odd.safetensors: contract {where} must be a JSON object, got null"):
            ckpt.load_policy(path)


@pytest.mark.parametrize("cli", CLIS)
def test_the_commands_turn_a_bad_sidecar_into_one_line_and_exit_2(cli, tmp_path, capsys):
    main, args = _cli(cli, tmp_path)
    path = _sidecar_with(tmp_path, "actions", "bogus_gain", 1.0)
    assert main([*args, "--policy", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"{cli}: {path}: contract actions has unknown key 'bogus_gain' (not a field of ActionSetConfig)\n"
    assert "Traceback" not in captured.out


@pytest.mark.starts_nodes
def test_the_decision_node_refuses_a_bad_sidecar_as_a_bad_parameter(tmp_path):
    """run_node turns a ValueError into exit 2 (run_dog.sh does not restart it); a TypeError would be exit 1."""
    from test_ros_harness import InProcessDog

    path = _sidecar_with(tmp_path, "steering", "bogus_gain", 1.0)
    with pytest.raises(CheckpointError, match="contract steering has unknown key 'bogus_gain'"):
        InProcessDog(decision={"policy": str(path)}, nodes=("decision",), probe=False)


@pytest.fixture(scope="module")
def exported_command(tmp_path_factory):
    """dog-export --policy command: the shipped command policy by its name."""
    from dog_learning.export import main

    out = tmp_path_factory.mktemp("export") / "command.onnx"
    assert main(["--policy", "command", "--out", str(out)]) == 0
    return out


def test_the_exported_command_policy_describes_all_its_inputs(exported_command):
    from dqn_decision.onnx_policy import contract_path

    doc = json.loads(contract_path(exported_command).read_text())
    assert doc["source"] == str(ckpt.named_policy_path("command"))
    layout = doc["observation_layout"]
    assert doc["input"]["shape"] == ["batch", 61] and sum(b["size"] for b in layout) == 61 == observation_size("command")
    assert layout == observation_layout("command")
    assert [b["start"] for b in layout] == [sum(b["size"] for b in layout[:i]) for i in range(len(layout))]
    assert [b["name"] for b in layout[-3:]] == ["command_forward", "command_yaw_rate", "heading_error"]
    policy = ckpt.load_policy(exported_command)
    assert policy.contract == ckpt.load_policy(ckpt.named_policy_path("command")).contract


def test_the_exported_command_policy_labels_its_actions_with_its_own_steering(exported_command):
    from dqn_decision.onnx_policy import contract_path

    doc = json.loads(contract_path(exported_command).read_text())
    steering = SteeringConfig(**doc["contract"]["steering"])
    assert steering.turn_gait == "bound", "the shipped command policy turns with the bound; the default steering trots"
    table = doc["action_table"]
    assert len(table) == 9 == doc["output"]["shape"][1]
    for row in table:
        stride, turn = row["index"] // 3 - 1, row["index"] % 3 - 1
        assert (row["stride_correction"], row["turn_correction"]) == (stride, turn)
        assert row["stride_correction_m"] == pytest.approx(stride * steering.stride_correction_m)
        assert row["turn_correction_m"] == pytest.approx(turn * steering.turn_correction_m)
        assert row["bound_turn_correction_m"] == pytest.approx(turn * steering.bound_turn_correction_m)


def test_the_action_table_follows_a_policys_own_steering_settings():
    from dqn_decision.onnx_policy import contract_document

    own = SteeringConfig(stride_correction_m=0.02, turn_correction_m=0.01)
    doc = contract_document(ckpt.policy_contract(EnvConfig(**COMMAND_ENV, steering=own)), b"", "p.onnx", "here")
    assert [(r["stride_correction_m"], r["turn_correction_m"]) for r in doc["action_table"]][0] == (-0.02, -0.01)
    assert "bound_turn_correction_m" not in doc["action_table"][0], "a trot-turning policy has no bound correction"


def test_dog_export_refuses_a_network_that_does_not_fit_its_observation(tmp_path, capsys):
    """A command policy whose contract claims 24 inputs (the network has 24) although its observation has 61."""
    from dog_learning.export import main

    contract = dataclasses.replace(ckpt.policy_contract(EnvConfig(**COMMAND_ENV)), observation_size=24)
    path = ckpt.save_policy(DQNAgent(24, 9, SMALL, seed=0), tmp_path / "short.safetensors", contract)
    out = tmp_path / "out" / "short.onnx"
    assert main(["--policy", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"dog-export: {path}: the network takes 24 inputs, its contract says observation_size 24 and "
                   "observation 'command' (robot 'bionic_dog') has 61; not exported\n")
    assert not (tmp_path / "out").exists(), "nothing written"
