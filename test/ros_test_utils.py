"""Helpers shared by the tests that run ROS nodes over DDS.

Importable as ``ros_test_utils`` from any test: pyproject.toml puts ``test/`` on pytest's ``pythonpath``
(test files themselves are imported with ``--import-mode=importlib`` and are not on sys.path).

A node under test runs as its own process (``python -m <module> --ros-args ...``) with the test's
environment, so it inherits the per-run ROS_DOMAIN_ID and LOCALHOST discovery set in conftest.py.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import Executor
from rclpy.node import Node


def start_node(module: str, *parameters: str, ros_args: Sequence[str] = ()) -> subprocess.Popen[str]:
    """Start ``python -m module --ros-args [ros_args] -p parameter ...``; stdout and stderr in one text pipe.

    ``parameters`` are ``name:=value`` strings; ``ros_args`` are passed as they are (e.g. ``--params-file F``).
    """
    command = [sys.executable, "-m", module, "--ros-args", *ros_args]
    for parameter in parameters:
        command += ["-p", parameter]
    return subprocess.Popen(command, env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def wait_exit(process: subprocess.Popen[str], timeout_s: float = 20.0) -> tuple[int, str]:
    """Let a process end by itself (killed after ``timeout_s``); returns (exit code, output)."""
    try:
        output, _ = process.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        output, _ = process.communicate()
    return process.returncode, output


def stop_node(process: subprocess.Popen[str], sig: int = signal.SIGINT, timeout_s: float = 10.0) -> tuple[int, str]:
    """Send ``sig`` (Ctrl-C by default) unless the process has already ended, then collect (exit code, output)."""
    if process.poll() is None:
        process.send_signal(sig)
    return wait_exit(process, timeout_s)


def spin_until(spinner: Node | Executor, condition: Callable[[], bool], timeout_s: float) -> bool:
    """Spin a node (on the default executor) or an executor until ``condition()`` holds or ``timeout_s`` passes.

    Returns whether the condition holds at the end; ``condition=lambda: False`` spins for ``timeout_s``.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not condition():
        if isinstance(spinner, Executor):
            spinner.spin_once(timeout_sec=0.01)
        else:
            rclpy.spin_once(spinner, timeout_sec=0.01)
    return condition()
