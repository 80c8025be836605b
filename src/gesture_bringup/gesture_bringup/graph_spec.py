"""The pipeline's node graph (config/graph.yaml), read without ROS.

Both ways of starting the pipeline come from this one description, so they cannot drift apart:
``launch/*.launch.py`` build ``launch_ros.actions.Node`` actions from it (see graph_launch.py) and
``run_graph`` starts the same executables with the same ``--ros-args``. The graph file and the parameter
files it names are found where this package installs them (``share/gesture_bringup/config``, through the
ament index); parameter file paths in a graph file are relative to the folder above its own.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

PACKAGE = "gesture_bringup"
#: a node that ignores SIGINT this long is sent SIGTERM (both launchers): the simulator finishing its
#: MP4 and the recorder closing its bag need more than launch's default 5 s on a loaded machine
STOP_GRACE_S = 10.0
SUPPORTED_FORMAT = 1
#: launch argument types; "str_list" is a comma-separated list of strings (a string-array parameter)
ARGUMENT_TYPES: dict[str, type] = {"bool": bool, "int": int, "float": float, "str": str, "str_list": list}
ParameterValue = bool | int | float | str | list[str]


class GraphSpecError(ValueError):
    """The graph file is malformed; the message names the file and the field."""


def share_dir() -> Path:
    """``share/gesture_bringup`` of the install (launch/, config/); GraphSpecError when it is not installed."""
    try:
        return Path(get_package_share_directory(PACKAGE))
    except PackageNotFoundError as error:
        raise GraphSpecError(f"package {PACKAGE!r} is not in the ament index (AMENT_PREFIX_PATH); build it "
                             "(bash scripts/setup.sh) and source install/setup.sh or scripts/env.sh") from error


def default_graph_file() -> Path:
    return share_dir() / "config" / "graph.yaml"


@dataclass(frozen=True)
class ArgumentSpec:
    """A launch argument and the node parameters it sets ("*" = every node of the graph)."""

    name: str
    default: str
    value_type: str
    description: str
    sets: dict[str, str]

    def convert(self, text: str) -> ParameterValue:
        """Convert a command-line string as launch_ros would for this argument's type."""
        if self.value_type == "str_list":
            # an empty list has no type in a parameter file: [""] is the empty string array (nodes skip "")
            return [item.strip() for item in text.split(",") if item.strip()] or [""]
        if self.value_type == "bool":
            lowered = text.strip().lower()
            if lowered not in ("true", "false"):
                raise GraphSpecError(f"argument {self.name}: expected true or false, got {text!r}")
            return lowered == "true"
        try:
            converted: ParameterValue = ARGUMENT_TYPES[self.value_type](text)
            return converted
        except ValueError as exc:
            raise GraphSpecError(f"argument {self.name}: expected {self.value_type}, got {text!r}") from exc


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: what to run, under which name, with which parameters and remappings."""

    name: str
    package: str
    executable: str
    params_file: Path
    remappings: tuple[tuple[str, str], ...] = field(default_factory=tuple)
    #: topics (before remapping) the node subscribes to once it is ready to work
    inputs: tuple[str, ...] = field(default_factory=tuple)
    #: a source (speech, a bag): run_graph starts it once the graph's other nodes are ready
    starts_last: bool = False
    #: the node subscribes to an input only once it has a publisher (the recorder): ready means subscribed
    #: to each input that has one
    inputs_if_published: bool = False


@dataclass(frozen=True)
class GraphSpec:
    source: Path
    nodes: dict[str, NodeSpec]
    arguments: dict[str, ArgumentSpec]
    graphs: dict[str, tuple[str, ...]]
    #: after a node exits normally, the others get this long to handle its last messages, then all stop
    shutdown_delay_s: float = 1.0

    def nodes_of(self, graph: str) -> list[NodeSpec]:
        if graph not in self.graphs:
            raise GraphSpecError(f"{self.source}: no graph {graph!r}; known: {sorted(self.graphs)}")
        return [self.nodes[name] for name in self.graphs[graph]]

    def parameter_overrides(
        self, graph: str, values: dict[str, str] | None = None
    ) -> dict[str, dict[str, ParameterValue]]:
        """Per node, the parameters the launch arguments set (defaults unless given in ``values``)."""
        values = dict(values or {})
        unknown = sorted(set(values) - set(self.arguments))
        if unknown:
            raise GraphSpecError(f"unknown launch argument(s) {unknown}; known: {sorted(self.arguments)}")
        overrides: dict[str, dict[str, ParameterValue]] = {}
        for node in self.nodes_of(graph):
            node_overrides: dict[str, ParameterValue] = {}
            for arg in self.arguments.values():
                param = arg.sets.get(node.name, arg.sets.get("*"))
                if param is not None:
                    node_overrides[param] = arg.convert(values.get(arg.name, arg.default))
            overrides[node.name] = node_overrides
        return overrides


def _require(mapping: Any, key: str, where: str, kind: type) -> Any:
    if not isinstance(mapping, dict) or key not in mapping:
        raise GraphSpecError(f"{where}: missing field {key!r}")
    value = mapping[key]
    if not isinstance(value, kind):
        raise GraphSpecError(f"{where}.{key}: expected {kind.__name__}, got {type(value).__name__}")
    return value


def load_graph(path: str | os.PathLike[str] | None = None) -> GraphSpec:
    """Read and validate a graph file (default: the installed one); its relative paths are taken from the
    folder above the file's own (the share directory, or the repository root)."""
    source = Path(path) if path is not None else default_graph_file()
    try:
        data = yaml.safe_load(source.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise GraphSpecError(f"{source}: cannot read graph file: {exc}") from exc
    where = str(source)
    version = _require(data, "format_version", where, int)
    if version != SUPPORTED_FORMAT:
        raise GraphSpecError(f"{where}: format_version {version} not supported (expected {SUPPORTED_FORMAT})")
    # not resolved: a symlink-installed graph file names the installed parameter files, not the checkout's
    root = source.absolute().parent.parent
    nodes: dict[str, NodeSpec] = {}
    for name, entry in _require(data, "nodes", where, dict).items():
        at = f"{where}: nodes.{name}"
        remaps = entry.get("remappings") or {}
        if not isinstance(remaps, dict):
            raise GraphSpecError(f"{at}.remappings: expected a mapping from topic to topic")
        flags = {key: entry.get(key, False) for key in ("starts_last", "inputs_if_published")}
        for key, flag in flags.items():
            if not isinstance(flag, bool):
                raise GraphSpecError(f"{at}.{key}: expected true or false, got {flag!r}")
        inputs = entry.get("inputs") or []
        if not isinstance(inputs, list) or not all(isinstance(t, str) for t in inputs):
            raise GraphSpecError(f"{at}.inputs: expected a list of topic names")
        nodes[name] = NodeSpec(
            name=name,
            package=_require(entry, "package", at, str),
            executable=_require(entry, "executable", at, str),
            params_file=root / _require(entry, "params_file", at, str),
            remappings=tuple((str(k), str(v)) for k, v in remaps.items()),
            inputs=tuple(inputs),
            **flags,
        )
    arguments: dict[str, ArgumentSpec] = {}
    for name, entry in (data.get("arguments") or {}).items():
        at = f"{where}: arguments.{name}"
        value_type = _require(entry, "type", at, str)
        if value_type not in ARGUMENT_TYPES:
            raise GraphSpecError(f"{at}.type: expected one of {sorted(ARGUMENT_TYPES)}, got {value_type!r}")
        sets = _require(entry, "sets", at, dict)
        for target in sets:
            if target != "*" and target not in nodes:
                raise GraphSpecError(f"{at}.sets: unknown node {target!r}")
        arguments[name] = ArgumentSpec(
            name=name,
            default=str(_require(entry, "default", at, str)),
            value_type=value_type,
            description=str(entry.get("description", "")),
            sets={str(k): str(v) for k, v in sets.items()},
        )
    graphs: dict[str, tuple[str, ...]] = {}
    for name, members in _require(data, "graphs", where, dict).items():
        if not isinstance(members, list) or not members:
            raise GraphSpecError(f"{where}: graphs.{name}: expected a non-empty list of node names")
        for member in members:
            if member not in nodes:
                raise GraphSpecError(f"{where}: graphs.{name}: unknown node {member!r}")
        graphs[name] = tuple(members)
    delay = data.get("shutdown_delay_s", 1.0)
    if isinstance(delay, bool) or not isinstance(delay, int | float) or delay < 0:
        raise GraphSpecError(f"{where}: shutdown_delay_s: expected seconds >= 0, got {delay!r}")
    return GraphSpec(source=source, nodes=nodes, arguments=arguments, graphs=graphs, shutdown_delay_s=float(delay))


def ros_arguments(node: NodeSpec, overrides: dict[str, ParameterValue]) -> list[str]:
    """The ``--ros-args`` a process needs to be this node of the graph (what launch_ros passes too)."""
    args = ["--ros-args", "-r", f"__node:={node.name}", "--params-file", str(node.params_file)]
    for source, target in node.remappings:
        args += ["-r", f"{source}:={target}"]
    for param, value in overrides.items():
        args += ["-p", f"{param}:={_yaml_value(value)}"]
    return args


def _yaml_value(value: ParameterValue) -> str:
    """A parameter value as rcl parses ``-p name:=value`` (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        # quoted so "" or "true" stay strings
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, list):
        return "[" + ", ".join(_yaml_value(item) for item in value) + "]"
    return repr(value)
