"""A robot as a value: RobotSpec names what is robot-specific; its geometry is read from its MJCF model."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

NUM_LEGS = 4
NUM_JOINTS = 12
"""Every robot has four legs of three joints: the paper's 12 outputs, its 24-D state and the topic contract."""

LEG_LAYOUTS = ("pitch_pitch_pitch", "roll_pitch_pitch")
"""Joint axes of a leg from the torso outwards: three pitch hinges (hip, knee, ankle; the paper's dog), or hip
abduction (roll, about the torso's x axis) followed by two pitch hinges (thigh, knee; Unitree's legs)."""


@dataclass(frozen=True)
class LegSpec:
    """One leg: its name, its side, its three joints from the torso outwards, and its foot."""

    name: str
    """Short name used in joint names (fl, fr, hl, hr or FL, FR, RL, RR)."""
    left: bool
    """On the left (+y) side of the torso."""
    front: bool
    """A front leg."""
    joints: tuple[str, str, str]
    """Joint (and actuator) names, from the torso outwards."""
    foot_site: str
    """Site at the centre of the foot (toe sphere)."""
    foot_geom: str
    """The foot's collision geom (contacts with the ground are read from it)."""


@dataclass(frozen=True)
class RobotSpec:
    """Everything robot-specific: names in the model, leg layout, and the defaults tuned to the robot's size."""

    name: str
    """Registry name (dog_common.robots.ROBOTS) and the name written into a policy's contract."""
    model_file: Path
    """MJCF model; joints, actuators, sites and the home keyframe are looked up in it by the names below."""
    legs: tuple[LegSpec, ...]
    """Legs in the one order every joint vector follows (leg-major: each leg's joints from the torso outwards)."""
    leg_layout: str = "pitch_pitch_pitch"
    """Joint axes of every leg (LEG_LAYOUTS)."""
    torso_body: str = "torso"
    imu_site: str = "imu"
    """Site of the IMU (orientation, gyro and accelerometer sensors imu_orientation, imu_gyro, imu_accel)."""
    home_keyframe: str = "home"
    """Keyframe of the standing pose every episode starts from."""
    floor_geom: str = "floor"
    physics_dt_s: float = 0.002
    """MuJoCo timestep of the model (checked against it); message stamps are whole multiples of it."""
    torque_limit_nm: float | tuple[float, ...] = 80.0
    """Actuator limit of every joint, of each joint of a leg from the torso outwards (3 values), or of each joint in
    joint order (12 values, the form PDGains takes); checked against the model's ctrlrange; the PD law's default
    effort clamp."""
    decision_period_s: float = 0.05
    """Default time between two decisions (whole physics steps)."""
    stance_height_m: float = 0.70 - 0.025
    """Hip-to-foot-centre height of the gait generator's stance (checked against the home keyframe's torso height
    less the foot radius)."""
    pd_kp_nm_per_rad: float = 300.0
    """Default proportional gain of the joint PD law."""
    pd_kd_nms_per_rad: float = 8.0
    """Default derivative gain of the joint PD law."""
    kp_range_nm_per_rad: tuple[float, float] = (200.0, 600.0)
    """Proportional gains the executor node accepts (every joint's value): where the robot's policies walk."""
    kd_range_nms_per_rad: tuple[float, float] = (2.0, 12.0)
    """Derivative gains the executor node accepts."""
    torque_range_nm: tuple[float, float] = (40.0, 80.0)
    """Effort clamps the executor node accepts (at most the actuators' limit)."""
    fall_height_m: float = 0.40
    """The robot has fallen when its torso is lower than this above the ground under it."""
    fall_angle_rad: float = 0.7
    """... or when |roll| or |pitch| exceeds this."""
    stride_band_m: tuple[float, float] = (0.08, 0.15)
    """Toe travel per decision that the paper's stride reward pays for."""
    payload_kg: tuple[float, float] = (-1.0, 3.0)
    """Range of the mass added to the torso when the dynamics are randomized."""
    com_offset_m: float = 0.02
    """Largest torso centre-of-mass shift in x and y when the dynamics are randomized."""
    paper_joint_names: tuple[str, ...] = ()
    """The paper's joint-major order of the same joints, where the robot is the paper's (else empty)."""

    def __post_init__(self) -> None:
        if self.leg_layout not in LEG_LAYOUTS:
            raise ValueError(f"{self.name}: leg_layout must be one of {LEG_LAYOUTS}, got {self.leg_layout!r}")
        if len(self.legs) != NUM_LEGS:
            raise ValueError(f"{self.name}: a robot has {NUM_LEGS} legs of three joints, got {len(self.legs)} legs")
        names = self.joint_names
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: joint names repeat: {names}")
        for name in ("decision_period_s", "pd_kp_nm_per_rad", "pd_kd_nms_per_rad", "fall_height_m", "fall_angle_rad"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{self.name}: {name} must be a finite number > 0, got {value!r}")

    # ----------------------------------------------------------------- names
    @property
    def leg_names(self) -> tuple[str, ...]:
        return tuple(leg.name for leg in self.legs)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every joint, leg-major: the order of every joint vector (JointState, targets, efforts, gains)."""
        return tuple(j for leg in self.legs for j in leg.joints)

    @property
    def num_joints(self) -> int:
        return NUM_JOINTS

    @property
    def foot_sites(self) -> tuple[str, ...]:
        return tuple(leg.foot_site for leg in self.legs)

    @property
    def leg_is_left(self) -> tuple[bool, ...]:
        return tuple(leg.left for leg in self.legs)

    # ----------------------------------------------------------------- read from the model
    @cached_property
    def geometry(self) -> "RobotGeometry":
        """Hip offsets, link offsets, limits and the home pose, read from the model once."""
        return RobotGeometry.from_model(self)

    @property
    def torque_limits_nm(self) -> np.ndarray:
        """The actuator limit of each joint, in joint order."""
        limits = np.asarray(self.torque_limit_nm, dtype=np.float64)
        if limits.shape == (NUM_JOINTS,):
            return limits.copy()
        return np.tile(np.broadcast_to(limits, (3,)), len(self.legs))

    @property
    def physics_dt_ns(self) -> int:
        """The physics step in integer nanoseconds."""
        return round(self.physics_dt_s * 1e9)

    @cached_property
    def kinematics(self) -> "LegKinematics":
        """Inverse and forward kinematics of the legs (leg frame: at the hip joint, torso axes)."""
        return LegKinematics(self.leg_layout, self.geometry.link_offsets_m)

    def joint_limits_and_home(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lower and upper joint limits and the home stance (rad), in joint order (read-only arrays)."""
        g = self.geometry
        return g.joint_lower_rad, g.joint_upper_rad, g.home_joint_positions_rad


def _readonly(array) -> np.ndarray:
    out = np.array(array, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class RobotGeometry:
    """What the model says of the robot: hips, links, foot radius, joint limits and the home pose."""

    hip_offsets_m: np.ndarray
    """Each leg's first joint in the torso frame (legs × 3)."""
    link_offsets_m: np.ndarray
    """Per leg, the offset from each joint to the next and from the last to the foot site, in the parent frame at
    zero angles (legs × 3 × 3)."""
    foot_radius_m: float
    joint_lower_rad: np.ndarray
    joint_upper_rad: np.ndarray
    home_joint_positions_rad: np.ndarray
    home_torso_height_m: float
    """Torso height of the home keyframe."""

    @staticmethod
    def from_model(spec: RobotSpec, model=None) -> "RobotGeometry":
        """The geometry of `model` (default: the spec's model file), checked against the spec."""
        if model is None:
            import mujoco

            model = mujoco.MjModel.from_xml_path(str(spec.model_file))
        check_model(spec, model)
        joint_ids = [model.joint(name).id for name in spec.joint_names]
        hips, links = [], []
        for leg in spec.legs:
            bodies = [int(model.jnt_bodyid[model.joint(name).id]) for name in leg.joints]
            site = model.site(leg.foot_site)
            hip_pos = np.array(model.body_pos[bodies[0]])
            for body in bodies:
                if np.any(model.jnt_pos[model.body_jntadr[body]] != 0.0):
                    raise ValueError(f"{spec.name}: joint of body {model.body(body).name} is not at its body's origin")
            hips.append(hip_pos)
            links.append([np.array(model.body_pos[bodies[1]]), np.array(model.body_pos[bodies[2]]),
                          np.array(model.site_pos[site.id])])
        key = model.keyframe(spec.home_keyframe)
        qpos_adr = [int(model.jnt_qposadr[j]) for j in joint_ids]
        foot_geom = model.geom(spec.legs[0].foot_geom)
        home_torso_height_m, foot_radius_m = float(key.qpos[2]), float(model.geom_size[foot_geom.id][0])
        if abs(home_torso_height_m - foot_radius_m - spec.stance_height_m) > 1e-9:
            raise ValueError(f"{spec.name}: stance_height_m {spec.stance_height_m} is not the home keyframe's torso height "
                             f"{home_torso_height_m} less the foot radius {foot_radius_m}")
        return RobotGeometry(
            hip_offsets_m=_readonly(hips), link_offsets_m=_readonly(links),
            foot_radius_m=float(model.geom_size[foot_geom.id][0]),
            joint_lower_rad=_readonly(model.jnt_range[joint_ids, 0]), joint_upper_rad=_readonly(model.jnt_range[joint_ids, 1]),
            home_joint_positions_rad=_readonly(key.qpos[qpos_adr]), home_torso_height_m=float(key.qpos[2]),
        )


def check_model(spec: RobotSpec, model) -> None:
    """ValueError unless `model` has what `spec` names, laid out as the core reads it."""
    import mujoco

    def named(kind: str, name: str):
        try:
            return getattr(model, kind)(name)
        except KeyError:
            raise ValueError(f"{spec.name}: the model {spec.model_file} has no {kind} {name!r}") from None

    root = model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE if model.njnt else False
    if not root:
        raise ValueError(f"{spec.name}: the model's first joint must be the torso's free joint")
    actuators = tuple(model.actuator(i).name for i in range(model.nu))
    if actuators != spec.joint_names:
        raise ValueError(f"model actuators {actuators} do not follow the joint order of {spec.name} {spec.joint_names}")
    joints = tuple(model.joint(i).name for i in range(1, model.njnt))
    if joints != spec.joint_names:
        raise ValueError(f"{spec.name}: model joints {joints} do not follow the joint order {spec.joint_names}")
    if any(model.jnt_type[i] != mujoco.mjtJoint.mjJNT_HINGE for i in range(1, model.njnt)):
        raise ValueError(f"{spec.name}: every joint but the torso's free joint must be a hinge")
    for leg in spec.legs:
        named("site", leg.foot_site)
        named("geom", leg.foot_geom)
    named("body", spec.torso_body)
    named("site", spec.imu_site)
    named("keyframe", spec.home_keyframe)
    named("geom", spec.floor_geom)
    for sensor in ("imu_orientation", "imu_gyro", "imu_accel"):
        named("sensor", sensor)
    if abs(float(model.opt.timestep) - spec.physics_dt_s) > 1e-12:
        raise ValueError(f"{spec.name}: the model's timestep {model.opt.timestep} is not physics_dt_s {spec.physics_dt_s}")
    ctrl = np.array(model.actuator_ctrlrange)
    if not np.array_equal(ctrl[:, 1], spec.torque_limits_nm) or not np.array_equal(ctrl[:, 0], -spec.torque_limits_nm):
        raise ValueError(f"{spec.name}: the model's actuator ranges {ctrl.tolist()} are not ±torque_limit_nm {spec.torque_limit_nm}")


class LegKinematics:
    """Foot position ↔ joint angles of one 3-joint leg, for the robot's leg layout (leg frame: hip joint, torso axes)."""

    def __init__(self, layout: str, link_offsets_m: np.ndarray) -> None:
        if layout not in LEG_LAYOUTS:
            raise ValueError(f"leg layout must be one of {LEG_LAYOUTS}, got {layout!r}")
        self.layout = layout
        self.link_offsets_m = np.asarray(link_offsets_m, dtype=np.float64)
        first = self.link_offsets_m[0]
        if layout == "pitch_pitch_pitch":
            # The planar chain: every link hangs straight down at zero angles (the paper's dog).
            for leg in self.link_offsets_m:
                if np.any(leg[:, :2] != 0.0) or np.any(leg[:, 2] >= 0.0) or np.any(leg[:, 2] != first[:, 2]):
                    raise ValueError("pitch_pitch_pitch legs need equal links straight down from each joint")
            self.thigh_m, self.shank_m, self.foot_m = (float(-v) for v in first[:, 2])
        else:
            # Abduction, then a thigh and a calf hanging down; the thigh joint sits to the side of the abduction axis.
            for leg in self.link_offsets_m:
                beside = leg[0, 2] == 0.0 and leg[0, 1] != 0.0
                down = np.all(leg[1:, :2] == 0.0) and np.all(leg[1:, 2] < 0.0) and np.all(leg[1:, 2] == first[1:, 2])
                if not (beside and down):
                    raise ValueError("roll_pitch_pitch legs need the thigh joint beside the abduction axis (level with it) "
                                     "and thigh and calf links straight down, equal on every leg")
            self.thigh_m, self.shank_m = float(-first[1, 2]), float(-first[2, 2])
            self.foot_m = 0.0
            self.hip_lateral_m = np.abs(self.link_offsets_m[:, 0, 1])
            self.hip_forward_m = self.link_offsets_m[:, 0, 0]
            self.hip_side = np.sign(self.link_offsets_m[:, 0, 1])
            # Python floats for ik: the same values, without numpy's per-scalar cost (gait targets every decision).
            self._ik_legs = tuple((float(s), float(l), float(f)) for s, l, f in
                                  zip(self.hip_side, self.hip_lateral_m, self.hip_forward_m))

    @property
    def reach_m(self) -> float:
        """Longest hip-to-foot distance in the leg's pitch plane."""
        return self.thigh_m + self.shank_m + self.foot_m

    # ----------------------------------------------------------------- the paper's planar leg
    def _check_planar(self, what: str) -> None:
        # On another layout its hip, knee and ankle angles would drive other joints: feet misplaced, silently.
        if self.layout != "pitch_pitch_pitch":
            raise ValueError(f"{what} is the paper's planar leg (pitch_pitch_pitch), not a {self.layout} leg: "
                             "use ik(leg, x, y, z) and fk(leg, q0, q1, q2)")

    def ik_planar(self, foot_x_m: float, foot_z_m: float) -> tuple[float, float, float]:
        """Hip, knee and ankle angles (rad) that put the toe centre at (x, z) from the hip, foot segment vertical.

        x is forward and z up in the torso frame. The knee bends forwards (positive knee angle); the ankle keeps
        the foot segment vertical. Points out of reach are pulled onto the reachable boundary.
        """
        self._check_planar("ik_planar")
        thigh, shank = self.thigh_m, self.shank_m
        ax, az = foot_x_m, foot_z_m + self.foot_m
        reach = thigh + shank
        dist = math.hypot(ax, az)
        dist = min(max(dist, 1e-6), reach - 1e-6)
        cos_knee = (dist**2 - thigh**2 - shank**2) / (2 * thigh * shank)
        knee = math.acos(max(-1.0, min(1.0, cos_knee)))
        phi = math.atan2(-ax, -az)
        alpha = math.atan2(shank * math.sin(knee), thigh + shank * math.cos(knee))
        hip = phi - alpha
        return hip, knee, -(hip + knee)

    def fk_planar(self, hip_rad: float, knee_rad: float, ankle_rad: float) -> tuple[float, float]:
        """Toe-centre (x, z) relative to the hip in the torso frame, for the given leg angles."""
        self._check_planar("fk_planar")
        a1, a2, a3 = hip_rad, hip_rad + knee_rad, hip_rad + knee_rad + ankle_rad
        x = -(self.thigh_m * math.sin(a1) + self.shank_m * math.sin(a2) + self.foot_m * math.sin(a3))
        z = -(self.thigh_m * math.cos(a1) + self.shank_m * math.cos(a2) + self.foot_m * math.cos(a3))
        return x, z

    # ----------------------------------------------------------------- any leg
    def ik(self, leg: int, foot_x_m: float, foot_y_m: float, foot_z_m: float) -> tuple[float, float, float]:
        """Joint angles (rad) that put leg `leg`'s foot at (x, y, z) from its hip joint (torso axes).

        A pitch_pitch_pitch leg cannot move its foot sideways: y is ignored. For roll_pitch_pitch, y = 0 puts the
        foot under the thigh joint (the abduction link's own sideways offset), positive y moves it to the left.
        """
        if self.layout == "pitch_pitch_pitch":
            return self.ik_planar(foot_x_m, foot_z_m)
        side, lateral, forward = self._ik_legs[leg]
        y = foot_y_m + side * lateral
        x = foot_x_m - forward
        # Abduction: the foot lies in the plane at distance `lateral` from the abduction axis, on the leg's side.
        r = math.hypot(y, foot_z_m)
        r = max(r, lateral + 1e-6)
        length = math.sqrt(max(r * r - lateral * lateral, 1e-12))
        roll = math.atan2(y, -foot_z_m) - math.atan2(side * lateral, length)
        thigh, knee, _ = self._two_link(x, -length)
        return roll, thigh, knee

    def _two_link(self, x: float, z: float) -> tuple[float, float, float]:
        thigh, shank = self.thigh_m, self.shank_m
        dist = min(max(math.hypot(x, z), 1e-6), thigh + shank - 1e-6)
        cos_knee = (dist**2 - thigh**2 - shank**2) / (2 * thigh * shank)
        knee = -math.acos(max(-1.0, min(1.0, cos_knee)))
        phi = math.atan2(-x, -z)
        alpha = math.atan2(shank * math.sin(knee), thigh + shank * math.cos(knee))
        return phi - alpha, knee, 0.0

    def fk(self, leg: int, q0_rad: float, q1_rad: float, q2_rad: float) -> tuple[float, float, float]:
        """Foot (x, y, z) from leg `leg`'s hip joint (torso axes) at the given joint angles."""
        if self.layout == "pitch_pitch_pitch":
            x, z = self.fk_planar(q0_rad, q1_rad, q2_rad)
            return x, 0.0, z
        a1, a2 = q1_rad, q1_rad + q2_rad
        x = -(self.thigh_m * math.sin(a1) + self.shank_m * math.sin(a2))
        z_plane = -(self.thigh_m * math.cos(a1) + self.shank_m * math.cos(a2))
        y0 = self.hip_side[leg] * self.hip_lateral_m[leg]
        c, s = math.cos(q0_rad), math.sin(q0_rad)
        y = c * y0 - s * z_plane
        z = s * y0 + c * z_plane
        return x + self.hip_forward_m[leg], y - y0, z
