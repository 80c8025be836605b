"""A ROS 2 LaunchDescription built from the pipeline's graph file (config/graph.yaml).

The launch arguments are declared from the graph file (``ros2 launch ... --show-args`` lists them). The nodes
are made once the arguments are known, by the same :meth:`GraphSpec.parameter_overrides` that run_graph
uses, so a misspelt argument (``vidoe_path:=``) or a wrongly typed one stops the launch before any node
starts, with run_graph's message. The run ends when one of its nodes exits (its natural end:
``exit_when_done``, the simulator's ``duration_s``): the others get the graph's ``shutdown_delay_s`` to
handle its last messages, then the launch shuts down. A node that fails (non-zero exit) ends the launch at
once, with exit code 1.

Arguments are checked against every launch configuration set, so include these launch files from another
one only with this graph's own arguments.
"""

from __future__ import annotations

from typing import Any

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler, TimerAction
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch_ros.actions import Node

from gesture_bringup.graph_spec import STOP_GRACE_S, GraphSpec, load_graph

#: launch configurations that ros2 launch itself sets (``--launch-prefix``), not arguments of the graph
LAUNCH_OWN_CONFIGURATIONS = frozenset({"launch-prefix", "launch-prefix-filter"})


class NodeFailed(RuntimeError):
    """A node of the graph exited with a non-zero code (launch logs this and exits 1)."""


def graph_launch_description(graph: str, spec: GraphSpec | None = None) -> LaunchDescription:
    spec = spec if spec is not None else load_graph()
    spec.nodes_of(graph)  # an unknown graph fails here, when the file is loaded
    actions: list[Any] = [
        DeclareLaunchArgument(arg.name, default_value=arg.default, description=arg.description)
        for arg in spec.arguments.values()
    ]
    actions.append(OpaqueFunction(function=_graph_actions, args=[spec, graph]))
    return LaunchDescription(actions)


def _graph_actions(context: LaunchContext, spec: GraphSpec, graph: str) -> list[Any]:
    """The nodes, with the parameters the given arguments set, and what ends the run."""
    # GraphSpecError (unknown or badly typed argument) ends the launch with its message, before any node
    given = {k: v for k, v in context.launch_configurations.items() if k not in LAUNCH_OWN_CONFIGURATIONS}
    overrides = spec.parameter_overrides(graph, given)
    actions: list[Any] = []
    for node in spec.nodes_of(graph):
        action = Node(
            package=node.package,
            executable=node.executable,
            name=node.name,
            parameters=[str(node.params_file), overrides[node.name]],
            remappings=list(node.remappings),
            output="screen",
            sigterm_timeout=str(STOP_GRACE_S),
        )
        # registered before the node starts, so an immediate exit is seen too
        actions.append(RegisterEventHandler(OnProcessExit(target_action=action, on_exit=_on_exit(node.name, spec))))
        actions.append(action)
    return actions


def _on_exit(name: str, spec: GraphSpec) -> Any:
    def handle(event: Any, context: LaunchContext) -> list[Any] | None:
        if context.is_shutdown:
            return None  # stopped by the shutdown itself
        if event.returncode != 0:
            raise NodeFailed(f"node {name} exited with code {event.returncode}")
        reason = f"node {name} finished; the graph's run is over"
        return [TimerAction(period=spec.shutdown_delay_s, actions=[EmitEvent(event=Shutdown(reason=reason))])]

    return handle
