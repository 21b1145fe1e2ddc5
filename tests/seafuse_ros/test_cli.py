"""The `seafuse` CLI lists every subcommand and each answers --help."""

import subprocess

import pytest

from seafuse_ros.cli import subcommands

SUBCOMMANDS = sorted(subcommands())


def run(*args):
    return subprocess.run(["seafuse", *args], capture_output=True, text=True, timeout=120)


def test_every_package_registers_its_subcommands():
    assert SUBCOMMANDS == ["bag", "demo", "detect", "icp", "launch", "match", "recon", "sim"]


def test_top_level_help_lists_subcommands():
    res = run("--help")
    assert res.returncode == 0, res.stderr
    for name in SUBCOMMANDS:
        assert name in res.stdout


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_subcommand_help(name):
    res = run(name, "--help")
    assert res.returncode == 0, res.stderr
    assert "usage: seafuse " + name in res.stdout


def test_unknown_subcommand_fails():
    assert run("frobnicate").returncode == 2
