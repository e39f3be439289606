"""The dog as a Foxglove 3D scene: one primitive per MJCF geom (box, sphere, capsule, plane), posed by MuJoCo's kinematics."""

from __future__ import annotations

import numpy as np

from . import robot

DOG_ENTITY = "dog"
TERRAIN_ENTITY = "terrain"
PLANE_HALF_SIZE_M = 25.0
"""Half the side of the square drawn for an infinite MJCF plane."""
PLANE_THICKNESS_M = 0.002


def _quat(xmat) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(xmat, dtype=np.float64).ravel())
    return q


class DogScene:
    """Builds foxglove.messages.SceneUpdate of the dog (and the terrain) for a torso pose and joint angles."""

    def __init__(self, model_file: str | None = None, frame_id: str = "odom") -> None:
        import mujoco

        self.model = mujoco.MjModel.from_xml_path(str(model_file or robot.model_path()))
        self.data = mujoco.MjData(self.model)
        self.frame_id = frame_id
        kinds = mujoco.mjtGeom
        self._body_geoms = [g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] != 0]
        self._terrain_geoms = [g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] == 0
                               and int(self.model.geom_type[g]) in (int(kinds.mjGEOM_PLANE), int(kinds.mjGEOM_BOX))]
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.keyframe(robot.HOME_KEYFRAME).id)
        mujoco.mj_kinematics(self.model, self.data)

    def set_state(self, torso_xyz_m, torso_wxyz, joint_positions_rad) -> None:
        """Pose the model: torso position and orientation in the world, joint angles in JOINT_NAMES order."""
        import mujoco

        self.data.qpos[:3], self.data.qpos[3:7], self.data.qpos[7:] = torso_xyz_m, torso_wxyz, joint_positions_rad
        mujoco.mj_kinematics(self.model, self.data)

    def _primitives(self, geoms, into: dict) -> None:
        import mujoco
        from foxglove.messages import Color, CubePrimitive, CylinderPrimitive, Pose, Quaternion, SpherePrimitive, Vector3

        def pose(pos, quat):
            return Pose(position=Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                        orientation=Quaternion(w=float(quat[0]), x=float(quat[1]), y=float(quat[2]), z=float(quat[3])))

        kinds = mujoco.mjtGeom
        for g in geoms:
            kind, size = int(self.model.geom_type[g]), self.model.geom_size[g]
            pos, xmat = self.data.geom_xpos[g], self.data.geom_xmat[g]
            quat = _quat(xmat)
            r, gr, b, a = (float(v) for v in self.model.geom_rgba[g])
            color = Color(r=r, g=gr, b=b, a=a)
            if kind == int(kinds.mjGEOM_BOX):
                into["cubes"].append(CubePrimitive(pose=pose(pos, quat), color=color,
                                                   size=Vector3(x=2 * size[0], y=2 * size[1], z=2 * size[2])))
            elif kind == int(kinds.mjGEOM_PLANE):
                into["cubes"].append(CubePrimitive(pose=pose(pos - xmat.reshape(3, 3)[:, 2] * PLANE_THICKNESS_M / 2, quat),
                                                   color=color, size=Vector3(x=2 * (size[0] or PLANE_HALF_SIZE_M),
                                                                             y=2 * (size[1] or PLANE_HALF_SIZE_M),
                                                                             z=PLANE_THICKNESS_M)))
            elif kind == int(kinds.mjGEOM_SPHERE):
                d = 2 * float(size[0])
                into["spheres"].append(SpherePrimitive(pose=pose(pos, quat), color=color, size=Vector3(x=d, y=d, z=d)))
            elif kind in (int(kinds.mjGEOM_CAPSULE), int(kinds.mjGEOM_CYLINDER)):
                d, length = 2 * float(size[0]), 2 * float(size[1])
                into["cylinders"].append(CylinderPrimitive(pose=pose(pos, quat), color=color, size=Vector3(x=d, y=d, z=length),
                                                           bottom_scale=1.0, top_scale=1.0))
                if kind == int(kinds.mjGEOM_CAPSULE):
                    axis = xmat.reshape(3, 3)[:, 2]
                    for end in (-1.0, 1.0):
                        into["spheres"].append(SpherePrimitive(pose=pose(pos + end * size[1] * axis, quat), color=color,
                                                               size=Vector3(x=d, y=d, z=d)))

    def update(self, stamp_ns: int, terrain: bool = False):
        """A SceneUpdate with the dog entity (and the terrain entity when `terrain`), in frame `frame_id`."""
        from foxglove.messages import SceneEntity, SceneUpdate, Timestamp

        stamp = Timestamp(sec=int(stamp_ns // 1_000_000_000), nsec=int(stamp_ns % 1_000_000_000))
        entities = []
        for name, geoms in ((DOG_ENTITY, self._body_geoms),) + (((TERRAIN_ENTITY, self._terrain_geoms),) if terrain else ()):
            parts = {"cubes": [], "spheres": [], "cylinders": []}
            self._primitives(geoms, parts)
            entities.append(SceneEntity(timestamp=stamp, frame_id=self.frame_id, id=name, frame_locked=False, **parts))
        return SceneUpdate(entities=entities)
