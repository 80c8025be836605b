"""ParameterNode in a real rclpy context: start-up checks, unknown names, and checks on every set."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from gesture_ros.parameters import Param, ParameterError, ParameterNode, ParameterTable  # noqa: E402

pytestmark = pytest.mark.ros


def rates_agree(values: dict[str, Any]) -> None:
    if values["publish_rate_hz"] > values["control_rate_hz"]:
        raise ParameterError(f"parameter 'publish_rate_hz': {values['publish_rate_hz']:g} Hz exceeds "
                             f"control_rate_hz ({values['control_rate_hz']:g} Hz)")


TABLE = ParameterTable(
    Param("control_rate_hz", float, 100.0, "servo updates per second", unit="Hz", range=(1.0, 1000.0)),
    Param("publish_rate_hz", float, 50.0, "joint_states per second", unit="Hz", range=(1.0, 1000.0),
          read_only=False),
    Param("limit_policy", str, "clamp", "positions outside the limits", choices=("clamp", "reject"), read_only=False),
    Param("watchdog_timeout_s", float, 0.5, "safety timeout", unit="s", range=(0.01, 10.0)),
    Param("topics", list, [], "more topics"),
    checks=[rates_agree],
)


class Probe(ParameterNode):
    def __init__(self, **kwargs: Any) -> None:
        self.changes: list[dict[str, Any]] = []
        super().__init__("probe", TABLE, **kwargs)

    def on_parameters_set(self, changed: dict[str, Any]) -> None:
        self.changes.append(changed)


@pytest.fixture
def context(request: pytest.FixtureRequest) -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context, args=getattr(request, "param", None))
    yield context
    rclpy.try_shutdown(context=context)


def test_defaults_and_overrides_are_declared_with_descriptors(context: Context) -> None:
    node = Probe(context=context, parameter_overrides=[Parameter("control_rate_hz", value=200),
                                                       Parameter("topics", value=["/a", ""])])
    try:
        assert node.params == {"control_rate_hz": 200.0, "publish_rate_hz": 50.0, "limit_policy": "clamp",
                               "watchdog_timeout_s": 0.5, "topics": ["/a"]}
        descriptor = node.describe_parameter("publish_rate_hz")
        assert descriptor.floating_point_range[0].to_value == 1000.0 and not descriptor.read_only
        assert node.describe_parameter("control_rate_hz").read_only
        assert node.unknown_parameters == []
    finally:
        node.destroy_node()


@pytest.mark.parametrize("context", [["--ros-args", "-p", "watchdog_timout_s:=2.0", "-p", "publish_rate_hz:=20"]],
                         indirect=True)
def test_an_unknown_name_from_the_command_line_is_reported_and_not_kept(context: Context) -> None:
    node = Probe(context=context)
    try:
        assert node.unknown_parameters == ["watchdog_timout_s"]
        assert not node.has_parameter("watchdog_timout_s")
        assert node.params["watchdog_timeout_s"] == 0.5 and node.params["publish_rate_hz"] == 20.0
        assert node.parameter_table.closest("watchdog_timout_s") == "watchdog_timeout_s"
    finally:
        node.destroy_node()


@pytest.mark.parametrize(("name", "value", "message"), [
    ("publish_rate_hz", "fast", "parameter 'publish_rate_hz': expected a number in [1, 1000] Hz, got a string 'fast'"),
    ("limit_policy", "banana", "parameter 'limit_policy': expected one of clamp | reject, got 'banana'"),
    ("watchdog_timeout_s", 0.0, "parameter 'watchdog_timeout_s': expected a number in [0.01, 10] s, got 0.0"),
    ("publish_rate_hz", 200.0, "exceeds control_rate_hz"),
])
def test_a_bad_start_value_stops_the_node_naming_it(context: Context, name: str, value: object, message: str) -> None:
    with pytest.raises(ParameterError) as caught:
        Probe(context=context, parameter_overrides=[Parameter(name, value=value)])
    assert message in str(caught.value)


def test_sets_are_checked_refused_with_a_reason_and_applied_when_good(context: Context) -> None:
    node = Probe(context=context)
    try:
        for name, value, reason in [("publish_rate_hz", "fast", "got a string 'fast'"),
                                    ("publish_rate_hz", -5.0, "out of range"),  # the descriptor's range
                                    ("publish_rate_hz", 150.0, "exceeds control_rate_hz"),
                                    ("limit_policy", "banana", "expected one of clamp | reject"),
                                    ("control_rate_hz", 50.0, "read-only")]:
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful and reason in result.reason, (name, value, result.reason)
        assert node.get_parameter("publish_rate_hz").value == 50.0 and node.params["publish_rate_hz"] == 50.0
        assert node.changes == []
        unknown = node.set_parameters([Parameter("watchdog_timout_s", value=1.0)])[0]
        assert not unknown.successful and not node.has_parameter("watchdog_timout_s")
        assert unknown.reason == "parameter 'watchdog_timout_s': probe has no such parameter; did you mean " \
                                 "'watchdog_timeout_s'?"

        assert node.set_parameters([Parameter("publish_rate_hz", value=25)])[0].successful
        assert node.set_parameters([Parameter("limit_policy", value="reject")])[0].successful
        assert node.params["publish_rate_hz"] == 25.0 and node.params["limit_policy"] == "reject"
        assert node.changes == [{"publish_rate_hz": 25.0}, {"limit_policy": "reject"}]
    finally:
        node.destroy_node()
