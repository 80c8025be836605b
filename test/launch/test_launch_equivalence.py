"""Both launch paths start the same graph: launch/*.launch.py (ros2 launch) and run_graph (pip).

`ros2 launch` is not installable from the registries this project builds from, so the launch files are
executed here against recording doubles of the few launch / launch_ros classes they use; the doubles
keep every constructor argument, and the test runs the launch description's OpaqueFunction with the
launch configurations launch would hold (argument given on the command line, else the
DeclareLaunchArgument default). The launch files are the installed ones (share/gesture_bringup/launch).
"""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import types
from pathlib import Path
from typing import Any

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory

from gesture_bringup import graph_spec

REPO = Path(__file__).resolve().parents[2]
SHARE = Path(get_package_share_directory("gesture_bringup"))
RUN_GRAPH = [sys.executable, "-m", "gesture_bringup.run_graph"]


class _Recorded:
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args
        self.kwargs = kwargs


class LaunchDescription(_Recorded):
    pass


class DeclareLaunchArgument(_Recorded):
    pass


class OpaqueFunction(_Recorded):
    pass


class RegisterEventHandler(_Recorded):
    pass


class TimerAction(_Recorded):
    pass


class EmitEvent(_Recorded):
    pass


class OnProcessExit(_Recorded):
    pass


class Shutdown(_Recorded):
    pass


class LaunchContext:
    def __init__(self, launch_configurations: dict[str, str], is_shutdown: bool = False) -> None:
        self.launch_configurations = launch_configurations
        self.is_shutdown = is_shutdown


class Node(_Recorded):
    pass


class ProcessExited:
    def __init__(self, returncode: int) -> None:
        self.returncode = returncode


@pytest.fixture
def launch_doubles(monkeypatch: pytest.MonkeyPatch) -> None:
    modules = {
        "launch": {"LaunchDescription": LaunchDescription, "LaunchContext": LaunchContext},
        "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument, "OpaqueFunction": OpaqueFunction,
                           "RegisterEventHandler": RegisterEventHandler, "TimerAction": TimerAction,
                           "EmitEvent": EmitEvent},
        "launch.event_handlers": {"OnProcessExit": OnProcessExit},
        "launch.events": {"Shutdown": Shutdown},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Node},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        for key, value in attrs.items():
            setattr(module, key, value)
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.delitem(sys.modules, "gesture_bringup.graph_launch", raising=False)


def _load_launch_file(path: Path) -> LaunchDescription:
    spec = importlib.util.spec_from_file_location(f"launchfile_{path.stem.replace('.', '_')}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _launched(path: Path, arguments: dict[str, str]) -> list[Any]:
    """The actions the launch file's OpaqueFunction returns for these command-line arguments."""
    actions = _load_launch_file(path).args[0]
    configurations = {a.args[0]: a.kwargs["default_value"] for a in actions if isinstance(a, DeclareLaunchArgument)}
    configurations.update(arguments)
    [opaque] = [a for a in actions if isinstance(a, OpaqueFunction)]
    return opaque.kwargs["function"](LaunchContext(configurations), *opaque.kwargs["args"])


def _from_launch_file(path: Path, arguments: dict[str, str]) -> dict[str, dict[str, Any]]:
    nodes = {}
    for action in _launched(path, arguments):
        if not isinstance(action, Node):
            continue
        params_file, overrides = action.kwargs["parameters"]
        nodes[action.kwargs["name"]] = {
            "package": action.kwargs["package"],
            "executable": action.kwargs["executable"],
            "params_file": str(params_file),
            "remappings": [tuple(r) for r in action.kwargs["remappings"]],
            "parameters": overrides,
        }
    return nodes


def _from_run_graph(graph: str, arguments: dict[str, str]) -> dict[str, dict[str, Any]]:
    cli = [*RUN_GRAPH, graph, "--dry-run"]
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
                parameters[key] = yaml.safe_load(text)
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
@pytest.mark.parametrize("arguments", [{}, {"use_sim_time": "true", "video_path": "/tmp/out.mp4", "duration_s": "2.5",
                                        "replay_topics": "/speech/syllables, /audio"}])
def test_launch_file_and_pip_launcher_start_the_same_graph(
    launch_doubles: None, graph: str, arguments: dict[str, str]
) -> None:
    from_launch = _from_launch_file(SHARE / "launch" / f"{graph}.launch.py", arguments)
    from_pip = _from_run_graph(graph, arguments)
    assert from_launch == from_pip
    assert set(from_launch) == set(graph_spec.load_graph().graphs[graph])


def test_every_graph_has_a_launch_file_and_existing_params_files() -> None:
    spec = graph_spec.load_graph()
    for graph in spec.graphs:
        assert (SHARE / "launch" / f"{graph}.launch.py").is_file(), graph
        for node in spec.nodes_of(graph):
            assert node.params_file.is_file(), f"{node.name}: missing {node.params_file}"


def test_params_files_configure_the_node_names_of_the_graph() -> None:
    """A params file keyed by another node name would silently not apply."""
    spec = graph_spec.load_graph()
    for graph in spec.graphs:
        for node in spec.nodes_of(graph):
            data = yaml.safe_load(node.params_file.read_text())
            assert set(data) <= {node.name, "/**"}, f"{node.params_file}: keys {sorted(data)}"
            section = data.get(node.name, data.get("/**"))
            assert "ros__parameters" in section


def test_bad_launch_argument_is_refused_with_its_name() -> None:
    result = subprocess.run(
        [*RUN_GRAPH, "sim", "--dry-run", "use_sim_time:=maybe"],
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


def test_misspelt_launch_argument_stops_the_launch_file_with_the_pip_launchers_message(launch_doubles: None) -> None:
    with pytest.raises(graph_spec.GraphSpecError) as from_launch:
        _launched(SHARE / "launch" / "demo.launch.py", {"vidoe_path": "out.mp4"})
    from_pip = subprocess.run([*RUN_GRAPH, "demo", "--dry-run", "vidoe_path:=out.mp4"], capture_output=True, text=True)
    assert from_pip.returncode == 2
    assert "unknown launch argument(s) ['vidoe_path']" in str(from_launch.value)
    assert from_pip.stderr.strip().splitlines()[-1] == f"run_graph: {from_launch.value}"
    # what ros2 launch --launch-prefix sets is not an argument of the graph
    assert _launched(SHARE / "launch" / "sim.launch.py", {"launch-prefix": "gdb -ex run --args"})


@pytest.mark.parametrize(("entry", "message"), [
    ("starts_last: 1", r"nodes.a.starts_last: expected true or false, got 1"),
    ("inputs: syllables", r"nodes.a.inputs: expected a list of topic names"),
])
def test_malformed_readiness_fields_name_the_field(tmp_path: Path, entry: str, message: str) -> None:
    bad = tmp_path / "config" / "graph.yaml"
    bad.parent.mkdir()
    bad.write_text(f"format_version: 1\nnodes:\n  a: {{package: p, executable: e, params_file: x.yaml, {entry}}}\n"
                   "graphs: {g: [a]}\n")
    with pytest.raises(graph_spec.GraphSpecError, match=message):
        graph_spec.load_graph(bad)


@pytest.mark.parametrize("graph", GRAPHS)
def test_launch_ends_when_a_node_exits_and_fails_when_one_fails(launch_doubles: None, graph: str) -> None:
    """Every node's exit is handled: a normal exit shuts the launch down after shutdown_delay_s, a failure
    raises (launch logs it and exits 1), an exit caused by the shutdown itself is left alone."""
    actions = _launched(SHARE / "launch" / f"{graph}.launch.py", {})
    nodes = [a for a in actions if isinstance(a, Node)]
    handlers = [a.args[0] for a in actions if isinstance(a, RegisterEventHandler)]
    assert [h.kwargs["target_action"] for h in handlers] == nodes
    # each handler precedes its node: an immediate exit is seen too
    assert all(actions.index(a) < actions.index(a.args[0].kwargs["target_action"])
               for a in actions if isinstance(a, RegisterEventHandler))
    delay = graph_spec.load_graph().shutdown_delay_s
    for handler, node in zip(handlers, nodes, strict=True):
        assert node.kwargs["sigterm_timeout"] == str(graph_spec.STOP_GRACE_S)  # run_graph's grace too
        on_exit = handler.kwargs["on_exit"]
        [timer] = on_exit(ProcessExited(0), LaunchContext({}))
        assert isinstance(timer, TimerAction) and timer.kwargs["period"] == delay
        [emit] = timer.kwargs["actions"]
        assert isinstance(emit.kwargs["event"], Shutdown)
        assert node.kwargs["name"] in emit.kwargs["event"].kwargs["reason"]
        with pytest.raises(RuntimeError, match=f"node {node.kwargs['name']} exited with code 3"):
            on_exit(ProcessExited(3), LaunchContext({}))
        assert on_exit(ProcessExited(-2), LaunchContext({}, is_shutdown=True)) is None


def test_replay_publishes_only_the_syllables_unless_told() -> None:
    spec = graph_spec.load_graph()
    assert spec.parameter_overrides("replay")["bag_player"]["topics"] == ["/speech/syllables"]
    chosen = spec.parameter_overrides("replay", {"replay_topics": "/speech/syllables,/audio"})
    assert chosen["bag_player"]["topics"] == ["/speech/syllables", "/audio"]
    # empty: every recorded topic (the player skips "" entries; an empty list would have no type)
    assert spec.parameter_overrides("replay", {"replay_topics": ""})["bag_player"]["topics"] == [""]


def test_help_lists_graphs_and_launch_arguments() -> None:
    result = subprocess.run([*RUN_GRAPH, "--help"], capture_output=True, text=True, check=True)
    spec = graph_spec.load_graph()
    for graph, members in spec.graphs.items():
        assert f"{graph:10s} {', '.join(members)}" in result.stdout
    for arg in spec.arguments.values():
        assert f"{arg.name} ({arg.value_type}, default {arg.default!r})" in result.stdout


def test_graph_and_parameter_files_come_from_the_installed_share_directory() -> None:
    spec = graph_spec.load_graph()
    assert spec.source == SHARE / "config" / "graph.yaml"
    for node in spec.nodes.values():
        assert node.params_file.parent == SHARE / "config", node.name
        assert node.params_file.read_bytes() == (REPO / "config" / node.params_file.name).read_bytes()


@pytest.mark.ros
@pytest.mark.slow
def test_pip_launcher_runs_the_sim_graph_until_it_ends_by_itself(tmp_path: Path) -> None:
    """The pip path really starts the graph: the simulator is ready (subscribed to its input in the ROS
    graph), runs its duration, writes its MP4, and its exit ends the run with code 0. Outside the checkout
    and without GESTURE_ROOT: the graph, the parameter files and the character come from the install."""
    video = tmp_path / "sim.mp4"
    env = {k: v for k, v in os.environ.items() if k != "GESTURE_ROOT"}
    result = subprocess.run(
        [*RUN_GRAPH, "sim", "duration_s:=4.0", f"video_path:={video}"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    ready = lines.index("[run_graph] ready (subscribed): simulator on /joint_trajectory")
    assert lines.index("[run_graph] node simulator finished; stopping the graph") > ready
    assert video.is_file() and video.stat().st_size > 1000


@pytest.mark.ros
@pytest.mark.slow
def test_pip_launcher_exits_non_zero_with_the_failing_node_as_the_last_line(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "run_graph.py"), "sim", "duration_s:=-1.0"],
        capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 1, result.stdout + result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("run_graph: node simulator exited with code ")


@pytest.mark.ros
@pytest.mark.slow
def test_pip_launcher_stops_the_graph_on_ctrl_c_with_code_zero() -> None:
    """A graph without a natural end (the simulator running forever) stops on SIGINT, every node cleanly."""
    process = subprocess.Popen([*RUN_GRAPH, "sim"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert process.stdout is not None
    lines = []
    for line in process.stdout:
        lines.append(line)
        if line.startswith("[run_graph] ready (subscribed): simulator"):
            break
    process.send_signal(signal.SIGINT)
    output, _ = process.communicate(timeout=60)
    assert process.returncode == 0, "".join(lines) + output
    assert "[run_graph] stopped; stopping the graph" in output
