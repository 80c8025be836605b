"""Both launch paths start the same graph: launch/*.launch.py (ros2 launch) and scripts/run_graph.py.

`ros2 launch` is not installable from the registries this project builds from, so the launch files are
executed here against recording doubles of the few launch / launch_ros classes they use; the doubles
keep every constructor argument, and the test resolves LaunchConfiguration values the way launch does
(argument given on the command line, else the DeclareLaunchArgument default).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import types
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "launch"))
import graph_spec  # noqa: E402


class _Recorded:
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args
        self.kwargs = kwargs


class LaunchDescription(_Recorded):
    pass


class DeclareLaunchArgument(_Recorded):
    pass


class LaunchConfiguration(_Recorded):
    pass


class Node(_Recorded):
    pass


class ParameterValue(_Recorded):
    pass


@pytest.fixture
def launch_doubles(monkeypatch: pytest.MonkeyPatch) -> None:
    modules = {
        "launch": {"LaunchDescription": LaunchDescription},
        "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Node},
        "launch_ros.parameter_descriptions": {"ParameterValue": ParameterValue},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        for key, value in attrs.items():
            setattr(module, key, value)
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.delitem(sys.modules, "graph_launch", raising=False)


def _load_launch_file(path: Path) -> LaunchDescription:
    spec = importlib.util.spec_from_file_location(f"launchfile_{path.stem.replace('.', '_')}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _resolve(value: Any, arguments: dict[str, str], defaults: dict[str, str]) -> Any:
    if isinstance(value, ParameterValue):
        config = value.args[0]
        assert isinstance(config, LaunchConfiguration)
        name = config.args[0]
        text = arguments.get(name, defaults[name])
        value_type = value.kwargs["value_type"]
        if value_type is bool:
            return text.lower() == "true"
        return value_type(text)
    return value


def _from_launch_file(path: Path, arguments: dict[str, str]) -> dict[str, dict[str, Any]]:
    description = _load_launch_file(path)
    actions = description.args[0]
    defaults = {a.args[0]: a.kwargs["default_value"] for a in actions if isinstance(a, DeclareLaunchArgument)}
    nodes = {}
    for action in actions:
        if not isinstance(action, Node):
            continue
        params_file, overrides = action.kwargs["parameters"]
        nodes[action.kwargs["name"]] = {
            "package": action.kwargs["package"],
            "executable": action.kwargs["executable"],
            "params_file": str(params_file),
            "remappings": [tuple(r) for r in action.kwargs["remappings"]],
            "parameters": {k: _resolve(v, arguments, defaults) for k, v in overrides.items()},
        }
    return nodes


def _from_run_graph(graph: str, arguments: dict[str, str]) -> dict[str, dict[str, Any]]:
    cli = [sys.executable, str(REPO / "scripts" / "run_graph.py"), graph, "--dry-run"]
    cli += [f"{k}:={v}" for k, v in arguments.items()]
    commands = json.loads(subprocess.run(cli, check=True, capture_output=True, text=True).stdout)
    nodes = {}
    for command in commands:
        ros_args = command["ros_args"]
        assert ros_args[0] == "--ros-args"
        pairs = list(zip(ros_args[1::2], ros_args[2::2], strict=True))
        remaps = [tuple(v.split(":=", 1)) for flag, v in pairs if flag == "-r"]
        node_name = [target for source, target in remaps if source == "__node"]
        parameters = {}
        for flag, value in pairs:
            if flag == "-p":
                key, text = value.split(":=", 1)
                parameters[key] = __import__("yaml").safe_load(text)
        nodes[node_name[0]] = {
            "package": command["package"],
            "executable": command["executable"],
            "params_file": next(v for flag, v in pairs if flag == "--params-file"),
            "remappings": [r for r in remaps if r[0] != "__node"],
            "parameters": parameters,
        }
    return nodes


GRAPHS = sorted(graph_spec.load_graph().graphs)


@pytest.mark.parametrize("graph", GRAPHS)
@pytest.mark.parametrize("arguments", [{}, {"use_sim_time": "true", "video_path": "/tmp/out.mp4", "duration_s": "2.5"}])
def test_launch_file_and_pip_launcher_start_the_same_graph(
    launch_doubles: None, graph: str, arguments: dict[str, str]
) -> None:
    from_launch = _from_launch_file(REPO / "launch" / f"{graph}.launch.py", arguments)
    from_pip = _from_run_graph(graph, arguments)
    assert from_launch == from_pip
    assert set(from_launch) == set(graph_spec.load_graph().graphs[graph])


def test_every_graph_has_a_launch_file_and_existing_params_files() -> None:
    spec = graph_spec.load_graph()
    for graph in spec.graphs:
        assert (REPO / "launch" / f"{graph}.launch.py").is_file(), graph
        for node in spec.nodes_of(graph):
            assert node.params_file.is_file(), f"{node.name}: missing {node.params_file}"


def test_params_files_configure_the_node_names_of_the_graph() -> None:
    """A params file keyed by another node name would silently not apply."""
    yaml = pytest.importorskip("yaml")
    spec = graph_spec.load_graph()
    for graph in spec.graphs:
        for node in spec.nodes_of(graph):
            data = yaml.safe_load(node.params_file.read_text())
            assert set(data) <= {node.name, "/**"}, f"{node.params_file}: keys {sorted(data)}"
            section = data.get(node.name, data.get("/**"))
            assert "ros__parameters" in section


def test_bad_launch_argument_is_refused_with_its_name() -> None:
    result = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "run_graph.py"), "sim", "--dry-run", "use_sim_time:=maybe"],
        capture_output=True, text=True,
    )
    assert result.returncode == 2
    assert "use_sim_time" in result.stderr and "maybe" in result.stderr


def test_malformed_graph_file_names_the_field(tmp_path: Path) -> None:
    bad = tmp_path / "config" / "graph.yaml"
    bad.parent.mkdir()
    bad.write_text("format_version: 1\nnodes:\n  a: {package: p}\ngraphs: {g: [a]}\n")
    with pytest.raises(graph_spec.GraphSpecError, match=r"nodes.a: missing field 'executable'"):
        graph_spec.load_graph(bad)


@pytest.mark.ros
@pytest.mark.slow
def test_pip_launcher_runs_the_sim_graph_to_completion(tmp_path: Path) -> None:
    """The pip path really starts the graph: the simulator runs its duration, writes its MP4, exits 0."""
    video = tmp_path / "sim.mp4"
    result = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "run_graph.py"), "sim", "duration_s:=1.0",
         f"video_path:={video}", "--until", "simulator"],
        capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "[simulator]" in result.stdout
    assert video.is_file() and video.stat().st_size > 1000
