"""The parameters of the ``bag_player`` node: its table (``bag_player --help`` prints it;
``config/bag_player.yaml`` documents them) and the checks across rows."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from gesture_bag.replay import parse_remaps
from gesture_ros.parameters import Param, ParameterError, ParameterTable


def _check(p: Mapping[str, Any]) -> None:
    if not p["bag"].strip():
        raise ParameterError("parameter 'bag': required (the bag directory or .mcap/.db3 file to replay)")
    try:
        parse_remaps(p["remap"])
    except ValueError as error:
        raise ParameterError(f"parameter 'remap': {error}") from error


PARAMETERS = ParameterTable(
    Param("bag", str, "", "bag directory (or a bare .mcap / .db3 file) to replay; required"),
    Param("rate", float, 1.0, "1 = recorded timing, 4 = four times faster, 0 = as fast as possible", unit="x",
          range=(0.0, 1000.0)),
    Param("publish_clock", bool, False, "publish /clock with the replayed bag time (for use_sim_time nodes)"),
    Param("clock_rate_hz", float, 100.0, "/clock rate between messages (rate > 0 only)", unit="Hz",
          range=(1.0, 10000.0), read_only=False),
    Param("topics", list, [], "replay only these recorded topics; empty: all"),
    Param("remap", list, [], "'from:=to' publishes recorded topic 'from' on 'to'"),
    Param("loop", bool, False, "start again after the last message; replayed time keeps increasing",
          read_only=False),
    Param("start_paused", bool, False, "wait for ~/resume before the first message"),
    Param("start_delay_s", float, 0.5, "wall time between creating the publishers and the first message",
          unit="s", range=(0.0, 3600.0)),
    Param("wait_for_subscribers", int, 0, "also wait until every replayed topic has this many subscribers",
          range=(0, 1000)),
    Param("wait_timeout_s", float, 10.0, "at most this long for wait_for_subscribers, then start anyway",
          unit="s", range=(0.0, 3600.0), read_only=False),
    Param("exit_when_done", bool, True, "exit after the last message (else stay up, e.g. for latched topics)",
          read_only=False),
    checks=[_check],
)
