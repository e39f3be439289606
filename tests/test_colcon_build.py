"""`colcon build --symlink-install` builds the three packages of ros_ws/ (colcon from PyPI in the venv)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dog_common", "sim_bridge", "joint_executor", "dog_tools", "dqn_decision", "dog_learning")
SCRIPTS = {"sim_bridge": "sim_bridge", "joint_executor": "joint_executor", "dqn_decision": "dqn_decision",
           "dog_tools": "dog-record", "dog_learning": "dog-train"}
"""A console script of each package that has one."""


def test_ros_ws_sources_are_the_packages():
    for name in PACKAGES:
        link = ROOT / "ros_ws" / "src" / name
        assert link.is_symlink() and link.resolve() == (ROOT / name).resolve()
        assert (link / "package.xml").is_file()


def test_colcon_build_symlink_install(tmp_path):
    colcon = Path(sys.executable).with_name("colcon")
    assert colcon.exists() or shutil.which("colcon"), "colcon is not installed (pip install colcon-common-extensions)"
    command = [str(colcon) if colcon.exists() else "colcon", "--log-base", str(tmp_path / "log"), "build", "--symlink-install",
               "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
               "--event-handlers", "console_direct-"]
    result = subprocess.run(command, cwd=ROOT / "ros_ws", capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"{len(PACKAGES)} packages finished" in result.stdout
    install = tmp_path / "install"
    assert (install / "setup.bash").is_file()
    for name in PACKAGES:
        if name in SCRIPTS:
            assert (install / name / "lib" / name / SCRIPTS[name]).is_file(), f"console script of {name} missing"
        assert (install / name / "share" / name / "package.xml").is_file()
        assert (install / name / "share" / "ament_index" / "resource_index" / "packages" / name).is_file()
