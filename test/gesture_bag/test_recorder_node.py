"""BagRecorder in-process (rclpy, no second process): parameters, held messages under sim time, closing."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from gesture_bag.bag_io import BagReader  # noqa: E402
from gesture_bag.recorder_node import BagRecorder  # noqa: E402
from gesture_bag.ros_conversions import NodeParameterError  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module", autouse=True)
def ros_context() -> Iterator[None]:
    rclpy.init()
    yield
    rclpy.try_shutdown()


def recorder(**parameters: object) -> BagRecorder:
    return BagRecorder(parameter_overrides=[Parameter(name, value=value) for name, value in parameters.items()])


def test_messages_before_the_sim_clock_are_held_and_stamped_with_its_first_reading(tmp_path: Path) -> None:
    node = recorder(output=str(tmp_path / "bag"), pipeline_topics=False, topics=["/x"])
    try:
        node.writer.add_topic("/x", "std_msgs/msg/String")
        node.record("/x", serialize_message(String(data="early")), 0)  # sim time, no /clock yet
        node.record("/x", serialize_message(String(data="first clocked")), 5_000_000_000)
        node.record("/x", serialize_message(String(data="later")), 5_100_000_000)
        assert node.close() == {"/x": 3}
    finally:
        node.destroy_node()
    with BagReader(tmp_path / "bag") as bag:
        assert [m.timestamp_ns for m in bag.messages()] == [5_000_000_000, 5_000_000_000, 5_100_000_000]
        assert bag.start_time_ns == 5_000_000_000


def test_bad_parameters_are_named(tmp_path: Path) -> None:
    with pytest.raises(NodeParameterError, match="'storage'"):
        recorder(output=str(tmp_path / "a"), storage="rosbag1")
    with pytest.raises(NodeParameterError, match="'discovery_period_s'"):
        recorder(output=str(tmp_path / "b"), discovery_period_s=0.0)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_default_output_name_and_relative_topics(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    node = BagRecorder(namespace="/robot", parameter_overrides=[Parameter("topics", value=["speech/raw", "/abs"])])
    try:
        assert Path(node.writer.path).name.startswith("rosbag2_")
        assert {"/robot/speech/raw", "/abs", "/speech/syllables"} <= node.wanted_topics
    finally:
        node.close()
        node.destroy_node()
    assert (tmp_path / node.writer.path / "metadata.yaml").is_file()
