"""The pipeline's node graph (config/graph.yaml), read without ROS.

Both ways of starting the pipeline come from this one description, so they cannot drift apart:
``launch/*.launch.py`` build ``launch_ros.actions.Node`` actions from it (see graph_launch.py) and
``scripts/run_graph.py`` starts the same executables with the same ``--ros-args``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_GRAPH_FILE = REPO_ROOT / "config" / "graph.yaml"
SUPPORTED_FORMAT = 1
ARGUMENT_TYPES: dict[str, type] = {"bool": bool, "int": int, "float": float, "str": str}


class GraphSpecError(ValueError):
    """The graph file is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class ArgumentSpec:
    """A launch argument and the node parameters it sets ("*" = every node of the graph)."""

    name: str
    default: str
    value_type: str
    description: str
    sets: dict[str, str]

    def convert(self, text: str) -> bool | int | float | str:
        """Convert a command-line string as launch_ros would for this argument's type."""
        if self.value_type == "bool":
            lowered = text.strip().lower()
            if lowered not in ("true", "false"):
                raise GraphSpecError(f"argument {self.name}: expected true or false, got {text!r}")
            return lowered == "true"
        try:
            converted: bool | int | float | str = ARGUMENT_TYPES[self.value_type](text)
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


@dataclass(frozen=True)
class GraphSpec:
    source: Path
    nodes: dict[str, NodeSpec]
    arguments: dict[str, ArgumentSpec]
    graphs: dict[str, tuple[str, ...]]

    def nodes_of(self, graph: str) -> list[NodeSpec]:
        if graph not in self.graphs:
            raise GraphSpecError(f"{self.source}: no graph {graph!r}; known: {sorted(self.graphs)}")
        return [self.nodes[name] for name in self.graphs[graph]]

    def parameter_overrides(
        self, graph: str, values: dict[str, str] | None = None
    ) -> dict[str, dict[str, bool | int | float | str]]:
        """Per node, the parameters the launch arguments set (defaults unless given in ``values``)."""
        values = dict(values or {})
        unknown = sorted(set(values) - set(self.arguments))
        if unknown:
            raise GraphSpecError(f"unknown launch argument(s) {unknown}; known: {sorted(self.arguments)}")
        overrides: dict[str, dict[str, bool | int | float | str]] = {}
        for node in self.nodes_of(graph):
            node_overrides: dict[str, bool | int | float | str] = {}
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


def load_graph(path: str | os.PathLike[str] = DEFAULT_GRAPH_FILE) -> GraphSpec:
    """Read and validate a graph file; relative paths in it are taken from the repository root."""
    source = Path(path)
    try:
        data = yaml.safe_load(source.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise GraphSpecError(f"{source}: cannot read graph file: {exc}") from exc
    where = str(source)
    version = _require(data, "format_version", where, int)
    if version != SUPPORTED_FORMAT:
        raise GraphSpecError(f"{where}: format_version {version} not supported (expected {SUPPORTED_FORMAT})")
    root = source.resolve().parent.parent
    nodes: dict[str, NodeSpec] = {}
    for name, entry in _require(data, "nodes", where, dict).items():
        at = f"{where}: nodes.{name}"
        remaps = entry.get("remappings") or {}
        if not isinstance(remaps, dict):
            raise GraphSpecError(f"{at}.remappings: expected a mapping from topic to topic")
        nodes[name] = NodeSpec(
            name=name,
            package=_require(entry, "package", at, str),
            executable=_require(entry, "executable", at, str),
            params_file=root / _require(entry, "params_file", at, str),
            remappings=tuple((str(k), str(v)) for k, v in remaps.items()),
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
    return GraphSpec(source=source, nodes=nodes, arguments=arguments, graphs=graphs)


def ros_arguments(node: NodeSpec, overrides: dict[str, bool | int | float | str]) -> list[str]:
    """The ``--ros-args`` a process needs to be this node of the graph (what launch_ros passes too)."""
    args = ["--ros-args", "-r", f"__node:={node.name}", "--params-file", str(node.params_file)]
    for source, target in node.remappings:
        args += ["-r", f"{source}:={target}"]
    for param, value in overrides.items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, str):
            # rcl parses -p values as YAML: quote strings so "" or "true" stay strings
            text = "'" + value.replace("'", "''") + "'"
        else:
            text = repr(value)
        args += ["-p", f"{param}:={text}"]
    return args
