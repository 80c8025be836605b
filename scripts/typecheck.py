"""Run mypy on every module of the packages under src/, and on the launch helpers and scripts free of ROS.

Node modules are checked too: rclpy ships its type hints (``py.typed``) and the generated message
packages are untyped (``ignore_missing_imports``: their classes are ``Any``). ``NOT_YET`` lists the
package modules left out, each with the reason. Of launch/ and scripts/, the ones importing ROS are
left to ruff and the integration tests (mypy takes the top-level launch/ folder for the ``launch``
package, and scripts/demo.py's message handling is untyped).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

#: modules mypy does not check yet -> why
NOT_YET = {
    # mypy resolves ``launch`` to the top-level launch/ folder (ROS launch is not installed from wheels)
    "src/gesture_bringup/gesture_bringup/graph_launch.py": "imports ROS launch, which has no wheel",
}


ROS_IMPORT = re.compile(
    r"^\s*(from|import)\s+(rclpy|std_msgs|sensor_msgs|trajectory_msgs|builtin_interfaces|"
    r"rosgraph_msgs|std_srvs|gesture_interfaces|launch|launch_ros)\b",
    re.M,
)


def checked_modules(root: Path) -> list[str]:
    package_modules = [path for path in root.glob("src/*/*/**/*.py")
                       if path.name != "setup.py" and path.relative_to(root).as_posix() not in NOT_YET]
    tools = [path for path in [*root.glob("launch/*.py"), *root.glob("scripts/*.py")]
             if not path.name.endswith(".launch.py") and not ROS_IMPORT.search(path.read_text())]
    return [str(path) for path in sorted(package_modules + tools)]


def main() -> int:
    root = Path(__file__).resolve().parent.parent
    modules = checked_modules(root)
    if not modules:
        print("typecheck: no modules found", file=sys.stderr)
        return 1
    print(f"typecheck: mypy on {len(modules)} modules ({len(NOT_YET)} left out: {', '.join(NOT_YET)})")
    return subprocess.call([sys.executable, "-m", "mypy", "--config-file", str(root / "pyproject.toml"),
                            *modules])


if __name__ == "__main__":
    sys.exit(main())
