"""Every node's ``--help``: its description and parameter table, exit status 0, and nothing started (no ROS
context, no files: the recorder creates no bag folder)."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

NODES = [
    ("gesture_model.model_node", "gesture_model"),
    ("gesture_sim.simulator_node", "simulator"),
    ("gesture_bag.player_node", "bag_player"),
    ("gesture_bag.recorder_node", "bag_recorder"),
    ("prosody_audio.prosody_node", "prosody_audio"),
    ("motion_planner.planner_node", "motion_planner"),
]


@pytest.mark.parametrize(("module_name", "program"), NODES)
def test_help_prints_the_parameter_table_and_starts_nothing(module_name: str, program: str, tmp_path: Path) -> None:
    module = importlib.import_module(module_name)
    result = subprocess.run([sys.executable, "-m", module_name, "--help", "--ros-args", "-p", "output:=x"],
                            cwd=tmp_path, env=os.environ.copy(), capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == (module.__doc__ or "").strip().split("\n\n")[0].splitlines()[0]
    assert f"usage: {program} " in result.stdout
    listed = {line.split()[0] for line in lines if line.startswith("  ") and not line.startswith("      ")}
    assert {param.name for param in module.PARAMETERS} <= listed
    for param in module.PARAMETERS:
        row = next(line for line in lines if line.split()[:1] == [param.name])
        assert param.type_name() in row and ("read-only" in row) == param.read_only, row
    assert list(tmp_path.iterdir()) == []  # no bag, no snapshot folder, nothing
    assert "[INFO]" not in result.stderr and "Traceback" not in result.stderr
