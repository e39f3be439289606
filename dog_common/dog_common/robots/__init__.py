"""The robot registry: one folder per robot (its MJCF and its RobotSpec), or a user's MJCF + YAML spec file."""

from __future__ import annotations

from pathlib import Path

from . import bionic_dog, go1, go2
from .spec import LEG_LAYOUTS, NUM_JOINTS, NUM_LEGS, LegKinematics, LegSpec, RobotGeometry, RobotSpec  # noqa: F401

ROBOTS: dict[str, RobotSpec] = {
    bionic_dog.SPEC.name: bionic_dog.SPEC,
    go1.SPEC.name: go1.SPEC,
    go2.SPEC.name: go2.SPEC,
}
"""Bundled robots by name."""

DEFAULT_ROBOT = bionic_dog.SPEC.name
"""The paper's dog."""

BIONIC_DOG = bionic_dog.SPEC
"""The default robot's spec."""


def get_robot(name: str | RobotSpec = DEFAULT_ROBOT) -> RobotSpec:
    """The spec of a bundled robot by name, or of a spec file (YAML, beside its MJCF); ValueError otherwise."""
    if isinstance(name, RobotSpec):
        return name
    if name in ROBOTS:
        return ROBOTS[name]
    if str(name).endswith((".yaml", ".yml")):
        from .custom import load_spec_file

        return load_spec_file(Path(name).resolve())
    raise ValueError(f"unknown robot {name!r}: one of {tuple(ROBOTS)} or a spec file (.yaml)")

