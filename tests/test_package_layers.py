"""Architecture rule: the SeaFuse packages import each other in one direction only.

    seafuse_common  <-  seafuse_ros  <-  seafuse_bags  <-  seafuse_recon  <-  seafuse_fusion

seafuse_common (config, profiles, paths, stamps, images, transforms, sensors, diagnostics) imports
no other SeaFuse package and no ROS module; seafuse_ros (node base, converters, launcher, CLI) only
seafuse_common. The CLI and the parameter docs find the others' subcommands and nodes through entry
points, not imports. Every import counts, also those inside functions.
"""

import ast
from pathlib import Path

import pytest

from tests.helpers import ROOT
from tests.test_core_boundaries import is_ros_runtime

PACKAGES = {
    "seafuse_common": ROOT / "bags" / "seafuse_common",
    "seafuse_ros": ROOT / "bags" / "seafuse_ros",
    "seafuse_bags": ROOT / "bags" / "seafuse_bags",
    "seafuse_recon": ROOT / "recon_nodes" / "seafuse_recon",
    "seafuse_fusion": ROOT / "fusion_nodes" / "seafuse_fusion",
}
ORDER = list(PACKAGES)  # a package may import those before it


def imports_of(package: str) -> dict[str, set[str]]:
    """Other SeaFuse package -> the modules of `package` that import it."""
    found: dict[str, set[str]] = {}
    for path in sorted(PACKAGES[package].rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top in PACKAGES and top != package:
                    found.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return found


@pytest.mark.parametrize("package", ORDER)
def test_package_imports_only_the_layers_below_it(package):
    allowed = set(ORDER[: ORDER.index(package)])
    bad = {other: sorted(mods) for other, mods in imports_of(package).items() if other not in allowed}
    assert not bad, f"{package} may import only {sorted(allowed)}; it imports {bad}"


def test_there_is_no_import_cycle_between_packages():
    graph = {pkg: set(imports_of(pkg)) for pkg in PACKAGES}
    done, active = set(), []

    def visit(pkg: str) -> None:
        if pkg in active:
            pytest.fail("import cycle: " + " -> ".join([*active[active.index(pkg) :], pkg]))
        if pkg in done:
            return
        active.append(pkg)
        for other in sorted(graph[pkg]):
            visit(other)
        active.pop()
        done.add(pkg)

    for pkg in PACKAGES:
        visit(pkg)
    assert graph["seafuse_fusion"] >= {"seafuse_common", "seafuse_ros"}  # the scan sees real imports


def test_common_has_no_ros_imports():
    bad = []
    for path in sorted(PACKAGES["seafuse_common"].rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            bad += [f"{path.name}: {n}" for n in names if is_ros_runtime(n)]
    assert not bad


def test_the_packages_are_where_the_layers_say():
    for package, path in PACKAGES.items():
        assert (path / "__init__.py").is_file(), package
    assert not Path(ROOT / "bags" / "seafuse_bags" / "config.py").exists()
