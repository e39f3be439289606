"""Package layout: ament_python packages, pip-installable, no constant defined twice (import rules: test_layout.py)."""

import configparser
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dog_common", "sim_bridge", "joint_executor", "dog_tools", "dqn_decision", "dog_learning")


@pytest.mark.parametrize("pkg", PACKAGES)
def test_ament_python_layout(pkg):
    base = ROOT / pkg
    tree = ET.parse(base / "package.xml")
    assert tree.findtext("name") == pkg
    assert tree.find("export/build_type").text == "ament_python"
    assert (base / "resource" / pkg).is_file()
    cfg = configparser.ConfigParser()
    cfg.read(base / "setup.cfg")
    assert cfg["install"]["install_scripts"] == f"$base/lib/{pkg}"
    assert (base / pkg / "__init__.py").is_file()
    assert f'package_name = "{pkg}"' in (base / "setup.py").read_text()


def test_pure_core_imports_without_ros():
    import subprocess
    import sys

    code = ("import sys; import sim_bridge.physics, sim_bridge.reward, sim_bridge.realtime, joint_executor.pd, "
            "joint_executor.node_config, dog_learning.env, dqn_decision.actions, dog_learning.metrics, "
            "dqn_decision.node_config; assert 'rclpy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_joint_order_defined_once():
    hits = []
    for pkg in PACKAGES:
        for path in (ROOT / pkg / pkg).rglob("*.py"):
            if "fl_hip" in path.read_text() and path.parent.name != "bionic_dog":
                hits.append(path.name)
    assert hits == []
