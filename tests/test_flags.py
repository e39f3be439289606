"""Command-line flags from dataclasses (dog_common.flags), through dog-train's and dog-urdf's parsers."""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

import pytest

from dog_common.flags import add_dataclass_flags, format_config, overrides_from_args
from dog_learning.agent import DQNConfig
from dog_learning.train import TrainConfig, build_parser
from sim_bridge.urdf import UrdfConfig
from sim_bridge.urdf import main as dog_urdf


@dataclass(frozen=True)
class Limits:
    """Flags of an optional number, a skipped field and an undocumented one."""

    bag: str = "in.bag"
    """Input bag."""
    limit_nm: float | None = None
    """Torque limit (N·m)."""
    count: int = 3


def _help(parser: argparse.ArgumentParser) -> str:
    return " ".join(parser.format_help().split())


def test_dog_train_flags_parse_to_the_run_settings_with_their_defaults():
    args = build_parser().parse_args(["--seed", "3", "--phase-rates", "1.0", "1.25", "--randomize", "friction",
                                      "latency", "--curriculum", "--no-progress"])
    config = TrainConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)})
    assert config == TrainConfig(seed=3, phase_rates=[1.0, 1.25], randomize=["friction", "latency"], curriculum=True,
                                 progress=False)
    args = build_parser().parse_args([])
    assert TrainConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)}) == TrainConfig()
    assert args.curriculum is False and args.progress is True and args.phase_rates == ()


def test_dog_train_hyperparameter_flags_override_only_what_is_given():
    args = build_parser().parse_args(["--learning-rate", "0.01", "--hidden-sizes", "64", "32", "--no-double-dqn"])
    assert overrides_from_args(args, DQNConfig) == {"learning_rate": 0.01, "hidden_sizes": (64, 32),
                                                    "double_dqn": False}
    assert overrides_from_args(build_parser().parse_args([]), DQNConfig) == {}
    assert overrides_from_args(argparse.Namespace(seed=3, out=None), TrainConfig) == {"seed": 3}


def test_dog_train_help_groups_the_flags_and_shows_each_fields_docstring():
    text = _help(build_parser())
    assert "run: --preset PRESET Hyperparameter preset:" in text
    assert ("--seed SEED Seed of the network initialisation, exploration, replay sampling and episode resets. "
            "(default: 0)") in text
    assert "--curriculum, --no-curriculum Terrain curriculum (dog_learning.curriculum):" in text
    assert "one down after a fall. (default: False)" in text
    assert "hyperparameters (override the preset's): --observation OBSERVATION Observation the network reads" in text
    assert "--learning-rate LEARNING_RATE Adam step size. --gamma" in text
    assert "--phase-rates PHASE_RATES [PHASE_RATES ...] phase_stride actions:" in text


def test_flags_without_a_group_optional_skipped_and_undocumented(capsys):
    parser = argparse.ArgumentParser(prog="tool")
    add_dataclass_flags(parser, Limits, skip=("bag",))
    assert "exit\n  --limit-nm LIMIT_NM" in parser.format_help(), "listed with the options, not in a group of their own"
    text = _help(parser)
    assert text.endswith("options: -h, --help show this help message and exit --limit-nm LIMIT_NM Torque limit (N·m). "
                         "(default: None) --count COUNT (default: 3)")
    assert vars(parser.parse_args(["--limit-nm", "2.5", "--count", "4"])) == {"limit_nm": 2.5, "count": 4}
    with pytest.raises(SystemExit):
        parser.parse_args(["--bag", "x.bag"])
    capsys.readouterr()
    assert dog_urdf(["--robot", "go7"]) == 2
    assert capsys.readouterr().err.startswith("dog-urdf: unknown robot 'go7'")


def test_format_config_lines_up_the_values():
    assert format_config(UrdfConfig(toe_suffix="_foot")) == (
        "  robot                      = 'bionic_dog'\n"
        "  base_link                  = 'base_link'\n"
        "  imu_link                   = 'imu_link'\n"
        "  toe_suffix                 = '_foot'\n"
        "  joint_velocity_limit_radps = 30.0")


def test_dog_train_help_names_the_command():
    import dog_learning.train as train_module

    text = " ".join(build_parser().format_help().split())
    assert text.startswith("usage: dog-train [-h] ") and " ".join(train_module.__doc__.split()) in text
