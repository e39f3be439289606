"""The nodes' ROS parameters from dataclasses (dog_common.params): specs, value checks, step stamps, latency stats."""

# No `from __future__ import annotations` here: the dataclass below keeps its annotations as live types, the way
# a module without that import declares them.

import dataclasses
import json
from dataclasses import dataclass

import pytest

from dog_common.params import (LatencyLog, ParamSpec, check_choice, check_positive, dataclass_from_values,
                               decision_steps, markdown_table, specs_from_dataclass, stamp_to_step, step_to_stamp,
                               write_stats)
from joint_executor.node_config import ExecutorNodeConfig
from joint_executor.pd import PDGains
from sim_bridge.node_config import SimNodeConfig


@dataclass(frozen=True)
class Inner:
    """A group of settings inside another."""

    depth_m: float = 1.0


@dataclass(frozen=True)
class Outer:
    """Settings with a nested group, a tuple, a per-joint value and a field without a docstring."""

    name: str = "dog"
    """Robot name."""
    inner: Inner = dataclasses.field(default_factory=Inner)
    """Nested settings (not a parameter)."""
    offsets_m: tuple = (0.1, 0.2)
    """Offsets (m)."""
    gain: float | tuple[float, ...] = 2.0
    """One gain or one per joint."""
    undocumented: int = 3


def test_each_field_becomes_a_parameter_named_and_described_from_its_dataclass():
    specs = specs_from_dataclass(ExecutorNodeConfig, prefix="je.", live=("hold_after_s",))
    assert [s.name for s in specs] == ["je." + f.name for f in dataclasses.fields(ExecutorNodeConfig)]
    by_name = {s.name: s for s in specs}
    assert by_name["je.mode"] == ParamSpec("je.mode", "lockstep", by_name["je.mode"].description, True, "mode", False)
    assert by_name["je.mode"].description.startswith("lockstep: at each decision boundary wait (up to")
    assert by_name["je.hold_after_s"].read_only is False
    assert by_name["je.max_target_age_steps"].default == 30
    assert not any(s.scalar_or_list for s in specs)
    assert all(not s.read_only for s in specs_from_dataclass(ExecutorNodeConfig, read_only=False))


def test_a_parameter_subset_an_instances_values_and_what_is_left_out():
    specs = specs_from_dataclass(ExecutorNodeConfig, fields=("hold_after_s", "executor"),
                                 instance=ExecutorNodeConfig(executor="single"))
    assert [(s.name, s.default) for s in specs] == [("hold_after_s", 0.1), ("executor", "single")]
    specs = specs_from_dataclass(Outer)
    assert [(s.name, s.default, s.description, s.scalar_or_list) for s in specs] == [
        ("name", "dog", "Robot name.", False),
        ("offsets_m", [0.1, 0.2], "Offsets (m).", False),
        ("gain", 2.0, "One gain or one per joint.", True),
        ("undocumented", 3, "undocumented", False),
    ]
    assert all(s.scalar_or_list for s in specs_from_dataclass(PDGains))


def test_parameter_values_are_converted_to_the_fields_types_or_refused_with_the_parameter_named():
    config = dataclass_from_values(SimNodeConfig, {"sim.seed": 7, "sim.realtime_factor": 2, "sim.auto_reset": False,
                                                   "sim.mode": "realtime", "other": 1}, prefix="sim.")
    assert (config.seed, config.realtime_factor, config.auto_reset, config.mode) == (7, 2.0, False, "realtime")
    assert type(config.realtime_factor) is float and type(config.seed) is int
    for key, value, reason in [("auto_reset", 1, "expected true or false, got 1"),
                               ("seed", True, "expected an integer, got True"),
                               ("seed", 7.0, "expected an integer, got 7.0"),
                               ("realtime_factor", True, "expected a number, got True"),
                               ("realtime_factor", "2", "expected a number, got '2'")]:
        with pytest.raises(ValueError) as info:
            dataclass_from_values(SimNodeConfig, {"sim." + key: value}, prefix="sim.")
        assert str(info.value) == f"parameter sim.{key}: {reason}"
    gains = dataclass_from_values(PDGains, {"kp_nm_per_rad": [1, 2.5] + [3] * 10, "kd_nms_per_rad": 4})
    assert gains.kp_nm_per_rad == (1.0, 2.5) + (3.0,) * 10 and gains.kd_nms_per_rad == 4.0
    refused = r"^parameter kd_nms_per_rad: expected a number or a list of numbers, got 'x'$"
    with pytest.raises(ValueError, match=refused):
        dataclass_from_values(PDGains, {"kd_nms_per_rad": [1, "x"]})
    assert dataclass_from_values(Outer, {"offsets_m": [0.5]}).offsets_m == (0.5,)
    assert dataclass_from_values(ExecutorNodeConfig, {}, base=ExecutorNodeConfig(mode="realtime")).mode == "realtime"


def test_a_refused_value_names_its_parameter_and_values_refused_only_together_name_the_group():
    with pytest.raises(ValueError) as info:
        dataclass_from_values(ExecutorNodeConfig, {"je.mode": "fast", "je.hold_after_s": 0.1}, prefix="je.")
    assert str(info.value) == "parameter je.mode: mode must be one of ('lockstep', 'realtime'), got 'fast'"
    # Each alone is valid (45 < 50 steps of the default hold, 30 < 40 steps of a 0.08 s hold); together they are not.
    dataclass_from_values(ExecutorNodeConfig, {"max_target_age_steps": 45})
    dataclass_from_values(ExecutorNodeConfig, {"hold_after_s": 0.08})
    with pytest.raises(ValueError) as info:
        dataclass_from_values(ExecutorNodeConfig, {"je.max_target_age_steps": 45, "je.hold_after_s": 0.08},
                              prefix="je.")
    assert str(info.value) == ("parameters ['je.hold_after_s', 'je.max_target_age_steps'] (together): "
                               "max_target_age_steps must be 0 (off) or at least one decision period (25 steps) and "
                               "fewer than hold_after_s (40 steps), got 45")


def test_choice_and_positivity_checks_and_their_messages():
    check_choice("mode", "realtime", ("lockstep", "realtime"))
    check_choice("robot", "a", {"a": 1, "b": 2})
    with pytest.raises(ValueError) as info:
        check_choice("robot", "c", {"a": 1, "b": 2})
    assert str(info.value) == "robot must be one of ('a', 'b'), got 'c'"
    check_positive("x", 1e-12)
    check_positive("x", 0.0, allow_zero=True)
    for value, allow_zero, sign in [(0.0, False, ">"), (-1e-12, True, ">="), (float("inf"), False, ">"),
                                    (float("nan"), True, ">=")]:
        with pytest.raises(ValueError) as info:
            check_positive("period_s", value, allow_zero=allow_zero)
        assert str(info.value) == f"period_s must be a finite number {sign} 0, got {value!r}"


def test_decision_periods_must_be_whole_numbers_of_physics_steps():
    assert decision_steps(0.05) == 25
    assert decision_steps(0.002) == 1
    assert decision_steps(0.05 + 5e-10) == 25
    assert decision_steps(0.03, physics_dt_s=0.01) == 3
    for period in (0.0, 0.0009, 0.051, 0.05 + 3e-9):
        with pytest.raises(ValueError) as info:
            decision_steps(period)
        assert str(info.value) == f"decision_period_s={period} is not a multiple of the physics step 0.002"


def test_step_stamps_are_whole_seconds_and_nanoseconds_and_round_trip():
    assert step_to_stamp(1234) == (2, 468_000_000)
    assert all(type(v) is int for v in step_to_stamp(1234))
    assert step_to_stamp(3, physics_dt_ns=1_000_000_000) == (3, 0)
    assert stamp_to_step(2, 468_000_000) == 1234
    assert stamp_to_step(2, 468_000_001) == 1234
    assert stamp_to_step(3, 0, physics_dt_ns=500_000_000) == 6
    assert all(stamp_to_step(*step_to_stamp(n)) == n for n in (0, 1, 499_999_999, 500_000_001))


def test_the_parameter_table_of_the_docs():
    specs = [ParamSpec("mode", "lockstep", "How it runs.", read_only=True),
             ParamSpec("gain", [1.0], "Gain.", read_only=False)]
    assert markdown_table(specs) == ("| parameter | default | description |\n|---|---|---|\n"
                                     "| `mode` | `'lockstep'` | How it runs. |\n"
                                     "| `gain` | `[1.0]` | Gain. (changeable at run time) |")


def test_latency_percentiles_in_milliseconds_over_the_last_samples():
    assert LatencyLog().summary() == {"count": 0}
    log = LatencyLog(capacity=4)
    for seconds in (0.100, 0.001, 0.002, 0.003, 0.004, 0.010):  # the first two are pushed out
        log.add(seconds)
    summary = log.summary()
    assert summary == pytest.approx({"count": 6, "p50_ms": 3.5, "p99_ms": 9.82, "max_ms": 10.0}, rel=1e-12)
    assert type(summary["count"]) is int
    log = LatencyLog()
    log.add(0.009)
    for _ in range(20_000):
        log.add(0.001)
    assert log.summary()["max_ms"] == pytest.approx(1.0), "20,000 samples are kept"


def test_statistics_files_are_indented_json_in_new_folders(tmp_path):
    write_stats("", {"a": 1})
    path = tmp_path / "runs" / "one" / "stats.json"
    write_stats(str(path), {"a": 1, "b": [2]})
    assert path.read_text() == json.dumps({"a": 1, "b": [2]}, indent=2) + "\n"
    write_stats(str(path.with_name("again.json")), {"c": 3})
    assert json.loads(path.with_name("again.json").read_text()) == {"c": 3}
    assert sorted(p.name for p in tmp_path.rglob("*.json")) == ["again.json", "stats.json"]
