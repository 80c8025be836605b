"""Every import of a package's code has its rosdep key in the package's package.xml, and every run
dependency there is imported (or listed below with the reason), so ``rosdep install --from-paths src``
installs what the code needs and nothing it does not."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest
import yaml

REPO_ROOT = Path(__file__).resolve().parent.parent
SOURCES = REPO_ROOT / "src"

#: import name -> rosdep key; rosdistro's keys as of ros/rosdistro 8468e88 (rosdep/python.yaml), its "-pip"
#: keys where it has no system package; the ones rosdistro lacks are defined in the project's rosdep.yaml
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "sklearn": "python3-sklearn",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "soundfile": "python3-soundfile",
    "imageio": "python3-imageio",
    "mujoco": "python3-mujoco-pip",
    "rosbags": "python3-rosbags-pip",
    "sounddevice": "python3-sounddevice-pip",
    "hmmlearn": "python3-hmmlearn-pip",
    "pycrfsuite": "python3-crfsuite-pip",
    "threadpoolctl": "python3-threadpoolctl-pip",
    "imageio_ffmpeg": "python3-imageio-ffmpeg-pip",
    "parselmouth": "python3-praat-parselmouth-pip",
    "tqdm": "python3-tqdm",
    "PIL": "python3-pil",
}
#: ROS packages the code imports under their own names (their rosdep key is the package name)
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "std_srvs", "sensor_msgs",
                "trajectory_msgs", "rosgraph_msgs", "action_msgs", "ament_index_python", "launch", "launch_ros"}
#: run dependencies no module imports by name, and why they are needed
NOT_IMPORTED = {
    # the recorder and player load message classes by the bag's type names (ros_conversions.message_class):
    # these are the types of the pipeline topics they record by default (bag_io.DEFAULT_TOPICS)
    "gesture_bag": {"std_msgs", "sensor_msgs", "trajectory_msgs", "gesture_interfaces"},
}
RUN_DEPENDS = ("depend", "exec_depend")


def python_packages() -> list[Path]:
    """The packages with Python code (a package of only launch and config files has no imports to compare)."""
    return sorted(path.parent for path in SOURCES.glob("*/package.xml")
                  if (path.parent / path.parent.name / "__init__.py").is_file())


def imported_modules(package_dir: Path) -> set[str]:
    """Top-level names of every absolute import in the package's code, function-local ones included."""
    names: set[str] = set()
    for path in (package_dir / package_dir.name).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {package_dir.name, "__future__"}


def run_dependencies(package_dir: Path) -> set[str]:
    root = ElementTree.parse(package_dir / "package.xml").getroot()
    return {element.text.strip() for tag in RUN_DEPENDS for element in root.iter(tag) if element.text}


def rosdep_key(module: str, first_party: set[str]) -> str:
    if module in first_party or module in ROS_PACKAGES:
        return module
    if module not in ROSDEP_KEYS:
        raise AssertionError(f"import {module!r} has no rosdep key in test_package_manifests.ROSDEP_KEYS: "
                             f"add rosdistro's key (or one in rosdep.yaml)")
    return ROSDEP_KEYS[module]


@pytest.mark.parametrize("package_dir", python_packages(), ids=lambda path: path.name)
def test_package_xml_lists_exactly_what_the_code_imports(package_dir: Path) -> None:
    first_party = {path.parent.name for path in SOURCES.glob("*/package.xml")}
    needed = {rosdep_key(module, first_party) for module in imported_modules(package_dir)}
    declared = run_dependencies(package_dir)
    missing = sorted(needed - declared)
    assert not missing, f"{package_dir.name}/package.xml lacks run dependencies {missing} that its code imports"
    unused = sorted(declared - needed - NOT_IMPORTED.get(package_dir.name, set()))
    assert not unused, f"{package_dir.name}/package.xml lists {unused}, which its code does not import"


def test_keys_missing_from_rosdistro_are_defined_in_the_projects_rosdep_file() -> None:
    local = yaml.safe_load((REPO_ROOT / "rosdep.yaml").read_text())
    declared = set().union(*(run_dependencies(package_dir) for package_dir in python_packages()))
    for key in ("python3-hmmlearn-pip", "python3-crfsuite-pip", "python3-threadpoolctl-pip",
                "python3-imageio-ffmpeg-pip", "python3-praat-parselmouth-pip"):
        assert key in local, key
        assert key in declared, f"{key} is defined in rosdep.yaml but no package.xml uses it"
        for platform in ("debian", "ubuntu"):
            assert local[key][platform]["pip"]["packages"], (key, platform)
