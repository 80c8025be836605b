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
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future

from gesture_motion.limits import JointLimitArrays, check_trajectory


def start_node(module: str, *parameters: str, ros_args: Sequence[str] = ()) -> subprocess.Popen[str]:
    """Start ``python -m module --ros-args [ros_args] -p parameter ...``; stdout and stderr in one text pipe.

    ``parameters`` are ``name:=value`` strings; ``ros_args`` are passed as they are (e.g. ``--params-file F``).
    """
    command = [sys.executable, "-m", module, "--ros-args", *ros_args]
    for parameter in parameters:
        command += ["-p", parameter]
    return subprocess.Popen(command, env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def wait_exit(process: subprocess.Popen[str], timeout_s: float = 60.0) -> tuple[int, str]:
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



def parameter_client(client_node: Node, node_name: str, timeout_s: float = 30.0) -> AsyncParameterClient:
    """A client of ``node_name``'s parameter services (what ``ros2 param`` uses), once they are up."""
    client = AsyncParameterClient(client_node, node_name)
    assert client.wait_for_services(timeout_sec=timeout_s), f"no parameter services of {node_name}"
    return client


def answer(spinner: Node | Executor, request: Callable[[], Future], what: str, timeout_s: float = 30.0,
           resend_s: float = 5.0) -> Any:
    """The result of an idempotent service or action request ``request()`` (which sends it and returns its
    future), sent again every ``resend_s`` until one is answered or ``timeout_s`` passes.

    A service can be discovered before its server has matched the client's response reader; on a loaded
    machine the server's answer to a request sent in that window is dropped (a set of parameters once went
    unanswered for 30 s), while a later request is answered.
    """
    deadline = time.monotonic() + timeout_s
    futures: list[Future] = []
    while time.monotonic() < deadline:
        futures.append(request())
        spin_until(spinner, lambda: any(f.done() for f in futures), min(resend_s, deadline - time.monotonic()))
        done = [f for f in futures if f.done()]
        if done:
            return done[0].result()
    raise AssertionError(f"no answer to {what} in {timeout_s:.0f} s ({len(futures)} requests)")


def set_parameter(spinner: Node | Executor, client: AsyncParameterClient, name: str, value: object,
                  timeout_s: float = 30.0) -> SetParametersResult:
    """``ros2 param set`` through ``client`` (its node spun by ``spinner``): the node's answer."""
    result = answer(spinner, lambda: client.set_parameters([Parameter(name, value=value)]), f"a set of {name}",
                    timeout_s)
    return result.results[0]


def check_parameter_sets(spinner: Node | Executor, client_node: Node, node_name: str,
                         refused: Sequence[tuple[str, object, str]], accepted: tuple[str, object]) -> None:
    """Every ``(name, value, reason part)`` of ``refused`` fails with a reason naming it; then ``accepted`` (a
    dynamic parameter's good value) succeeds and reads back: the node kept serving through the refusals."""
    client = parameter_client(client_node, node_name)
    for name, value, reason in refused:
        result = set_parameter(spinner, client, name, value)
        assert not result.successful, f"{node_name} accepted {name}={value!r}"
        assert reason in result.reason, (name, value, result.reason)
    name, value = accepted
    assert set_parameter(spinner, client, name, value).successful
    result = answer(spinner, lambda: client.get_parameters([name]), f"a get of {name}")
    assert parameter_value_to_python(result.values[0]) == value


def check_streamed_points(times: np.ndarray, positions: np.ndarray, limits: JointLimitArrays, dt: float) -> None:
    """One point per period within the limits. A hole is allowed only where the arm held still: a planner
    starved past its look-ahead (a busy machine) leaves the receiver at the end of its last braking tail, at
    rest, and restarts from there (a stall); the points on both sides of the hole are then the same pose."""
    steps = np.diff(times)
    assert np.all(steps > dt - 1e-6), f"overlapping points at {times[1:][steps <= dt - 1e-6][:5]} s"
    holes = np.flatnonzero(steps > dt + 1e-6)
    for k in holes:
        jump = np.abs(positions[k + 1] - positions[k]).max()
        assert jump <= limits.velocity.max() * dt + 1e-6, \
            f"a {steps[k]:.3f} s hole at {times[k]:.3f} s with a {jump:.3f} rad jump across it (not a hold)"
    for run_times, run_positions in zip(np.split(times, holes + 1), np.split(positions, holes + 1), strict=True):
        if len(run_times) < 2:
            continue
        first_velocity = (run_positions[1] - run_positions[0]) / dt
        problems = check_trajectory(limits, run_positions, dt, first_velocity, tolerance=1e-6)
        assert not problems, problems[:5]
