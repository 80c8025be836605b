"""Run mypy on every ROS-free module of the packages under src/.

A module is ROS-free when it imports neither rclpy nor generated message packages; nodes are
thin wiring around those modules and are left to ruff and the integration tests.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROS_IMPORT = re.compile(
    r"^\s*(from|import)\s+(rclpy|std_msgs|sensor_msgs|trajectory_msgs|builtin_interfaces|"
    r"rosgraph_msgs|std_srvs|gesture_interfaces|launch|launch_ros)\b",
    re.M,
)


def ros_free_modules(root: Path) -> list[str]:
    modules = []
    candidates = [*root.glob("src/*/*/**/*.py"), *root.glob("launch/*.py"), *root.glob("scripts/*.py")]
    for path in sorted(candidates):
        if path.name == "setup.py" or path.name.endswith(".launch.py") or ROS_IMPORT.search(path.read_text()):
            continue
        modules.append(str(path))
    return modules


def main() -> int:
    root = Path(__file__).resolve().parent.parent
    modules = ros_free_modules(root)
    if not modules:
        print("typecheck: no ROS-free modules found", file=sys.stderr)
        return 1
    print(f"typecheck: mypy on {len(modules)} ROS-free modules")
    return subprocess.call([sys.executable, "-m", "mypy", "--config-file", str(root / "pyproject.toml"),
                            *modules])


if __name__ == "__main__":
    sys.exit(main())
