"""A user's robot: an MJCF model plus a small YAML spec file naming its legs, joints, sites and tuned defaults."""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from pathlib import Path

from .spec import LegSpec, RobotSpec

_TUPLES = ("torque_limit_nm", "kp_range_nm_per_rad", "kd_range_nms_per_rad", "torque_range_nm", "stride_band_m", "payload_kg",
           "paper_joint_names")


@lru_cache(maxsize=None)
def load_spec_file(path: Path) -> RobotSpec:
    """The RobotSpec of a YAML spec file (`model:` is relative to the file); ValueError naming what is wrong."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: unreadable robot spec ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a robot spec is a YAML mapping")
    fields = {f.name for f in dataclasses.fields(RobotSpec)} - {"model_file", "legs"}
    unknown = set(data) - fields - {"model", "legs"}
    if unknown:
        raise ValueError(f"{path}: unknown robot spec keys {sorted(unknown)}; known: {sorted(fields | {'model', 'legs'})}")
    for key in ("name", "model", "legs"):
        if key not in data:
            raise ValueError(f"{path}: the robot spec lacks {key!r}")
    legs = data["legs"]
    if not isinstance(legs, list) or not all(isinstance(leg, dict) for leg in legs):
        raise ValueError(f"{path}: legs must be a list of mappings (name, left, front, joints, foot_site, foot_geom)")
    leg_fields = {f.name for f in dataclasses.fields(LegSpec)}
    try:
        parsed_legs = []
        for leg in legs:
            if set(leg) != leg_fields:
                raise ValueError(f"each leg needs exactly {sorted(leg_fields)}, got {sorted(leg)}")
            joints = leg["joints"]
            if not (isinstance(joints, list) and len(joints) == 3 and all(isinstance(j, str) for j in joints)):
                raise ValueError(f"leg {leg['name']!r}: joints must be three names")
            parsed_legs.append(LegSpec(name=str(leg["name"]), left=bool(leg["left"]), front=bool(leg["front"]),
                                       joints=tuple(joints), foot_site=str(leg["foot_site"]), foot_geom=str(leg["foot_geom"])))
        values = {k: (tuple(v) if k in _TUPLES and isinstance(v, list) else v) for k, v in data.items()
                  if k not in ("model", "legs")}
        model = (Path(path).parent / str(data["model"])).resolve()
        if not model.is_file():
            raise ValueError(f"model file {model} does not exist")
        spec = RobotSpec(model_file=model, legs=tuple(parsed_legs), **values)
        spec.geometry, spec.kinematics  # noqa: B018  (reads and checks the model now, not at first use)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return spec
