"""run_node: --help without starting ROS, exit statuses with the cause as the last line, clean stops."""

from __future__ import annotations

import threading
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

from gesture_ros.main import help_requested, run_node, say, user_arguments  # noqa: E402
from gesture_ros.parameters import Param, ParameterError, ParameterTable  # noqa: E402

pytestmark = pytest.mark.ros

TABLE = ParameterTable(Param("rate_hz", float, 10.0, "how often", unit="Hz", range=(1.0, 100.0)))
DESCRIPTION = "A probe node.\n\nDetails."


class ModelMissing(Exception):
    pass


def run(make_node: Any, spin: Any = None, args: list[str] | None = None, **kwargs: Any) -> int:
    return run_node(make_node, ["probe", *(args or [])], name="probe", description=DESCRIPTION,
                    parameters=TABLE, spin=spin, **kwargs)


def test_help_prints_the_table_and_starts_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    def never() -> Node:
        raise AssertionError("the node was built")

    assert run(never, args=["--help", "--ros-args", "-p", "rate_hz:=5.0"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("A probe node.") and "rate_hz" in out and "[1, 100]" in out and "Hz" in out
    assert not rclpy.ok()
    assert help_requested(["prog", "-h"]) and not help_requested(["prog", "--ros-args", "--help"])
    assert user_arguments(["prog", "a", "--ros-args", "-p", "x:=1"]) == ["a"]


def test_a_parameter_error_exits_2_with_the_cause_as_the_last_line(capfd: pytest.CaptureFixture[str]) -> None:
    def bad() -> Node:
        raise ParameterError("parameter 'rate_hz': expected a number in [1, 100] Hz, got 0.0")

    assert run(bad) == 2
    err = capfd.readouterr().err
    assert err.strip().splitlines()[-1] == "probe: parameter 'rate_hz': expected a number in [1, 100] Hz, got 0.0"
    assert "Traceback" not in err and not rclpy.ok()


def test_mapped_start_errors_get_their_status(capfd: pytest.CaptureFixture[str]) -> None:
    def missing() -> Node:
        raise ModelMissing("model file /no/such.npz: not found\nbuild it with ...")

    assert run(missing, exit_codes={ModelMissing: 1}) == 1
    last = capfd.readouterr().err.strip().splitlines()[-1]
    assert last == "probe: model file /no/such.npz: not found; build it with ..."


def test_ctrl_c_and_a_publish_racing_the_shutdown_are_normal_stops(capfd: pytest.CaptureFixture[str]) -> None:
    ended: list[str] = []

    def interrupt(node: Node) -> None:
        raise KeyboardInterrupt

    def publish_after_shutdown(node: Node) -> None:
        publisher = node.create_publisher(Bool, "race", 1)
        node.context.shutdown()  # what rclpy's SIGINT/SIGTERM handler does
        publisher.publish(Bool(data=True))  # raises: the publisher's context is invalid

    def last_words(node: Node) -> None:
        say(node, "42 messages sent")
        ended.append(node.get_logger().name)

    assert run(lambda: Node("probe_a"), spin=interrupt, on_exit=last_words) == 0
    assert run(lambda: Node("probe_b"), spin=publish_after_shutdown, on_exit=last_words) == 0
    assert ended == ["probe_a", "probe_b"] and not rclpy.ok()
    err = capfd.readouterr().err
    # stopped by a signal: printed, not logged to /rosout (whose context is gone or about to go)
    assert "[probe_a] 42 messages sent" in err and "[probe_b] 42 messages sent" in err
    assert "Failed to publish log message" not in err and "Traceback" not in err


def test_a_bug_while_the_context_is_fine_still_raises() -> None:
    def broken(node: Node) -> None:
        raise RuntimeError("a real bug")

    with pytest.raises(RuntimeError, match="a real bug"):
        run(lambda: Node("probe_c"), spin=broken)
    assert not rclpy.ok()


def test_an_error_raised_just_before_a_signal_shuts_the_context_down_is_a_normal_stop(
        capfd: pytest.CaptureFixture[str]) -> None:
    def take_racing_the_shutdown(node: Node) -> None:
        # rclpy's signal handler shuts the context down a moment after a take already failed on it
        threading.Timer(0.2, node.context.shutdown).start()
        raise RuntimeError("Unable to convert call argument '0' to Python object")

    assert run(lambda: Node("probe_d"), spin=take_racing_the_shutdown) == 0
    assert "Traceback" not in capfd.readouterr().err and not rclpy.ok()
