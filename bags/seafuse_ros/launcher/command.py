"""Turn a NodeSpec into command lines and ROS arguments (no rclpy needed).

Process mode gives each process plain rules (``-r __node:=x``, ``-p name:=value``). Single-process
mode shares one rclpy context between nodes, so every rule is node-scoped (``-r node:from:=to``,
``-p node:name:=value``), which rcl supports for remaps and parameters.
"""

from __future__ import annotations

import importlib
import math
import shutil
import sys
from pathlib import Path
from typing import Any

import yaml

from seafuse_ros.launcher.suite import NodeSpec, SuiteError


def format_param_value(value: Any) -> str:
    """A parameter value as rcl parses it on the command line (YAML flow style, strings quoted
    when they would otherwise read as another type, e.g. 'true' or '1.0')."""
    if isinstance(value, float) and not math.isfinite(value):
        raise SuiteError(f"parameter value {value!r} is not finite")
    text = yaml.safe_dump(value, default_flow_style=True, width=math.inf).strip()
    return text.removesuffix("...").strip()


def existing_params_files(spec: NodeSpec) -> list[str]:
    """Parameter files that exist now (optional missing ones are skipped)."""
    return [f.path for f in spec.params_files if Path(f.path).exists()]


def ros_arguments(spec: NodeSpec) -> list[str]:
    """`--ros-args ...` for a node running alone in its process."""
    args = ["--ros-args"]
    if spec.node_name:
        args += ["-r", f"__node:={spec.node_name}"]
    if spec.namespace:
        args += ["-r", f"__ns:={spec.namespace}"]
    for path in existing_params_files(spec):
        args += ["--params-file", path]
    for name, value in spec.parameters.items():
        args += ["-p", f"{name}:={format_param_value(value)}"]
    for src, dst in spec.remappings.items():
        args += ["-r", f"{src}:={dst}"]
    if spec.enclave:
        args += ["--enclave", spec.enclave]
    return args


def process_command(spec: NodeSpec) -> list[str]:
    """The full command line of the node's process; SuiteError when the program is not found."""
    if spec.executable:
        program = shutil.which(spec.executable)
        if program is None:
            raise SuiteError(f"nodes.{spec.label}: executable {spec.executable!r} not found on PATH")
        command = [program, *spec.arguments, *ros_arguments(spec)]
    else:  # no executable: run the class alone through the single-process runner
        command = [sys.executable, "-m", "seafuse_ros.multi_node", spec.node_class, *spec.arguments]
        command += ros_arguments(spec)
    # `nice` execs the program (same pid, so signals and respawn are unchanged) with the niceness set
    # before any thread exists: every thread of the node, DDS and OpenMP included, inherits it.
    return ["nice", "-n", str(spec.nice), *command] if spec.nice else command


def import_node_class(class_path: str, *, label: str = "?") -> type:
    """Import `package.module:Class`; SuiteError naming the node when it cannot be found."""
    module_name, _, attr = class_path.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise SuiteError(f"nodes.{label}.class: cannot import {module_name!r}: {exc}") from None
    cls = getattr(module, attr, None)
    if not isinstance(cls, type):
        raise SuiteError(f"nodes.{label}.class: {module_name!r} has no class {attr!r}")
    return cls


def default_node_name(spec: NodeSpec, cls: type) -> str:
    """The name the class gives its node (its NODE_NAME attribute)."""
    name = getattr(cls, "NODE_NAME", "")
    if not name:
        raise SuiteError(f"nodes.{spec.label}: {spec.node_class} has no NODE_NAME; set node_name in the suite")
    return name


def scoped_ros_arguments(spec: NodeSpec, original_name: str) -> list[str]:
    """Node-scoped rules for one node sharing a context with others (no leading --ros-args)."""
    name = spec.node_name or original_name
    args: list[str] = []
    if spec.node_name and spec.node_name != original_name:
        args += ["-r", f"{original_name}:__node:={spec.node_name}"]
    if spec.namespace:
        args += ["-r", f"{name}:__ns:={spec.namespace}"]
    for path in existing_params_files(spec):
        args += ["--params-file", path]
    for pname, value in spec.parameters.items():
        args += ["-p", f"{name}:{pname}:={format_param_value(value)}"]
    for src, dst in spec.remappings.items():
        args += ["-r", f"{name}:{src}:={dst}"]
    return args


def shared_enclave(specs: list[NodeSpec]) -> list[str]:
    """Nodes in one process share one DDS participant, hence one enclave: they must agree."""
    enclaves = sorted({spec.enclave for spec in specs})
    if len(enclaves) > 1:
        raise SuiteError(f"--single-process: all nodes share one process and so one enclave, got {enclaves}")
    return ["--enclave", enclaves[0]] if enclaves and enclaves[0] else []


def describe_command(command: list[str]) -> str:
    """Shell-like one-liner for logs and --dry-run."""
    import shlex

    return " ".join(shlex.quote(part) for part in command)


def check_unique_names(specs: list[NodeSpec], names: list[str]) -> None:
    """Two nodes with one fully qualified name would fight over parameters and services."""
    seen: dict[str, str] = {}
    for spec, name in zip(specs, names):
        fq = f"{spec.namespace.rstrip('/')}/{name}"
        if fq in seen:
            raise SuiteError(f"nodes.{spec.label} and nodes.{seen[fq]} both run as {fq}; set node_name or namespace")
        seen[fq] = spec.label
