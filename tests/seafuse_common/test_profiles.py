"""A node's ROS parameters and its profile (seafuse_common.profiles, seafuse_ros.params): the node declares
`profile` and its user-facing fields only, the profile sets the rest over the dataclass defaults, a parameter
the user sets wins, and unknown profile keys or undeclared parameters are refused."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import pytest
import yaml

from seafuse_common.config import ConfigError, flatten, require
from seafuse_common.profiles import UserParameters, node_config, read_profile
from seafuse_ros.launcher.suite import load_suite
from tests.helpers import ROOT

CONFIG = ROOT / "ros_ws" / "config"


@dataclass
class ToyAlgo:
    steps: int = 3
    """Iterations, >= 1."""
    gain: float = 1.0
    """Step gain, > 0."""

    def validate(self) -> None:
        require(self.steps >= 1, "algo.steps must be >= 1")


@dataclass
class ToyNodeConfig:
    USER_PARAMETERS: ClassVar[UserParameters] = UserParameters(
        names=("topic", "algo.steps"), load=lambda name: read_profile(name, Path("/nonexistent"), "toy profile"),
        section="algo",
    )  # fmt: skip

    topic: str = "/in"
    """Input topic."""
    rate_hz: float = 10.0
    """Output rate, Hz."""
    profile: str = ""
    """Profile of the other fields."""
    algo: ToyAlgo = field(default_factory=ToyAlgo)


def _profile(tmp_path: Path, values: dict) -> str:
    path = tmp_path / "toy.yaml"
    path.write_text(yaml.safe_dump(values))
    return str(path)


def test_without_a_profile_the_node_runs_the_dataclass_defaults():
    assert node_config(ToyNodeConfig) == ToyNodeConfig()
    assert node_config(ToyNodeConfig, {"topic": "/other"}) == ToyNodeConfig(topic="/other")


def test_profile_keys_are_node_names_or_names_in_the_algorithm_section(tmp_path):
    profile = _profile(tmp_path, {"rate_hz": 2, "gain": 0.5, "algo.steps": 7})
    config = node_config(ToyNodeConfig, {"profile": profile})
    assert flatten(config) == {"topic": "/in", "rate_hz": 2.0, "profile": profile, "algo.steps": 7, "algo.gain": 0.5}
    assert isinstance(config.rate_hz, float)  # coerced to the field's type


def test_a_set_parameter_wins_over_the_profile(tmp_path):
    profile = _profile(tmp_path, {"steps": 7})
    assert node_config(ToyNodeConfig, {"profile": profile, "algo.steps": 2}).algo.steps == 2


@pytest.mark.parametrize(
    "values, message",
    [
        ({"stepz": 2}, "unknown key.s. stepz"),
        ({"profile": "other.yaml"}, "unknown key.s. profile"),
        ({"algo": {"steps": 2}}, "flat dotted names"),
        ({"steps": "many"}, "algo.steps: expected an integer"),
        ({"steps": 0}, "algo.steps must be >= 1"),
    ],
)
def test_bad_profiles_are_refused_naming_the_key(tmp_path, values, message):
    with pytest.raises(ConfigError, match=message):
        node_config(ToyNodeConfig, {"profile": _profile(tmp_path, values)})


def test_an_undeclared_parameter_is_refused_naming_where_it_belongs():
    with pytest.raises(ConfigError, match=r"rate_hz \(a profile field\), typo \(unknown\)"):
        node_config(ToyNodeConfig, {"rate_hz": 1.0, "typo": 1})


def test_an_unknown_named_profile_lists_the_shipped_ones(tmp_path):
    (tmp_path / "fast.yaml").write_text("steps: 1\n")
    assert read_profile("fast", tmp_path, "toy profile") == {"steps": 1}
    with pytest.raises(ConfigError, match=r"toy profile 'slow'.*shipped: fast"):
        read_profile("slow", tmp_path, "toy profile")


def test_the_node_declares_its_user_parameters_and_reads_the_profile(tmp_path):
    import rclpy
    from rclpy.parameter import Parameter

    from seafuse_ros.node import SeaFuseNode

    profile = _profile(tmp_path, {"steps": 7, "gain": 0.5})
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = SeaFuseNode("toy", config_cls=ToyNodeConfig, context=context,
                           parameter_overrides=[Parameter("profile", value=profile)])  # fmt: skip
        assert node.config == ToyNodeConfig(profile=profile, algo=ToyAlgo(steps=7, gain=0.5))
        assert node.get_parameter("algo.steps").value == 7  # the profile's value is the parameter's default
        assert not node.has_parameter("rate_hz") and not node.has_parameter("algo.gain")
        node.destroy_node()
        stale = [Parameter("profile", value=profile), Parameter("algo.gain", value=2.0)]
        with pytest.raises(ConfigError, match=r"algo.gain \(a profile field\)"):
            SeaFuseNode("toy", config_cls=ToyNodeConfig, context=context, parameter_overrides=stale)
    finally:
        rclpy.try_shutdown(context=context)


def _node_configs() -> dict[str, type]:
    """executable -> config class of the nodes with a profile."""
    from seafuse_ros.docgen import nodes

    return {exe: config_cls for exe, config_cls in nodes().values() if hasattr(config_cls, "USER_PARAMETERS")}


def test_node_configs_with_a_profile_are_the_matcher_the_trainer_and_the_icp_node():
    assert set(_node_configs()) == {"matcher_node", "recon_trainer", "icp_node"}


def test_the_icp_profile_sets_algorithm_fields_and_a_set_parameter_wins(tmp_path):
    from seafuse_fusion.icp.config import IcpNodeConfig

    profile = tmp_path / "icp.yaml"
    profile.write_text("registration.refine.max_iterations: 40\nodometry.max_num_threads: 4\n")
    config = node_config(IcpNodeConfig, {"profile": str(profile), "odometry.max_num_threads": 1})
    assert config.registration.refine.max_iterations == 40
    assert config.odometry.max_num_threads == 1
    assert flatten(node_config(IcpNodeConfig)) == flatten(IcpNodeConfig())
    with pytest.raises(ConfigError, match=r"odometry.voxel_size \(a profile field\)"):
        node_config(IcpNodeConfig, {"odometry.voxel_size": 0.5})


@pytest.mark.parametrize("suite_file", sorted(p.name for p in CONFIG.glob("suite_*.yaml")))
def test_shipped_suites_set_only_declared_parameters(suite_file):
    """Every parameter a shipped suite gives a node with a profile (params files and inline) is declared."""
    configs = _node_configs()
    for spec in load_suite(CONFIG / suite_file).nodes:
        config_cls = configs.get(spec.executable)
        if config_cls is None:
            continue
        values = {}
        for params_file in spec.params_files:
            sections = yaml.safe_load(Path(params_file.path).read_text())
            for body in sections.values():
                values.update(body["ros__parameters"])
        values.update(spec.parameters)
        values = {k: v for k, v in values.items() if not k.startswith("node.")}
        assert set(values) <= set(config_cls.USER_PARAMETERS.declared()), (spec.label, values)
        node_config(config_cls, values)  # builds and validates
