"""Build a ROS 2 LaunchDescription from the pipeline's graph file (config/graph.yaml)."""

from __future__ import annotations

import os
import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from graph_spec import ARGUMENT_TYPES, load_graph


def graph_launch_description(graph: str) -> LaunchDescription:
    spec = load_graph()
    actions: list = [
        DeclareLaunchArgument(arg.name, default_value=arg.default, description=arg.description)
        for arg in spec.arguments.values()
    ]
    for node in spec.nodes_of(graph):
        overrides = {}
        for arg in spec.arguments.values():
            param = arg.sets.get(node.name, arg.sets.get("*"))
            if param is not None:
                overrides[param] = ParameterValue(
                    LaunchConfiguration(arg.name), value_type=ARGUMENT_TYPES[arg.value_type]
                )
        actions.append(
            Node(
                package=node.package,
                executable=node.executable,
                name=node.name,
                parameters=[str(node.params_file), overrides],
                remappings=list(node.remappings),
                output="screen",
            )
        )
    return LaunchDescription(actions)
