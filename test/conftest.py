"""Shared test fixtures.

Every test run gets its own DDS domain and stays on localhost, so parallel runs on one machine
never see each other's topics (ROS_DOMAIN_ID is derived from the process id, 1..101). A ROS_DOMAIN_ID
already in the environment is replaced (two runs from one shell would share it); set
GESTURE_TEST_ROS_DOMAIN_ID to choose the domain.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
SHARED_DIR = Path(os.environ.get("GESTURE_SHARED_DIR", REPO_ROOT.parent / "shared"))

os.environ["ROS_DOMAIN_ID"] = os.environ.get("GESTURE_TEST_ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MUJOCO_GL", "egl")

try:
    from hypothesis import settings as _hypothesis_settings
except ImportError:  # pragma: no cover - hypothesis is pinned in requirements.txt
    _hypothesis_settings = None
if _hypothesis_settings is not None:
    # The test command runs the same property examples every time (a red CI run must mean a regression, not
    # a newly drawn example); HYPOTHESIS_PROFILE=explore draws fresh random examples, to hunt for bugs.
    _hypothesis_settings.register_profile("repeatable", derandomize=True, database=None, print_blob=True)
    _hypothesis_settings.register_profile("explore", derandomize=False, print_blob=True)
    _hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The read-only shared data folder beside the checkout (real speech and motion capture)."""
    if not (SHARED_DIR / "data").is_dir():
        pytest.skip(f"shared data folder not found at {SHARED_DIR} (set GESTURE_SHARED_DIR)")
    return SHARED_DIR


@pytest.fixture(scope="session")
def speech_dir(shared_dir: Path) -> Path:
    return shared_dir / "data" / "speech"


@pytest.fixture(scope="session")
def mocap_dir(shared_dir: Path) -> Path:
    return shared_dir / "data" / "mocap"


@pytest.fixture
def rclpy_context() -> Iterator[Any]:
    """An rclpy context of its own for one test (nodes and executors take it as ``context=``), shut down after."""
    import rclpy  # only the ROS tests need it
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)
