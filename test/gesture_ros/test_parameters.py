"""The parameter table: conversion and checks of values, descriptors and --help text (no ROS graph needed)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import pytest

from gesture_ros.parameters import Param, ParameterError, ParameterTable


def rates_agree(values: Mapping[str, Any]) -> None:
    if values["publish_rate_hz"] > values["control_rate_hz"]:
        raise ParameterError("parameter 'publish_rate_hz': must not exceed 'control_rate_hz'")


TABLE = ParameterTable(
    Param("control_rate_hz", float, 100.0, "servo updates per second", unit="Hz", range=(1.0, 1000.0)),
    Param("publish_rate_hz", float, 100.0, "joint_states per second", unit="Hz", range=(1.0, 1000.0),
          read_only=False),
    Param("limit_policy", str, "clamp", "positions outside the limits", choices=("clamp", "reject"), read_only=False),
    Param("horizon_steps", int, 9, "predicted steps", range=(1, 1000)),
    Param("silence_floor", float, math.nan, "intensity of silence; NaN: the model's", unit="dB", allow_nan=True),
    Param("headless_fast", bool, False, "step as fast as possible"),
    Param("topics", list, [], "more topics"),
    Param("mic.device", (str, int), "", "device name or index"),
    checks=[rates_agree],
)


@pytest.mark.parametrize(("name", "value", "expected"), [
    ("control_rate_hz", 50, 50.0),  # integers are numbers ("-p control_rate_hz:=50")
    ("limit_policy", "reject", "reject"),
    ("horizon_steps", 1000, 1000),
    ("silence_floor", math.nan, math.nan),
    ("topics", ["/a", "", " "], ["/a"]),  # blank entries stand for an empty list in YAML
    ("mic.device", 2, "2"),
])
def test_good_values_are_converted(name: str, value: object, expected: object) -> None:
    converted = TABLE[name].convert(value)
    assert type(converted) is type(expected)
    assert converted == expected or (isinstance(expected, float) and math.isnan(expected) and math.isnan(converted))


@pytest.mark.parametrize(("name", "value", "message"), [
    ("control_rate_hz", -5.0, "parameter 'control_rate_hz': expected a number in [1, 1000] Hz, got -5.0"),
    ("publish_rate_hz", "fast", "parameter 'publish_rate_hz': expected a number in [1, 1000] Hz, got a string 'fast'"),
    ("limit_policy", "banana", "parameter 'limit_policy': expected one of clamp | reject, got 'banana'"),
    ("horizon_steps", 2.5, "parameter 'horizon_steps': expected an integer in [1, 1000], got a number 2.5"),
    ("horizon_steps", True, "got the bool True"),
    ("control_rate_hz", math.nan, "(not NaN)"),
    ("silence_floor", math.inf, "(finite)"),
    ("headless_fast", "yes", "parameter 'headless_fast': expected true or false, got a string 'yes'"),
    ("topics", "/a", "expected a list of strings"),
    ("mic.device", 1.5, "expected a string or an integer"),
])
def test_bad_values_name_the_parameter_expected_and_got(name: str, value: object, message: str) -> None:
    with pytest.raises(ParameterError) as caught:
        TABLE[name].convert(value)
    assert message in str(caught.value)


def test_table_checks_see_every_converted_value() -> None:
    values = TABLE.check(TABLE.defaults() | {"publish_rate_hz": 50})
    assert values["publish_rate_hz"] == 50.0 and values["horizon_steps"] == 9
    with pytest.raises(ParameterError, match="must not exceed 'control_rate_hz'"):
        TABLE.check(TABLE.defaults() | {"publish_rate_hz": 200.0})


def test_descriptors_carry_range_choices_unit_and_read_only() -> None:
    rate = TABLE["publish_rate_hz"].descriptor()
    assert rate.floating_point_range[0].from_value == 1.0 and rate.floating_point_range[0].to_value == 1000.0
    assert rate.dynamic_typing and not rate.read_only and "[Hz]" in rate.description
    steps = TABLE["horizon_steps"].descriptor()
    assert steps.integer_range[0].to_value == 1000 and steps.read_only and not steps.dynamic_typing
    assert TABLE["limit_policy"].descriptor().additional_constraints == "one of clamp | reject"
    assert not TABLE["silence_floor"].descriptor().floating_point_range  # rclpy's range check refuses NaN


def test_a_table_with_an_invalid_default_fails_when_written() -> None:
    with pytest.raises(ParameterError, match="'rate'"):
        Param("rate", float, -1.0, "rate", range=(0.0, 10.0))
    with pytest.raises(ValueError, match="twice"):
        ParameterTable(Param("a", int, 1, "a"), Param("a", int, 2, "a"))


def test_help_lists_every_parameter_with_type_default_range_and_unit() -> None:
    text = TABLE.help_text("simulator_node", "The simulator.\n\nLonger text that help leaves out.")
    lines = text.splitlines()
    assert lines[0] == "The simulator." and "Longer text" not in text
    row = next(line for line in lines if line.strip().startswith("control_rate_hz"))
    assert row.split() == ["control_rate_hz", "double", "100", "[1,", "1000]", "Hz", "read-only"]
    assert any(line.split()[:3] == ["silence_floor", "double", "NaN"] for line in lines if line.strip())
    assert "one of clamp | reject" in text and "dynamic" in text and "servo updates per second" in text
    assert closest_is("contrl_rate_hz", "control_rate_hz") and TABLE.closest("zzz") is None


def closest_is(typo: str, name: str) -> bool:
    return TABLE.closest(typo) == name
