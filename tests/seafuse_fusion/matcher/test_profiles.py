"""One default per field: the MatchingConfig defaults are what the node runs, and the CLI and the bench run the
same config; the other profiles are YAML files over those defaults that change what they name."""

from __future__ import annotations

import argparse

import pytest
import yaml

from seafuse_common.config import ConfigError, flatten
from seafuse_common.profiles import node_config
from seafuse_fusion.matcher import bench, cli
from seafuse_fusion.matcher.matching_config import PROFILES, MatchingConfig, changed_fields, load_profile
from seafuse_fusion.nodes.matcher_node import MatcherNodeConfig

SHIPPED = sorted(path.stem for path in PROFILES.glob("*.yaml"))


def _cli_config(argv: list[str]) -> MatchingConfig:
    parser = argparse.ArgumentParser()
    cli.add_parser(parser)
    return cli.matching_config(parser.parse_args(argv))


def test_cli_node_and_bench_run_the_same_default():
    node = node_config(MatcherNodeConfig).matching
    for config in (
        MatchingConfig(),
        bench.NODE_MATCHING,
        _cli_config(["eval", "pairs"]),
        _cli_config(["pair", "a", "b"]),
    ):
        assert flatten(config) == flatten(node)
    assert changed_fields(node) == {}


@pytest.mark.parametrize("name", SHIPPED)
def test_cli_node_and_bench_run_the_same_profile(name):
    tracking = load_profile(name).polish.enabled  # tracking polishes the previous fits
    node = node_config(MatcherNodeConfig, {"profile": name, "tracking.enabled": tracking}).matching
    assert flatten(_cli_config(["eval", "pairs", "--profile", name])) == flatten(node)
    assert flatten(load_profile(str(PROFILES / f"{name}.yaml"))) == flatten(node)
    if name == "budget":
        assert flatten(bench.BUDGET_MATCHING) == flatten(node)
    if name == bench.PAPER_PROFILE:
        assert flatten(bench.base_config(argparse.Namespace(checkpoint=""))) == flatten(node)


def test_shipped_profiles_are_budget_and_paper000():
    assert SHIPPED == ["budget", "paper000"]


@pytest.mark.parametrize("name", SHIPPED)
def test_a_profile_names_only_what_it_changes(name):
    """Every key of a profile's YAML is a MatchingConfig field set to another value than the default."""
    values = yaml.safe_load((PROFILES / f"{name}.yaml").read_text())
    changed = changed_fields(load_profile(name))
    assert set(values) == set(changed), set(values) ^ set(changed)


def test_cli_options_override_the_profile():
    config = _cli_config(["eval", "pairs", "--profile", "budget", "--max-side", "320", "--rotations", "0,90"])
    assert config == load_profile("budget", max_side=320, rotations=(0.0, 90.0))
    assert _cli_config(["pair", "a", "b", "--checkpoint", "m.pt"]).checkpoint == "m.pt"


def test_unknown_profiles_and_fields_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="budget, paper000"):
        load_profile("accurate")
    bad = tmp_path / "bad.yaml"
    bad.write_text("dense.radius: 3\n")
    with pytest.raises(ConfigError, match="dense.radius"):
        load_profile(str(bad))
    with pytest.raises(ConfigError, match="accurate"):
        node_config(MatcherNodeConfig, {"profile": "accurate"})


def test_cli_reports_a_bad_profile(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    cli.add_parser(parser)
    args = parser.parse_args(["eval", str(tmp_path), "--profile", "accurate"])
    assert args.func(args) == 2
    assert "accurate" in capsys.readouterr().err
