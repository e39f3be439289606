"""The dog as a Foxglove 3D scene: one primitive per MJCF geom (box, sphere, capsule, plane), posed by MuJoCo's kinematics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dog_common.robots import BIONIC_DOG, DEFAULT_ROBOT, RobotSpec, get_robot

DOG_ENTITY = "dog"
TERRAIN_ENTITY = "terrain"
PLANE_HALF_SIZE_M = 25.0
"""Half the side of the square drawn for an infinite MJCF plane."""
PLANE_THICKNESS_M = 0.002


@dataclass(frozen=True)
class Primitive:
    """One shape of the scene: cube, sphere or cylinder (axis z), its world pose, full extents and colour."""

    kind: str
    position_m: tuple[float, float, float]
    orientation_wxyz: tuple[float, float, float, float]
    size_m: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


def joint_positions(names, positions, robot: RobotSpec = BIONIC_DOG) -> np.ndarray:
    """The angles of a JointState's (names, positions) in the robot's joint order, matched by name (any order, extra
    joints ignored); ValueError for missing or repeated names, a length mismatch or a non-finite angle."""
    names, values = list(names), np.asarray(positions, dtype=np.float64).ravel()
    if len(names) != len(values):
        raise ValueError(f"{len(values)} positions for {len(names)} joint names")
    index = {}
    for i, name in enumerate(names):
        if name in index:
            raise ValueError(f"joint {name!r} named twice")
        index[name] = i
    missing = [n for n in robot.joint_names if n not in index]
    if missing:
        raise ValueError(f"joint states lack {missing}")
    q = values[[index[n] for n in robot.joint_names]]
    if not np.all(np.isfinite(q)):
        raise ValueError("a joint angle is not finite")
    return q


def odometry_pose(odom) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """(position, orientation wxyz) of a nav_msgs/Odometry; ValueError when not finite or not a rotation."""
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    position, wxyz = (float(p.x), float(p.y), float(p.z)), (float(q.w), float(q.x), float(q.y), float(q.z))
    if not all(np.isfinite(position + wxyz)):
        raise ValueError("the odometry pose is not finite")
    norm = float(np.linalg.norm(wxyz))
    if not 0.5 < norm < 1.5:
        raise ValueError(f"the odometry orientation has norm {norm:.3g}, not a rotation")
    return position, tuple(v / norm for v in wxyz)


def _floats(values) -> tuple:
    return tuple(float(v) for v in values)


def _quat(xmat) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(xmat, dtype=np.float64).ravel())
    return q


class DogScene:
    """Builds foxglove.messages.SceneUpdate of the dog (and the terrain) for a torso pose and joint angles."""

    def __init__(self, model_file: str | None = None, frame_id: str = "odom", robot: RobotSpec | str = DEFAULT_ROBOT) -> None:
        import mujoco

        self.robot = robot = get_robot(robot)
        self.model = mujoco.MjModel.from_xml_path(str(model_file or robot.model_file))
        self.data = mujoco.MjData(self.model)
        self.frame_id = frame_id
        kinds = mujoco.mjtGeom
        self._body_geoms = [g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] != 0]
        self._terrain_geoms = [g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] == 0
                               and int(self.model.geom_type[g]) in (int(kinds.mjGEOM_PLANE), int(kinds.mjGEOM_BOX))]
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.keyframe(robot.home_keyframe).id)
        mujoco.mj_kinematics(self.model, self.data)

    def set_state(self, torso_xyz_m, torso_wxyz, joint_positions_rad) -> None:
        """Pose the model: torso position and orientation in the world, joint angles in the robot's joint order."""
        import mujoco

        self.data.qpos[:3], self.data.qpos[3:7], self.data.qpos[7:] = torso_xyz_m, torso_wxyz, joint_positions_rad
        mujoco.mj_kinematics(self.model, self.data)

    def primitives(self, entity: str = DOG_ENTITY) -> list[Primitive]:
        """The shapes of `entity` (DOG_ENTITY or TERRAIN_ENTITY) where the current state puts them, in the world frame."""
        import mujoco

        kinds = mujoco.mjtGeom
        out = []
        for g in self._body_geoms if entity == DOG_ENTITY else self._terrain_geoms:
            kind, size = int(self.model.geom_type[g]), self.model.geom_size[g]
            pos, xmat = self.data.geom_xpos[g].copy(), self.data.geom_xmat[g].reshape(3, 3)
            quat, rgba = _floats(_quat(xmat)), _floats(self.model.geom_rgba[g])
            if kind == int(kinds.mjGEOM_BOX):
                out.append(Primitive("cube", _floats(pos), quat, _floats(2 * size), rgba))
            elif kind == int(kinds.mjGEOM_PLANE):
                half = (size[0] or PLANE_HALF_SIZE_M, size[1] or PLANE_HALF_SIZE_M)
                centre = pos - xmat[:, 2] * PLANE_THICKNESS_M / 2
                out.append(Primitive("cube", _floats(centre), quat, _floats((2 * half[0], 2 * half[1], PLANE_THICKNESS_M)), rgba))
            elif kind == int(kinds.mjGEOM_SPHERE):
                d = 2 * float(size[0])
                out.append(Primitive("sphere", _floats(pos), quat, (d, d, d), rgba))
            elif kind in (int(kinds.mjGEOM_CAPSULE), int(kinds.mjGEOM_CYLINDER)):
                d, length = 2 * float(size[0]), 2 * float(size[1])
                out.append(Primitive("cylinder", _floats(pos), quat, (d, d, length), rgba))
                if kind == int(kinds.mjGEOM_CAPSULE):
                    for end in (-1.0, 1.0):
                        out.append(Primitive("sphere", _floats(pos + end * size[1] * xmat[:, 2]), quat, (d, d, d), rgba))
        return out

    def link_transforms(self, base_link: str = "base_link", imu_link: str = "imu_link", toe_suffix: str = "_toe"):
        """(parent, child, translation m, rotation wxyz) of each URDF joint (sim_bridge.urdf) now, and frame_id → base link."""
        import mujoco

        m, d = self.model, self.data
        out = []
        for b in range(1, m.nbody):
            parent = m.body_parentid[b]
            if parent == 0:
                out.append((self.frame_id, base_link, _floats(d.xpos[b]), _floats(d.xquat[b])))
                out.append((base_link, m.body(b).name, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)))
                continue
            inverse, offset, rotation = np.zeros(4), np.zeros(3), np.zeros(4)
            mujoco.mju_negQuat(inverse, d.xquat[parent])
            mujoco.mju_rotVecQuat(offset, d.xpos[b] - d.xpos[parent], inverse)
            mujoco.mju_mulQuat(rotation, inverse, d.xquat[b])
            out.append((m.body(parent).name, m.body(b).name, _floats(offset), _floats(rotation)))
        toe_links = {leg.foot_site: leg.name + toe_suffix for leg in self.robot.legs}
        for site in range(m.nsite):
            name = m.site(site).name
            child = imu_link if name == self.robot.imu_site else toe_links.get(name)
            if child is not None:
                out.append((m.body(m.site_bodyid[site]).name, child, _floats(m.site_pos[site]), _floats(m.site_quat[site])))
        return out

    def frame_transforms(self, stamp_ns: int):
        """foxglove.messages.FrameTransforms of link_transforms(), so a URDF viewer can pose robot_description."""
        from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

        stamp = Timestamp(sec=int(stamp_ns // 1_000_000_000), nsec=int(stamp_ns % 1_000_000_000))
        return FrameTransforms(transforms=[
            FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                           translation=Vector3(x=t[0], y=t[1], z=t[2]), rotation=Quaternion(w=q[0], x=q[1], y=q[2], z=q[3]))
            for parent, child, t, q in self.link_transforms()])

    def update(self, stamp_ns: int, terrain: bool = False):
        """A SceneUpdate with the dog entity (and the terrain entity when `terrain`), in frame `frame_id`."""
        from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive, Pose, Quaternion, SceneEntity,
                                       SceneUpdate, SpherePrimitive, Timestamp, Vector3)

        stamp = Timestamp(sec=int(stamp_ns // 1_000_000_000), nsec=int(stamp_ns % 1_000_000_000))
        entities = []
        for name in (DOG_ENTITY, TERRAIN_ENTITY) if terrain else (DOG_ENTITY,):
            parts = {"cubes": [], "spheres": [], "cylinders": []}
            for p in self.primitives(name):
                (x, y, z), (w, qx, qy, qz), (sx, sy, sz), (r, g, b, a) = p.position_m, p.orientation_wxyz, p.size_m, p.rgba
                common = {"pose": Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(w=w, x=qx, y=qy, z=qz)),
                          "size": Vector3(x=sx, y=sy, z=sz), "color": Color(r=r, g=g, b=b, a=a)}
                if p.kind == "cube":
                    parts["cubes"].append(CubePrimitive(**common))
                elif p.kind == "sphere":
                    parts["spheres"].append(SpherePrimitive(**common))
                else:
                    parts["cylinders"].append(CylinderPrimitive(**common, bottom_scale=1.0, top_scale=1.0))
            entities.append(SceneEntity(timestamp=stamp, frame_id=self.frame_id, id=name, frame_locked=False, **parts))
        return SceneUpdate(entities=entities)
