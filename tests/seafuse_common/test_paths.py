"""Output-path confinement for services and CLIs."""

import argparse
import os
import subprocess

import pytest

from seafuse_common.paths import OUTPUT_ROOT_ENV, PathEscapeError, cli_output_path, confined_path
from tests.helpers import PYTHON


def test_paths_inside_are_accepted(tmp_path):
    assert confined_path(tmp_path, "mesh.ply") == tmp_path.resolve() / "mesh.ply"
    assert confined_path(tmp_path, tmp_path / "sub" / "a.ply") == tmp_path.resolve() / "sub" / "a.ply"


@pytest.mark.parametrize("bad", ["../x.ply", "sub/../../x.ply", "/etc/passwd", "/tmp/../etc/x"])
def test_escaping_paths_are_refused(tmp_path, bad):
    with pytest.raises(PathEscapeError):
        confined_path(tmp_path / "out", bad)


def test_symlink_out_is_refused(tmp_path):
    root = tmp_path / "out"
    root.mkdir()
    (root / "link").symlink_to(tmp_path)
    with pytest.raises(PathEscapeError, match="outside"):
        confined_path(root, "link/x.ply")


def test_cli_type_confines_only_when_root_set(tmp_path, monkeypatch):
    monkeypatch.delenv(OUTPUT_ROOT_ENV, raising=False)
    assert str(cli_output_path("/anywhere/r.json")) == "/anywhere/r.json"
    monkeypatch.setenv(OUTPUT_ROOT_ENV, str(tmp_path))
    assert cli_output_path("r.json") == tmp_path.resolve() / "r.json"
    with pytest.raises(argparse.ArgumentTypeError):
        cli_output_path("/anywhere/r.json")


@pytest.mark.parametrize(
    "argv",
    [
        ["bag", "record", "/a", "-o", "/etc/seafuse_bag"],
        ["bag", "import", "x.osf", "-o", "../escape"],
        ["sim", "harbor", "--out", "/etc/seafuse_sim"],
        ["match", "eval", "pairs", "--report", "/etc/r.json"],
        ["detect", "eval", "bag", "--report", "/etc/r.json"],
        ["demo", "--out", "/etc/seafuse_demo"],
        ["recon", "fit", "data", "--report", "/etc/r.json"],
        ["icp", "register", "a.ply", "b.ply", "--report", "../r.json"],
        ["icp", "register", "a.ply", "b.ply", "--output", "/etc/aligned.ply"],
    ],
    ids=lambda argv: " ".join(argv[:2]),
)
def test_seafuse_cli_refuses_outputs_outside_the_root(tmp_path, argv):
    """Each output flag is checked while parsing: nothing runs, nothing is written, exit 2."""
    env = dict(os.environ, **{OUTPUT_ROOT_ENV: str(tmp_path / "out")})
    proc = subprocess.run(
        [PYTHON, "-m", "seafuse_ros.cli", *argv], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "outside the output directory" in proc.stderr or "'..' is not allowed" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []
