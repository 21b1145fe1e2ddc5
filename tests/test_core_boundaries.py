"""Architecture rule: algorithm cores never import rclpy or ROS message packages.

Core = every module of seafuse_common, of the suite launcher (seafuse_ros.launcher) and of
seafuse_recon / seafuse_fusion / seafuse_bags outside the ROS layers: `nodes/` and `ros/` packages,
and the command-line front ends (cli*.py, launch.py, demo.py) which may start ROS processes.
"""

import ast
from pathlib import Path

import pytest

from tests.helpers import ROOT

PACKAGES = [
    ROOT / "bags" / "seafuse_common",
    ROOT / "bags" / "seafuse_ros" / "launcher",
    ROOT / "recon_nodes" / "seafuse_recon",
    ROOT / "fusion_nodes" / "seafuse_fusion",
    ROOT / "bags" / "seafuse_bags",
]
ROS_LAYERS = {"nodes", "ros"}
FRONT_ENDS = {"launch.py", "demo.py"}
FORBIDDEN_PREFIXES = ("rclpy", "rosidl", "rmw")


def core_modules():
    for pkg in PACKAGES:
        for path in sorted(pkg.rglob("*.py")):
            rel = path.relative_to(pkg)
            if ROS_LAYERS & set(rel.parts[:-1]) or path.name in FRONT_ENDS or path.name.startswith("cli"):
                continue
            yield path


def imported_names(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def is_ros_runtime(name: str) -> bool:
    top = name.split(".")[0]
    return top.startswith(FORBIDDEN_PREFIXES) or top.endswith("_msgs") or top.endswith("_srvs")


def test_there_are_core_modules():
    assert len(list(core_modules())) >= 3


@pytest.mark.parametrize("path", list(core_modules()), ids=lambda p: str(p.relative_to(ROOT)))
def test_core_module_has_no_ros_imports(path):
    bad = sorted({n for n in imported_names(path) if is_ros_runtime(n)})
    assert not bad, f"{path} imports ROS runtime modules {bad}; move that code into a nodes/ or ros/ module"
