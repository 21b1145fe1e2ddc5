"""Config dataclass flattening, docs, coercion and validation."""

from dataclasses import dataclass, field

import pytest

from seafuse_common.config import ConfigError, describe, flatten, format_config, from_flat, require


@dataclass
class Inner:
    voxel_size: float = 0.5
    """Voxel edge, metres."""
    max_iterations: int = 30
    """Iteration cap."""

    def validate(self):
        require(self.voxel_size > 0, "inner.voxel_size must be > 0")


@dataclass
class Outer:
    name: str = "icp"
    """Name of the thing."""
    enabled: bool = True
    """Switch."""
    band: tuple[float, float] = (0.1, 2.0)
    """Range band, metres."""
    inner: Inner = field(default_factory=Inner)


def test_flatten_and_describe_use_dotted_names_and_docstrings():
    flat = flatten(Outer())
    assert flat == {
        "name": "icp",
        "enabled": True,
        "band": [0.1, 2.0],
        "inner.voxel_size": 0.5,
        "inner.max_iterations": 30,
    }
    docs = describe(Outer)
    assert docs["inner.voxel_size"] == "Voxel edge, metres."
    assert docs["band"] == "Range band, metres."


def test_from_flat_coerces_and_validates():
    cfg = from_flat(Outer, {"inner.voxel_size": 1, "band": [0.0, 5.0]})
    assert cfg.inner.voxel_size == 1.0 and isinstance(cfg.inner.voxel_size, float)
    assert cfg.band == (0.0, 5.0)
    with pytest.raises(ConfigError, match="inner.voxel_size must be > 0"):
        from_flat(Outer, {"inner.voxel_size": -1.0})
    with pytest.raises(ConfigError, match="inner.max_iterations: expected an integer"):
        from_flat(Outer, {"inner.max_iterations": 2.5})
    with pytest.raises(ConfigError, match="unknown parameter"):
        from_flat(Outer, {"inner.typo": 1})
    with pytest.raises(ConfigError, match="expected 2 values"):
        from_flat(Outer, {"band": [1.0]})


def test_format_config_lists_every_leaf():
    text = format_config(Outer())
    assert "inner.max_iterations: 30" in text and "name: 'icp'" in text
