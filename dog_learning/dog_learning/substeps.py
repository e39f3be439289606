"""The physics steps of one decision period under the joint PD law, in C when the compiled kernel is there.

The kernel (csrc/pd_substeps.c, built with the package) does per physics step what joint_executor.pd.PDController
and sim_bridge.physics.DogPhysics.step do, the same floating-point operations in the same order, so that both paths
give the same bits; it runs without the GIL, so threads can step several simulations at once. Without a compiler at
install time, or with DOG_FAST_STEP=0, the numpy path runs instead.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
import os
from pathlib import Path

import mujoco
import numpy as np

from joint_executor.pd import PDController
from sim_bridge.physics import DogPhysics


class _Args(ctypes.Structure):
    """pd_substeps_args of csrc/pd_substeps.c."""

    _fields_ = [("mj_step", ctypes.c_void_p), ("model", ctypes.c_void_p), ("data", ctypes.c_void_p),
                ("num_joints", ctypes.c_int)] + [(name, ctypes.c_void_p) for name in (
                    "targets", "q", "qd", "ctrl", "kp", "kd", "limit", "bad_qpos", "bad_qvel", "bad_qacc")]


def _load_kernel():
    """The compiled pd_substeps function, or None where it was not built or DOG_FAST_STEP=0."""
    if os.environ.get("DOG_FAST_STEP", "1") == "0":
        return None
    here = Path(__file__).resolve().parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = here / f"_pd_substeps{suffix}"
        if path.is_file():
            break
    else:
        return None
    kernel = ctypes.CDLL(str(path)).pd_substeps
    kernel.restype = ctypes.c_int
    kernel.argtypes = [ctypes.c_int, ctypes.POINTER(_Args)]
    return kernel


def _mj_step_address() -> int:
    """Address of mj_step in the MuJoCo library that the Python bindings loaded."""
    library = Path(mujoco.__file__).resolve().parent / f"libmujoco.so.{mujoco.__version__}"
    return ctypes.cast(ctypes.CDLL(str(library)).mj_step, ctypes.c_void_p).value


_KERNEL = _load_kernel()
_MJ_STEP = _mj_step_address() if _KERNEL is not None else None
_BAD_STATE = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                mujoco.mjtWarning.mjWARN_BADQACC)]
"""MuJoCo's warnings for a bad qpos, qvel and qacc, after which it resets the state (DogPhysics.step checks them)."""

COMPILED = _KERNEL is not None
"""Whether the C kernel steps the env (else numpy does, with the same results)."""


class PDSubsteps:
    """Steps `physics` under a PD law with fixed targets for a decision period: C kernel or numpy, same bits."""

    def __init__(self, physics: DogPhysics, compiled: bool = COMPILED) -> None:
        if compiled and not COMPILED:
            raise RuntimeError("the compiled PD kernel is not built (pip install -e dog_learning with a C compiler)")
        self.physics = physics
        self.compiled = compiled
        self._targets = np.zeros(physics.robot.num_joints)
        if compiled:
            data, numbers = physics.data, physics.data.warning.number
            views = (physics.joint_positions_view, physics.joint_velocities_view, physics.ctrl_view)
            if not all(v.flags.c_contiguous and v.dtype == np.float64 for v in views):
                raise ValueError("the compiled PD kernel needs contiguous float64 joint views")
            # The views are MuJoCo's own arrays (and this object's), valid while physics lives; kept alive here.
            self._keep = (numbers, physics.joint_positions_view, physics.joint_velocities_view, physics.ctrl_view)
            bad = [numbers.ctypes.data + i * numbers.strides[0] for i in _BAD_STATE]
            self._args = _Args(_MJ_STEP, physics.model._address, data._address, physics.robot.num_joints,
                               self._targets.ctypes.data, physics.joint_positions_view.ctypes.data,
                               physics.joint_velocities_view.ctypes.data, physics.ctrl_view.ctypes.data,
                               None, None, None, *bad)
            self._args_ref = ctypes.byref(self._args)
            self._gains_of: PDController | None = None

    def run(self, n: int, targets: np.ndarray, pd: PDController) -> None:
        """`n` physics steps with efforts pd.compute(targets, q, q̇) each; SimulationDiverged as DogPhysics.step."""
        physics = self.physics
        if not self.compiled:
            q, qd, ctrl, compute, advance = (physics.joint_positions_view, physics.joint_velocities_view,
                                             physics.ctrl_view, pd.compute, physics.step)
            for _ in range(n):
                compute(targets, q, qd, out=ctrl)
                advance()
            return
        if physics.diverged:
            physics.check_state()
        if pd is not self._gains_of:
            self._gains_of = pd
            a = self._args
            a.kp, a.kd, a.limit = pd.kp.ctypes.data, pd.kd.ctypes.data, pd.limit.ctypes.data
        self._targets[:] = targets
        if _KERNEL(n, self._args_ref) >= 0:
            physics.check_state()
