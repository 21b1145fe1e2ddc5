"""Suite files: which nodes to start, with which parameters, remaps and respawn policy.

A suite file is YAML (schema in docs/launch.md)::

    suite: usv
    shutdown_timeout_s: 10.0
    defaults: {respawn: true, respawn_delay: 2.0, max_respawns: 5}
    nodes:
      icp:
        executable: icp_node
        class: seafuse_fusion.nodes.icp_node:IcpNode
        params_files: [icp.yaml]
        parameters: {node.diagnostics_period_s: 0.5}
        remappings: {/lidar/points: /os1/points}

Loading checks everything that can be checked without starting a process (types, unknown keys,
parameter files exist and are ROS 2 params files) and raises SuiteError with the offending key.
"""

from __future__ import annotations

import dataclasses
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from seafuse_common.config import ConfigError, require

_LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_CLASS_PATH = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")


class SuiteError(ConfigError):
    """The suite file is missing, not valid YAML, or does not follow the schema."""


@dataclass
class ParamsFile:
    """One ROS 2 parameters file (``node_name: {ros__parameters: {...}}``)."""

    path: str = ""
    """Path; relative paths are resolved against the suite file's folder."""
    optional: bool = False
    """Skip the file (with a note) instead of failing when it does not exist."""

    def validate(self) -> None:
        require(bool(self.path), "params_files: empty path")


@dataclass
class RespawnPolicy:
    """What the launcher does when a node process exits on its own."""

    respawn: bool = False
    """Restart the node when it exits unexpectedly (any exit not caused by the launcher, except code 2)."""
    respawn_delay: float = 1.0
    """Seconds to wait before restarting it."""
    max_respawns: int = 5
    """Restarts allowed over the whole run; -1 = unlimited."""

    def validate(self) -> None:
        require(self.respawn_delay >= 0, "respawn_delay must be >= 0")
        require(self.max_respawns >= -1, "max_respawns must be >= -1 (-1 = unlimited)")


@dataclass
class NodeSpec:
    """One node of the suite."""

    label: str = ""
    """Key under `nodes:`; prefixes the node's log lines."""
    executable: str = ""
    """Program on PATH (or a path) started in process mode, e.g. icp_node."""
    node_class: str = ""
    """`module:Class` of the node (YAML key `class`), for --single-process and process mode without an executable."""
    node_name: str = ""
    """Rename the node (`-r __node:=NAME`); empty keeps the class's own name."""
    namespace: str = ""
    """Push the node into a namespace (`-r __ns:=/NS`); empty = root."""
    params_files: list[ParamsFile] = field(default_factory=list)
    """ROS 2 parameter files passed as `--params-file`, in order (later ones win)."""
    parameters: dict[str, Any] = field(default_factory=dict)
    """Inline parameter overrides (dotted names), applied after the files."""
    remappings: dict[str, str] = field(default_factory=dict)
    """Topic/service remaps `from: to` (`-r from:=to`)."""
    enclave: str = ""
    """SROS2 security enclave of the process (`--enclave /seafuse/icp`, docs/security.md); empty = none."""
    arguments: list[str] = field(default_factory=list)
    """Extra command-line arguments placed before `--ros-args`."""
    env: dict[str, str] = field(default_factory=dict)
    """Extra environment variables for this node's process."""
    nice: int = 0
    """CPU niceness of the node's process, 0..19 (Linux `nice -n`; its threads inherit it)."""
    policy: RespawnPolicy = field(default_factory=RespawnPolicy)
    """Respawn policy (YAML keys respawn, respawn_delay, max_respawns)."""
    required: bool = False
    """When this node ends for good (exits and is not respawned), shut the whole suite down."""
    enabled: bool = True
    """False leaves the node out of the suite."""

    def validate(self) -> None:
        require(bool(_LABEL.match(self.label)), f"nodes.{self.label}: label must match {_LABEL.pattern}")
        require(bool(self.executable or self.node_class), f"nodes.{self.label}: give an `executable` or a `class`")
        require(
            not self.node_class or bool(_CLASS_PATH.match(self.node_class)),
            f"nodes.{self.label}.class: expected 'package.module:Class', got {self.node_class!r}",
        )
        require(
            not self.namespace or self.namespace.startswith("/"), f"nodes.{self.label}.namespace must start with '/'"
        )
        require(not self.enclave or self.enclave.startswith("/"), f"nodes.{self.label}.enclave must start with '/'")
        # Raising a priority (negative nice) needs privileges an onboard user should not run with.
        require(0 <= self.nice <= 19, f"nodes.{self.label}.nice must be in 0..19, got {self.nice}")
        self.policy.validate()


@dataclass
class Suite:
    """A set of nodes started and stopped together."""

    name: str = ""
    """Suite name (YAML key `suite`)."""
    description: str = ""
    """One line for humans."""
    shutdown_timeout_s: float = 10.0
    """After SIGINT, wait this long before SIGTERM, and as long again before SIGKILL."""
    env: dict[str, str] = field(default_factory=dict)
    """Extra environment variables for every node."""
    dds_profile: str = "auto"
    """Fast DDS transports: 'auto' (UDP only unless you set a profile), 'none', or an XML profile path."""
    nodes: list[NodeSpec] = field(default_factory=list)
    """The nodes, in start order."""
    source: str = ""
    """Path of the suite file it was loaded from."""

    def validate(self) -> None:
        require(self.shutdown_timeout_s > 0, "shutdown_timeout_s must be > 0")
        require(bool(self.nodes), "nodes: the suite has no enabled node")
        for node in self.nodes:
            node.validate()

    def select(self, labels: list[str]) -> Suite:
        """A copy keeping only the given node labels (unknown labels are an error)."""
        known = {n.label for n in self.nodes}
        unknown = sorted(set(labels) - known)
        require(not unknown, f"unknown node(s) {unknown}; the suite has {sorted(known)}")
        return dataclasses.replace(self, nodes=[n for n in self.nodes if n.label in labels])


_SUITE_KEYS = {"suite", "description", "shutdown_timeout_s", "env", "dds_profile", "defaults", "nodes"}
_NODE_KEYS = {
    "executable",
    "class",
    "node_name",
    "namespace",
    "params_files",
    "parameters",
    "remappings",
    "enclave",
    "arguments",
    "env",
    "nice",
    "respawn",
    "respawn_delay",
    "max_respawns",
    "required",
    "enabled",
}


def resolve_suite_path(name: str | os.PathLike) -> Path:
    """A path as given, or else a file of that name in $SEAFUSE_ROOT/ros_ws/config/."""
    path = Path(name)
    if path.exists() or path.is_absolute():
        return path
    root = os.environ.get("SEAFUSE_ROOT")
    if root:
        for candidate in (Path(root) / "ros_ws" / "config" / path, Path(root) / "ros_ws" / "config" / f"{path}.yaml"):
            if candidate.exists():
                return candidate
    return path


def load_suite(path: str | os.PathLike) -> Suite:
    """Read and check a suite file; raises SuiteError naming the problem."""
    path = resolve_suite_path(path)
    try:
        raw = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise SuiteError(f"suite file not found: {path}") from None
    except (OSError, yaml.YAMLError) as exc:
        raise SuiteError(f"cannot read suite file {path}: {exc}") from None
    return parse_suite(raw, base_dir=Path(path).resolve().parent, source=str(path))


def parse_suite(raw: Any, *, base_dir: Path, source: str = "<suite>") -> Suite:
    """Build a Suite from the parsed YAML document."""
    _require_mapping(raw, "suite file", source)
    _no_unknown(raw, _SUITE_KEYS, "", source)
    defaults = raw.get("defaults") or {}
    _require_mapping(defaults, "defaults", source)
    _no_unknown(defaults, _NODE_KEYS, "defaults.", source)
    nodes_raw = raw.get("nodes")
    _require_mapping(nodes_raw, "nodes", source)
    nodes = []
    for label, body in nodes_raw.items():
        body = {} if body is None else body
        _require_mapping(body, f"nodes.{label}", source)
        _no_unknown(body, _NODE_KEYS, f"nodes.{label}.", source)
        merged = _merge(defaults, body)
        if not _typed(merged, "enabled", bool, True, f"nodes.{label}", source):
            continue
        nodes.append(_node(str(label), merged, base_dir, source))
    suite = Suite(
        name=str(raw.get("suite") or Path(source).stem),
        description=str(raw.get("description") or ""),
        shutdown_timeout_s=float(_typed(raw, "shutdown_timeout_s", (int, float), 10.0, "", source)),
        env=_str_map(raw.get("env"), "env", source),
        dds_profile=_dds_profile(raw.get("dds_profile", "auto"), base_dir, source),
        nodes=nodes,
        source=source,
    )
    try:
        suite.validate()
    except SuiteError:
        raise
    except ConfigError as exc:
        raise SuiteError(f"{source}: {exc}") from None
    return suite


def _dds_profile(value: Any, base_dir: Path, source: str) -> str:
    """The suite's dds_profile: auto, none, or an existing XML file (relative to the suite file)."""
    if value in ("auto", "none"):
        return value
    if not isinstance(value, str) or not value:
        raise SuiteError(f"{source}: dds_profile must be auto, none or the path of a Fast DDS XML profile")
    path = (base_dir / value).resolve()
    if not path.is_file():
        raise SuiteError(f"{source}: dds_profile {value!r}: no such file ({path})")
    return str(path)


def _merge(defaults: dict, body: dict) -> dict:
    """Node keys override defaults; mapping-valued keys (parameters, env, remappings) are merged."""
    out = dict(defaults)
    for key, value in body.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = value
    return out


def _node(label: str, raw: dict, base_dir: Path, source: str) -> NodeSpec:
    where = f"nodes.{label}"
    files = raw.get("params_files") or []
    if not isinstance(files, list):
        raise SuiteError(f"{source}: {where}.params_files must be a list")
    policy = RespawnPolicy(
        respawn=_typed(raw, "respawn", bool, False, where, source),
        respawn_delay=float(_typed(raw, "respawn_delay", (int, float), 1.0, where, source)),
        max_respawns=_typed(raw, "max_respawns", int, 5, where, source),
    )
    arguments = raw.get("arguments") or []
    if not isinstance(arguments, list):
        raise SuiteError(f"{source}: {where}.arguments must be a list")
    return NodeSpec(
        label=label,
        executable=_typed(raw, "executable", str, "", where, source),
        node_class=_typed(raw, "class", str, "", where, source),
        node_name=_typed(raw, "node_name", str, "", where, source),
        namespace=_typed(raw, "namespace", str, "", where, source),
        params_files=[_params_file(f, base_dir, f"{where}.params_files[{i}]", source) for i, f in enumerate(files)],
        parameters=_flat_parameters(raw.get("parameters") or {}, f"{where}.parameters", source),
        remappings=_str_map(raw.get("remappings"), f"{where}.remappings", source),
        enclave=_typed(raw, "enclave", str, "", where, source),
        arguments=[str(a) for a in arguments],
        env=_str_map(raw.get("env"), f"{where}.env", source),
        nice=_typed(raw, "nice", int, 0, where, source),
        policy=policy,
        required=_typed(raw, "required", bool, False, where, source),
    )


def _params_file(raw: Any, base_dir: Path, where: str, source: str) -> ParamsFile:
    entry = ParamsFile(path=raw) if isinstance(raw, str) else None
    if isinstance(raw, dict) and set(raw) <= {"path", "optional"} and isinstance(raw.get("path"), str):
        entry = ParamsFile(path=raw["path"], optional=bool(raw.get("optional", False)))
    if entry is None:
        raise SuiteError(f"{source}: {where}: expected a path or {{path: ..., optional: true}}, got {raw!r}")
    path = Path(os.path.expandvars(entry.path))
    entry.path = str(path if path.is_absolute() else (base_dir / path).resolve())
    if not Path(entry.path).exists():
        if entry.optional:
            return entry
        raise SuiteError(f"{source}: {where}: parameter file not found: {entry.path}")
    check_params_file(Path(entry.path), where=f"{source}: {where}")
    return entry


def check_params_file(path: Path, *, where: str) -> None:
    """A ROS 2 params file maps node names (or /**) to {ros__parameters: {...}}."""
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise SuiteError(f"{where}: cannot read {path}: {exc}") from None
    if not isinstance(doc, dict) or not doc:
        raise SuiteError(f"{where}: {path} is not a ROS 2 params file (expected `node_name: {{ros__parameters: ...}}`)")
    for node, body in doc.items():
        if not isinstance(body, dict) or "ros__parameters" not in body:
            raise SuiteError(f"{where}: {path}: section {node!r} has no `ros__parameters` mapping")


def _flat_parameters(raw: Any, where: str, source: str, prefix: str = "") -> dict[str, Any]:
    """Nested mappings become dotted names, as in ROS params files."""
    _require_mapping(raw, where, source)
    out: dict[str, Any] = {}
    for key, value in raw.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flat_parameters(value, where, source, prefix=name + "."))
        elif value is None:
            raise SuiteError(f"{source}: {where}.{name}: empty value (ROS parameters cannot be null)")
        else:
            out[name] = value
    return out


def _str_map(raw: Any, where: str, source: str) -> dict[str, str]:
    if raw is None:
        return {}
    _require_mapping(raw, where, source)
    for key, value in raw.items():
        if isinstance(value, (dict, list)) or value is None:
            raise SuiteError(f"{source}: {where}.{key}: expected a string value, got {value!r}")
    return {str(k): str(v) for k, v in raw.items()}


def _typed(raw: dict, key: str, types, default, where: str, source: str):
    value = raw.get(key, default)
    bad_bool = isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,))
    if not isinstance(value, types) or bad_bool:
        name = types.__name__ if isinstance(types, type) else "number"
        dotted = f"{where}.{key}" if where else key
        raise SuiteError(f"{source}: {dotted}: expected {name}, got {value!r}")
    return value


def _require_mapping(raw: Any, where: str, source: str) -> None:
    if not isinstance(raw, dict):
        raise SuiteError(f"{source}: {where} must be a mapping, got {type(raw).__name__}")


def _no_unknown(raw: dict, known: set[str], where: str, source: str) -> None:
    unknown = sorted(str(k) for k in raw if k not in known)
    if unknown:
        raise SuiteError(f"{source}: unknown key(s) {', '.join(where + k for k in unknown)}; allowed: {sorted(known)}")
