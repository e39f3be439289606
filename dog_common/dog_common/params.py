"""ROS-free helpers shared by the three nodes: parameters generated from frozen dataclasses, and the step tags."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .fields import field_docs
from .robots import BIONIC_DOG

EXECUTORS = ("events", "single")
"""rclpy executors a node can be driven by (each through a spin_once loop)."""

TIMINGS = ("lockstep", "realtime")


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default (its type fixes the parameter type), description, whether fixed at start."""

    name: str
    default: object
    description: str
    read_only: bool = False
    field: str = ""
    """The dataclass field behind the parameter."""
    scalar_or_list: bool = False
    """The field takes one number or a list (e.g. per-joint gains): the parameter is dynamically typed."""


def _ros_default(value):
    """A dataclass default as a ROS parameter value (tuples become lists)."""
    if isinstance(value, tuple):
        return list(value)
    return value


def specs_from_dataclass(cls, prefix: str = "", fields: tuple[str, ...] | None = None, read_only: bool = True,
                         live: tuple[str, ...] = (), instance=None) -> list[ParamSpec]:
    """One ParamSpec per (scalar) field of `cls`, named prefix + field, described by the field's docstring.

    Fields in `live` may be changed while the node runs; the others are read-only unless read_only is False.
    """
    docs = field_docs(cls)
    source = instance if instance is not None else cls()
    specs = []
    for f in dataclasses.fields(cls):
        if fields is not None and f.name not in fields:
            continue
        value = getattr(source, f.name)
        if dataclasses.is_dataclass(value):
            continue
        description = docs.get(f.name, f.name)
        specs.append(ParamSpec(prefix + f.name, _ros_default(value), description, read_only and f.name not in live, f.name,
                               _scalar_or_list(f)))
    return specs


def _scalar_or_list(f: dataclasses.Field) -> bool:
    """Whether a dataclass field is annotated as a number or a tuple of numbers (`float | tuple[float, ...]`)."""
    text = f.type if isinstance(f.type, str) else repr(f.type)
    return "|" in text and "tuple" in text


def _number(value, what: str = "a number") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected {what}, got {value!r}")
    return float(value)


def _coerce(value, like, scalar_or_list: bool = False):
    """`value` (a ROS parameter value) converted to the type of the dataclass default `like`."""
    if scalar_or_list:
        if isinstance(value, (list, tuple)):
            return tuple(_number(v, "a number or a list of numbers") for v in value)
        return _number(value, "a number or a list of numbers")
    if isinstance(like, bool):
        if not isinstance(value, bool):
            raise ValueError(f"expected true or false, got {value!r}")
        return value
    if isinstance(like, float):
        return _number(value)
    if isinstance(like, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"expected an integer, got {value!r}")
        return int(value)
    if isinstance(like, tuple):
        return tuple(value)
    return value


def dataclass_from_values(cls, values: dict, prefix: str = "", base=None):
    """An instance of `cls` from {parameter name: value}; raises ValueError with the parameter named on bad input."""
    base = base if base is not None else cls()
    changes = {}
    for f in dataclasses.fields(cls):
        key = prefix + f.name
        if key in values:
            try:
                changes[f.name] = _coerce(values[key], getattr(base, f.name), _scalar_or_list(f))
            except ValueError as exc:
                raise ValueError(f"parameter {key}: {exc}") from None
    try:
        return dataclasses.replace(base, **changes)
    except (ValueError, TypeError) as exc:
        together = exc
    # Name the parameter that is refused on its own, not the whole group that was checked together.
    for name, value in changes.items():
        if getattr(base, name) == value:
            continue
        try:
            dataclasses.replace(base, **{name: value})
        except (ValueError, TypeError) as exc:
            raise ValueError(f"parameter {prefix + name}: {exc}") from None
    raise ValueError(f"parameters {sorted(prefix + k for k in changes)} (together): {together}") from None


def check_choice(name: str, value: str, choices) -> None:
    """Raise ValueError unless `value` is one of `choices` (a tuple, or a registry dict's keys)."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {tuple(choices)}, got {value!r}")


def check_positive(name: str, value: float, allow_zero: bool = False) -> None:
    """Raise ValueError unless `value` is finite and > 0 (or >= 0)."""
    if not (math.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")


def step_to_stamp(step: int, physics_dt_ns: int = BIONIC_DOG.physics_dt_ns) -> tuple[int, int]:
    """(sec, nanosec) of the header stamp of the state at physics step `step` of the episode."""
    total_ns = step * physics_dt_ns
    return total_ns // 1_000_000_000, total_ns % 1_000_000_000


def stamp_to_step(sec: int, nanosec: int, physics_dt_ns: int = BIONIC_DOG.physics_dt_ns) -> int:
    """The episode's physics step of a header stamp written by step_to_stamp."""
    return round((sec * 1_000_000_000 + nanosec) / physics_dt_ns)


def decision_steps(decision_period_s: float, physics_dt_s: float = BIONIC_DOG.physics_dt_s) -> int:
    """Physics steps per decision period; the period must be a whole number of physics steps."""
    n = round(decision_period_s / physics_dt_s)
    if n < 1 or abs(n * physics_dt_s - decision_period_s) > 1e-9:
        raise ValueError(f"decision_period_s={decision_period_s} is not a multiple of the physics step {physics_dt_s}")
    return n


def markdown_table(specs: list[ParamSpec]) -> str:
    """The parameters as a markdown table (name, default, description)."""
    rows = ["| parameter | default | description |", "|---|---|---|"]
    for s in specs:
        rows.append(f"| `{s.name}` | `{s.default!r}` | {s.description}{'' if s.read_only else ' (changeable at run time)'} |")
    return "\n".join(rows)


class LatencyLog:
    """The last `capacity` samples of a duration (s), for percentiles in the benchmark's statistics files."""

    def __init__(self, capacity: int = 20000) -> None:
        import numpy as np

        self._values = np.zeros(capacity)
        self._count = 0

    def add(self, seconds: float) -> None:
        self._values[self._count % len(self._values)] = seconds
        self._count += 1

    def summary(self) -> dict:
        """count, p50, p99 and max in milliseconds."""
        import numpy as np

        values = self._values[: min(self._count, len(self._values))]
        if values.size == 0:
            return {"count": 0}
        p50, p99 = np.percentile(values, [50, 99])
        return {"count": int(self._count), "p50_ms": float(p50 * 1e3), "p99_ms": float(p99 * 1e3), "max_ms": float(values.max() * 1e3)}


def write_stats(path: str, stats: dict) -> None:
    """Write `stats` as JSON to `path` (nothing when path is empty)."""
    if not path:
        return
    import json
    from pathlib import Path

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(stats, indent=2) + "\n")
