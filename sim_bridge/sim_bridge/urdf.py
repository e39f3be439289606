"""URDF robot description generated from the MJCF model: links, joints, limits, masses, inertias and shapes."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dog_common.flags import add_dataclass_flags
from dog_common.robots import DEFAULT_ROBOT, RobotSpec, get_robot


@dataclass(frozen=True)
class UrdfConfig:
    """How the MJCF maps to a URDF."""

    robot: str = DEFAULT_ROBOT
    """Robot whose model is described: a name in dog_common.robots.ROBOTS or a robot spec file (.yaml)."""
    base_link: str = "base_link"
    """Root link (the odometry's child frame), fixed to the torso body's frame."""
    imu_link: str = "imu_link"
    """Link at the IMU site (the IMU messages' frame_id)."""
    toe_suffix: str = "_toe"
    """Each foot site becomes a link named leg + this suffix, at the toe-sphere centre."""
    joint_velocity_limit_radps: float = 30.0
    """URDF requires a speed limit for revolute joints; the MJCF has none, so this one is stated here."""


class UrdfError(ValueError):
    """The MJCF uses something this generator cannot express in a URDF."""


def _fmt(values, digits: int = 9) -> str:
    return " ".join(f"{float(v):.{digits}g}" for v in values)


def quat_to_rpy(wxyz) -> tuple[float, float, float]:
    """URDF's fixed-axis roll, pitch, yaw (R = Rz·Ry·Rx) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in wxyz)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def _origin(parent: ET.Element, pos, quat) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(pos), rpy=_fmt(quat_to_rpy(quat)))


def _shape(parent: ET.Element, model, g: int) -> bool:
    """A URDF geometry element for geom `g`; False when the geom has no URDF shape (a plane)."""
    import mujoco

    kind, size = int(model.geom_type[g]), model.geom_size[g]
    geometry = ET.Element("geometry")
    if kind == int(mujoco.mjtGeom.mjGEOM_BOX):
        ET.SubElement(geometry, "box", size=_fmt(2 * size))
    elif kind == int(mujoco.mjtGeom.mjGEOM_SPHERE):
        ET.SubElement(geometry, "sphere", radius=_fmt(size[:1]))
    elif kind in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
        # URDF has no capsule: its cylinder part (the end caps are the neighbouring spheres and links).
        ET.SubElement(geometry, "cylinder", radius=_fmt(size[:1]), length=_fmt([2 * size[1]]))
    else:
        return False
    parent.append(geometry)
    return True


def urdf_from_model(model, config: UrdfConfig = UrdfConfig(), robot: RobotSpec | None = None) -> str:
    """URDF text of a compiled MuJoCo model of `robot` (default: config.robot) with one free-floating tree of hinge joints."""
    robot = robot or get_robot(config.robot)
    toe_links = {leg.foot_site: leg.name + config.toe_suffix for leg in robot.legs}
    root = ET.Element("robot", name=_model_name(model))
    ET.SubElement(root, "link", name=config.base_link)
    colours: dict[str, str] = {}
    for b in range(1, model.nbody):
        body = model.body(b)
        link = ET.SubElement(root, "link", name=body.name)
        inertial = ET.SubElement(link, "inertial")
        _origin(inertial, model.body_ipos[b], model.body_iquat[b])
        ET.SubElement(inertial, "mass", value=_fmt([model.body_mass[b]]))
        ixx, iyy, izz = model.body_inertia[b]
        ET.SubElement(inertial, "inertia", ixx=_fmt([ixx]), ixy="0", ixz="0", iyy=_fmt([iyy]), iyz="0", izz=_fmt([izz]))
        for g in range(model.body_geomadr[b], model.body_geomadr[b] + model.body_geomnum[b]):
            rgba = _fmt(model.geom_rgba[g], 4)  # float32 colours
            material = colours.setdefault(rgba, f"colour{len(colours)}")
            for tag in ("visual", "collision"):
                element = ET.Element(tag)
                _origin(element, model.geom_pos[g], model.geom_quat[g])
                if not _shape(element, model, g):
                    break
                if tag == "visual":
                    mat = ET.SubElement(element, "material", name=material)
                    ET.SubElement(mat, "color", rgba=rgba)
                link.append(element)
        _body_joint(root, model, b, config)
    for s in range(model.nsite):
        site = model.site(s)
        if site.name == robot.imu_site:
            child = config.imu_link
        elif site.name in toe_links:
            child = toe_links[site.name]
        else:
            continue
        ET.SubElement(root, "link", name=child)
        joint = ET.SubElement(root, "joint", name=f"{child}_joint", type="fixed")
        ET.SubElement(joint, "parent", link=model.body(model.site_bodyid[s]).name)
        ET.SubElement(joint, "child", link=child)
        _origin(joint, model.site_pos[s], model.site_quat[s])
    ET.indent(root)
    return '<?xml version="1.0"?>\n<!-- Generated from the MJCF model by sim_bridge.urdf (dog-urdf); do not edit. -->\n' + \
        ET.tostring(root, encoding="unicode") + "\n"


def _model_name(model) -> str:
    return model.names[:model.names.index(b"\0")].decode() or "robot"


def _body_joint(root: ET.Element, model, b: int, config: UrdfConfig) -> None:
    """The URDF joint that attaches body `b` to its parent (the free joint's body hangs from the base link)."""
    import mujoco

    parent = model.body_parentid[b]
    joints = range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])
    kinds = [int(model.jnt_type[j]) for j in joints]
    body = model.body(b).name
    if parent == 0:
        if kinds not in ([], [int(mujoco.mjtJoint.mjJNT_FREE)]):
            raise UrdfError(f"body {body!r} on the world must be free or fixed")
        joint = ET.SubElement(root, "joint", name=f"{config.base_link}_to_{body}", type="fixed")
        ET.SubElement(joint, "parent", link=config.base_link)
        ET.SubElement(joint, "child", link=body)
        _origin(joint, (0, 0, 0), (1, 0, 0, 0))
        return
    if len(kinds) > 1 or any(k != int(mujoco.mjtJoint.mjJNT_HINGE) for k in kinds):
        raise UrdfError(f"body {body!r}: only one hinge joint per body maps to a URDF joint")
    if kinds and np.any(model.jnt_pos[joints[0]] != 0):
        raise UrdfError(f"joint {model.joint(joints[0]).name!r}: the joint must sit at its body's origin")
    if not kinds:
        joint = ET.SubElement(root, "joint", name=f"{model.body(parent).name}_to_{body}", type="fixed")
    else:
        j = joints[0]
        joint = ET.SubElement(root, "joint", name=model.joint(j).name, type="revolute")
    ET.SubElement(joint, "parent", link=model.body(parent).name)
    ET.SubElement(joint, "child", link=body)
    _origin(joint, model.body_pos[b], model.body_quat[b])
    if kinds:
        ET.SubElement(joint, "axis", xyz=_fmt(model.jnt_axis[j]))
        lower, upper = model.jnt_range[j] if model.jnt_limited[j] else (-math.pi, math.pi)
        ET.SubElement(joint, "limit", lower=_fmt([lower]), upper=_fmt([upper]), effort=_fmt([_effort_limit_nm(model, j)]),
                      velocity=_fmt([config.joint_velocity_limit_radps]))
        ET.SubElement(joint, "dynamics", damping=_fmt([model.dof_damping[model.jnt_dofadr[j]]]),
                      friction=_fmt([model.dof_frictionloss[model.jnt_dofadr[j]]]))


def _effort_limit_nm(model, j: int) -> float:
    """The largest torque the actuators on joint `j` can apply (control range × gear)."""
    import mujoco

    limit = 0.0
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT) and model.actuator_trnid[a, 0] == j:
            limit += float(np.max(np.abs(model.actuator_ctrlrange[a])) * abs(model.actuator_gear[a, 0]))
    return limit


def robot_description(config: UrdfConfig = UrdfConfig(), model_file: str | None = None) -> str:
    """URDF text of the robot's model (or of `model_file`, with the robot's names)."""
    import mujoco

    robot = get_robot(config.robot)
    return urdf_from_model(mujoco.MjModel.from_xml_path(str(model_file or robot.model_file)), config, robot)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dog-urdf", description="Write the dog's URDF, generated from its MJCF model.")
    parser.add_argument("-o", "--output", default="-", help="URDF file to write ('-' = standard output)")
    parser.add_argument("--model", default="", help="MJCF file (default: the robot's model)")
    add_dataclass_flags(parser, UrdfConfig)
    args = parser.parse_args(argv)
    config = UrdfConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(UrdfConfig)})
    try:
        text = robot_description(config, args.model or None)
    except (ValueError, OSError) as exc:
        print(f"dog-urdf: {exc}", file=sys.stderr)
        return 2
    if args.output == "-":
        sys.stdout.write(text)
    else:
        Path(args.output).write_text(text)
        print(f"dog-urdf: wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
