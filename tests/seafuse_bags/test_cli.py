"""The `seafuse` CLI lists every subcommand and each answers --help."""

import subprocess

import pytest

from seafuse_bags.cli import SUBCOMMANDS


def run(*args):
    return subprocess.run(["seafuse", *args], capture_output=True, text=True, timeout=120)


def test_top_level_help_lists_subcommands():
    res = run("--help")
    assert res.returncode == 0, res.stderr
    for name in SUBCOMMANDS:
        assert name in res.stdout


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_subcommand_help(name):
    res = run(name, "--help")
    assert res.returncode == 0, res.stderr
    assert "usage: seafuse " + name in res.stdout


def test_unknown_subcommand_fails():
    assert run("frobnicate").returncode == 2
