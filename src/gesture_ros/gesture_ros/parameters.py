"""A node's parameters from one typed table: declared with descriptors, checked at start and on every set.

A node lists its parameters once, as a :class:`ParameterTable` of :class:`Param` rows (name, type,
default, description, unit, range, choices, read-only), and derives from :class:`ParameterNode`:

- every row is declared with a ``ParameterDescriptor`` (description with the unit, ``additional_constraints``,
  ``read_only``, ``floating_point_range`` / ``integer_range``), so ``ros2 param describe`` shows them;
- the values given at start (``-p``, ``--params-file``, ``parameter_overrides``) are checked before
  anything else happens: a bad one raises :class:`ParameterError` naming the parameter, what was expected
  and what came (:func:`gesture_ros.main.run_node` turns it into one line and exit status 2);
- names given to the node that are not in its table (a typo such as ``watchdog_timout_s``) are warned
  about with the closest known name and not kept: the node is created with
  ``automatically_declare_parameters_from_overrides`` (rclpy's public way to see the overrides), the
  unknown ones are undeclared again;
- an on-set callback applies the same checks to ``ros2 param set`` / ``set_parameters``: a wrong type,
  an out-of-range value, an unknown choice or an unknown name is refused with the reason (the caller sees
  the failure), the node keeps its value and keeps serving. (The node allows undeclared parameters so that
  an unknown name reaches this callback: rclpy's own refusal of one does not name it.) Rows the node
  reads only at start are read-only (rclpy refuses to set them); ``read_only=False`` rows are re-read by
  the node: :attr:`ParameterNode.params` holds the new value after a successful set, and
  :meth:`ParameterNode.on_parameters_set` is called.

Float rows take integers too (``-p rate:=2``; YAML writes ``100`` for ``100.0``) and hold floats.
String-list rows drop blank entries (a YAML ``[""]`` stands for an empty list, which has no type).
"""

from __future__ import annotations

import builtins
import difflib
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

#: parameters every rclpy node declares itself
BUILTIN_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})

_TYPE_WORDS: dict[type, str] = {float: "a number", int: "an integer", bool: "true or false", str: "a string",
                                list: "a list of strings"}
_TYPE_NAMES: dict[type, str] = {float: "double", int: "integer", bool: "bool", str: "string", list: "string[]"}
_STATIC_TYPES: dict[type, Parameter.Type] = {int: Parameter.Type.INTEGER, bool: Parameter.Type.BOOL,
                                             str: Parameter.Type.STRING, list: Parameter.Type.STRING_ARRAY}


class ParameterError(ValueError):
    """A parameter value the node cannot use; the message names the parameter, what it expects and what came."""

    @classmethod
    def expected(cls, name: str, expected: str, got: object) -> ParameterError:
        return cls(f"parameter '{name}': expected {expected}, got {got!r}")


def _value_word(value: object) -> str:
    """How a wrong-typed value is named: "a string 'fast'", "an integer 3"."""
    for kind in (bool, int, float, str):
        if isinstance(value, kind):
            return f"{_TYPE_WORDS[kind]} {value!r}" if kind is not bool else f"the bool {value!r}"
    if isinstance(value, list | tuple):
        return f"the list {list(value)!r}"
    return repr(value)


def _number(value: float) -> str:
    """1000000 (not 1e+06) for whole numbers, 0.05 for the others."""
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


@dataclass(frozen=True)
class Param:
    """One parameter: the table row a node declares it from.

    ``type`` is ``float``, ``int``, ``bool``, ``str``, ``list`` (a list of strings) or a tuple of the
    accepted types (``(str, int)``: a device name or index), converted to the first. ``range`` is
    inclusive (``FloatingPointRange`` / ``IntegerRange``). ``choices`` are the allowed strings.
    ``read_only=False`` only for parameters the node re-reads while running. ``allow_nan``: NaN is a
    valid float value (a "not set, use the model's" marker); otherwise floats must be finite.
    """

    name: str
    type: type | tuple[type, ...]
    default: Any
    description: str
    unit: str = ""
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = True
    allow_nan: bool = False

    def __post_init__(self) -> None:
        kinds = self.type if isinstance(self.type, tuple) else (self.type,)
        if not kinds or any(kind not in _TYPE_WORDS for kind in kinds):
            raise TypeError(f"Param {self.name}: type must be float, int, bool, str, list or a tuple of them")
        if self.range is not None and kinds[0] not in (int, float):
            raise TypeError(f"Param {self.name}: a range needs an int or float parameter")
        self.convert(self.default)  # a table whose default is invalid is a programming error: fail at import

    @property
    def kinds(self) -> tuple[builtins.type, ...]:
        return self.type if isinstance(self.type, tuple) else (self.type,)

    @property
    def dynamic_typing(self) -> bool:
        """Floats take integers and tuples several types: rclpy's static typing would refuse those."""
        return self.kinds[0] not in _STATIC_TYPES or len(self.kinds) > 1

    def type_name(self) -> str:
        return " or ".join(_TYPE_NAMES[kind] for kind in self.kinds)

    def constraint(self) -> str:
        """What the value must be, beyond its type ("" if anything of the type goes)."""
        if self.choices:
            return "one of " + " | ".join(self.choices)
        parts = []
        if self.range is not None:
            low, high = self.range
            parts.append(f"[{_number(low)}, {_number(high)}]")
        if self.allow_nan:
            parts.append("or NaN")
        return " ".join(parts)

    def expectation(self) -> str:
        words = " or ".join(_TYPE_WORDS[kind] for kind in self.kinds)
        constraint = self.constraint()
        if self.choices:
            return constraint
        unit = f" {self.unit}" if self.unit and self.range is not None else ""
        return f"{words} in {constraint}{unit}" if self.range is not None else (
            f"{words} {constraint}" if constraint else words)

    def convert(self, value: Any) -> Any:
        """The value as the node uses it; ParameterError naming this parameter if it does not fit."""
        kind = self._kind_of(value)
        if kind is None:
            raise ParameterError(f"parameter '{self.name}': expected {self.expectation()}, got {_value_word(value)}")
        if kind is list:
            return [str(entry) for entry in value if str(entry).strip()]
        converted = self.kinds[0](value)
        if isinstance(converted, float):
            if math.isnan(converted):
                if not self.allow_nan:
                    raise ParameterError.expected(self.name, self.expectation() + " (not NaN)", value)
                return converted
            if math.isinf(converted):
                raise ParameterError.expected(self.name, self.expectation() + " (finite)", value)
        if self.range is not None and not self.range[0] <= converted <= self.range[1]:
            raise ParameterError.expected(self.name, self.expectation(), value)
        if self.choices and converted not in self.choices:
            raise ParameterError.expected(self.name, self.expectation(), value)
        return converted

    def _kind_of(self, value: Any) -> builtins.type | None:
        for kind in self.kinds:
            if kind is list:
                if isinstance(value, list | tuple) and all(isinstance(entry, str) for entry in value):
                    return list
            elif kind is float:
                if isinstance(value, int | float) and not isinstance(value, bool):
                    return float
            elif kind is int:
                if isinstance(value, int) and not isinstance(value, bool):
                    return int
            elif isinstance(value, kind):
                return kind
        return None

    def descriptor(self) -> ParameterDescriptor:
        unit = f" [{self.unit}]" if self.unit else ""
        descriptor = ParameterDescriptor(
            name=self.name, description=self.description + unit, additional_constraints=self.constraint(),
            read_only=self.read_only, dynamic_typing=self.dynamic_typing)
        if self.range is not None and not self.allow_nan:  # rclpy's range check refuses NaN
            low, high = self.range
            if self.kinds[0] is float:
                descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
            else:
                descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high))]
        return descriptor


class ParameterTable:
    """A node's parameters, in order, plus checks across several of them.

    ``checks`` take the converted values (a mapping name -> value) and raise :class:`ParameterError`;
    they run at start and on every set, with the values the node would then have.
    """

    def __init__(self, *params: Param, checks: Sequence[Callable[[Mapping[str, Any]], None]] = ()) -> None:
        self._params = {param.name: param for param in params}
        if len(self._params) != len(params):
            raise ValueError("ParameterTable: a parameter name appears twice")
        self.checks = tuple(checks)

    def __iter__(self) -> Iterator[Param]:
        return iter(self._params.values())

    def __len__(self) -> int:
        return len(self._params)

    def __contains__(self, name: object) -> bool:
        return name in self._params

    def __getitem__(self, name: str) -> Param:
        return self._params[name]

    def defaults(self) -> dict[str, Any]:
        return {param.name: param.default for param in self}

    def check(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Every row's value converted and checked, then the table's checks; ParameterError at the first problem."""
        converted = {name: self._params[name].convert(value) for name, value in values.items()}
        for check in self.checks:
            check(converted)
        return converted

    def closest(self, name: str) -> str | None:
        matches = difflib.get_close_matches(name, list(self._params), n=1, cutoff=0.6)
        return matches[0] if matches else None

    def help_text(self, program: str, description: str) -> str:
        """``--help``: the node's description and one entry per parameter (type, default, range, unit)."""
        summary = description.strip().split("\n\n")[0].strip()
        rows = [("name", "type", "default", "allowed", "unit", "")]
        for param in self:
            rows.append((param.name, param.type_name(), _default_text(param.default), param.constraint() or "-",
                         param.unit or "-", "read-only" if param.read_only else "dynamic"))
        widths = [max(len(row[column]) for row in rows) for column in range(6)]
        lines = [summary, "",
                 f"usage: {program} [--help] [--ros-args [-p NAME:=VALUE]... [--params-file FILE] "
                 f"[-r FROM:=TO]...]", "",
                 "Parameters (read-only ones are read at start; dynamic ones can be set while the node runs):"]
        for index, row in enumerate(rows):
            lines.append("  " + "  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip())
            if index:
                lines.append(f"      {list(self)[index - 1].description}")
        return "\n".join(lines)


def _default_text(value: Any) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else f"{value:g}"
    return repr(value) if isinstance(value, list) else str(value)


class ParameterNode(Node):
    """An rclpy Node whose parameters come from a :class:`ParameterTable` (see the module docstring).

    :attr:`params` maps every row's name to its checked value; subclasses may add derived entries.
    :attr:`unknown_parameters` lists the names given to the node that it does not have.
    """

    def __init__(self, node_name: str, parameters: ParameterTable, **node_kwargs: Any) -> None:
        super().__init__(node_name, allow_undeclared_parameters=True,
                         automatically_declare_parameters_from_overrides=True, **node_kwargs)
        self.parameter_table = parameters
        self.unknown_parameters: list[str] = []
        self.params: dict[str, Any] = self._declare_table()
        self.add_on_set_parameters_callback(self._check_set)
        self.add_post_set_parameters_callback(self._apply_set)

    def on_parameters_set(self, changed: dict[str, Any]) -> None:
        """Called after a successful set with the new values of the rows that changed; :attr:`params` is updated."""

    # ---------------------------------------------------------------------------------------------------
    def _declare_table(self) -> dict[str, Any]:
        table = self.parameter_table
        given: dict[str, Any] = {}
        # with automatically_declare_parameters_from_overrides, what is declared now is what was given
        for name in list(self.get_parameters_by_prefix("")):
            if name in BUILTIN_PARAMETERS:
                continue
            value = self.get_parameter(name).value
            self.undeclare_parameter(name)  # declared again below with its descriptor, or not at all
            if name in table:
                given[name] = value
                continue
            self.unknown_parameters.append(name)
            hint = table.closest(name)
            self.get_logger().warning(f"unknown parameter '{name}' (value {value!r}) ignored"
                                      + (f"; did you mean '{hint}'?" if hint else f": {self.get_name()} has "
                                         f"no such parameter (--help lists them)"))
        values = table.check({param.name: given.get(param.name, param.default) for param in table})
        for param in table:
            descriptor = param.descriptor()
            if param.kinds == (list,):  # by type: an empty default list has no type rclpy can infer
                self.declare_parameter(param.name, Parameter.Type.STRING_ARRAY, descriptor)
            else:
                self.declare_parameter(param.name, param.default, descriptor)
        return values

    def _check_set(self, parameters: list[Parameter]) -> SetParametersResult:
        table = self.parameter_table
        candidate = dict(self.params)
        try:
            for parameter in parameters:
                if parameter.name not in table:
                    if parameter.name in BUILTIN_PARAMETERS or self.has_parameter(parameter.name):
                        continue  # use_sim_time and the like: rclpy's own
                    hint = table.closest(parameter.name)
                    raise ParameterError(f"parameter '{parameter.name}': {self.get_name()} has no such parameter"
                                         + (f"; did you mean '{hint}'?" if hint else ""))
                if parameter.type_ == Parameter.Type.NOT_SET:
                    raise ParameterError(f"parameter '{parameter.name}': cannot be unset")
                candidate[parameter.name] = table[parameter.name].convert(parameter.value)
            table.check({param.name: candidate[param.name] for param in table})
        except ParameterError as error:
            self.get_logger().warning(f"set refused: {error}")
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_set(self, parameters: list[Parameter]) -> None:
        changed = {}
        for parameter in parameters:
            if parameter.name in self.parameter_table:
                value = self.parameter_table[parameter.name].convert(parameter.value)
                if value != self.params.get(parameter.name):
                    changed[parameter.name] = value
                self.params[parameter.name] = value
        if changed:
            self.get_logger().info("parameters set: " + ", ".join(f"{k}={v!r}" for k, v in changed.items()))
            self.on_parameters_set(changed)
