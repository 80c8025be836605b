"""``demo --bag`` on a busy machine: a bag player that is not ready when its replayed syllables were stamped to
start is stopped and started again on a bag stamped anew with a longer margin (no "run again" for the user)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gesture_bag.bag_io import BagReader, MessageTypes
from gesture_bag.speech_bag import speech_bag
from gesture_bringup import demo, run_analysis


class _FakeGraphRun:
    """What start_replay uses of GraphRun; records the player's starts and stops."""

    def __init__(self) -> None:
        self.argv: dict[str, list[str]] = {"bag_player": [], "bag_recorder": []}
        self.calls: list[str] = []

    def start(self, names: list[str]) -> None:
        self.calls += [f"start {n}" for n in names]

    def wait_subscribed(self, wanted: dict[str, list[str]], timeout_s: float) -> None:
        self.calls.append("wait recorder")

    def failed(self) -> dict[str, int]:
        return {}

    def stop_node(self, name: str) -> int:
        self.calls.append(f"stop {name}")
        return 0


def _first_syllable_ns(bag: Path) -> int:
    with BagReader(bag) as reader:
        return min(m.timestamp_ns for m in reader.messages([run_analysis.SYLLABLES_TOPIC]))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rate = 16000
    t = np.arange(int(1.5 * rate)) / rate
    samples = 0.3 * np.clip(np.sin(2 * np.pi * 2.5 * t), 0, None) ** 2 * np.sin(2 * np.pi * 150 * t)
    return speech_bag(samples + 1e-3 * np.random.default_rng(0).normal(size=t.size), rate,
                      tmp_path_factory.mktemp("recorded") / "bag")


def test_a_player_late_for_its_start_is_restarted_on_a_bag_stamped_with_the_next_margin(
        recorded: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    resumes: list[tuple[int, int]] = []  # (play_at, first syllable stamp of the bag the player was given)

    def resume(play_at: int, timeout_s: float = 20.0) -> None:
        resumes.append((play_at, _first_syllable_ns(tmp_path / "replay_input")))
        if len(resumes) == 1:
            raise demo.ReplayStartMissed("the bag player was ready 4.5 s after the replay's stamped start")

    monkeypatch.setattr(demo, "resume_player_at", resume)
    graph = _FakeGraphRun()
    before = time.time_ns()
    demo.start_replay(graph, recorded, tmp_path / "replay_input")  # type: ignore[arg-type]
    assert graph.calls == ["start bag_player", "wait recorder", "stop bag_player", "start bag_player",
                           "wait recorder"]
    first, second = resumes
    margins = demo.REPLAY_START_MARGINS_S
    assert first[1] == first[0] and second[1] == second[0]  # each bag starts when its player is resumed
    assert second[0] - before >= margins[1] * 1e9 > first[0] - time.time_ns()


def test_a_player_never_ready_ends_the_demo_with_a_clear_error(recorded: Path, tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    def resume(play_at: int, timeout_s: float = 20.0) -> None:
        raise demo.ReplayStartMissed("late")

    monkeypatch.setattr(demo, "resume_player_at", resume)
    graph = _FakeGraphRun()
    with pytest.raises(demo.DemoError, match="not ready within 40 s"):
        demo.start_replay(graph, recorded, tmp_path / "replay_input")  # type: ignore[arg-type]
    assert graph.calls.count("start bag_player") == len(demo.REPLAY_START_MARGINS_S)
    assert graph.calls.count("stop bag_player") == len(demo.REPLAY_START_MARGINS_S)


def test_restamped_messages_keep_their_spacing(recorded: Path, tmp_path: Path) -> None:
    first_at = 2_000_000_000 * 10**9  # 2033: the stamps' int32 seconds still hold it
    shift = demo.restamped_syllables(recorded, tmp_path / "moved", first_at)
    store: Any = MessageTypes().typestore
    with BagReader(recorded) as a, BagReader(tmp_path / "moved") as b:
        old = list(a.messages([run_analysis.SYLLABLES_TOPIC]))
        new = list(b.messages([run_analysis.SYLLABLES_TOPIC]))
    assert [m.timestamp_ns + shift for m in old] == [m.timestamp_ns for m in new]
    assert new[0].timestamp_ns == first_at

    def ends(messages: list[Any]) -> list[int]:
        decoded = [store.deserialize_cdr(m.data, "gesture_interfaces/msg/SyllableProsody").end for m in messages]
        return [e.sec * 10**9 + e.nanosec for e in decoded]

    assert [e + shift for e in ends(old)] == ends(new)  # the stamps inside move with the receive times
