"""gesture_bag.bag_io without DDS: bags written here are real rosbag2 files (read back with rosbags'
own reader and with the independent ``mcap`` library), type hashes equal rosidl's, and every user
error names the path or type."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from gesture_bag.bag_io import (
    STORAGES,
    BagError,
    BagExistsError,
    BagReader,
    BagWriter,
    MessageTypes,
    adapt_qos,
    ament_prefixes,
    make_qos,
)

SYLLABLE = "gesture_interfaces/msg/SyllableProsody"
JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"
GESTURE_TYPES = ("SyllableProsody", "MotionParameters", "MotionHorizon", "AudioData", "AudioDataStamped",
                 "AudioInfo", "AudioStamped")


@pytest.fixture(scope="module")
def types() -> MessageTypes:
    return MessageTypes()


def string_cdr(types: MessageTypes, text: str) -> bytes:
    message = types.typestore.types[STRING](data=text)
    return bytes(types.typestore.serialize_cdr(message, STRING))


def write_example(path: Path, storage: str, types: MessageTypes) -> list[tuple[str, int, bytes]]:
    """Two topics written partly out of time order; returns what was written (topic, ns, bytes)."""
    written = []
    with BagWriter(path, storage, types=types) as bag:
        bag.add_topic("/chatter", STRING, [make_qos("best_effort", "volatile", 5)])
        bag.add_topic("/latched", STRING, [make_qos("reliable", "transient_local", 1)])
        for k, stamp in enumerate([1_000, 3_000, 2_000, 5_000]):  # 2_000 arrives late
            data = string_cdr(types, f"chatter {k}")
            bag.write("/chatter", stamp, data)
            written.append(("/chatter", stamp, data))
        data = string_cdr(types, "latched")
        bag.write("/latched", 2_500, data)
        written.append(("/latched", 2_500, data))
    return written


@pytest.mark.parametrize("storage", STORAGES)
def test_round_trip_topics_qos_and_time_order(tmp_path: Path, storage: str, types: MessageTypes) -> None:
    written = write_example(tmp_path / "bag", storage, types)
    with BagReader(tmp_path / "bag") as bag:
        assert bag.storage == storage
        assert bag.message_count == 5
        assert (bag.start_time_ns, bag.end_time_ns) == (1_000, 5_000)
        assert {name: (t.msgtype, t.message_count) for name, t in bag.topics.items()} == {
            "/chatter": (STRING, 4), "/latched": (STRING, 1)}
        latched = bag.topics["/latched"].offered_qos_profiles[0]
        assert latched.reliability == QosReliability.RELIABLE
        assert latched.durability == QosDurability.TRANSIENT_LOCAL
        assert latched.depth == 1
        assert bag.topics["/chatter"].offered_qos_profiles[0].reliability == QosReliability.BEST_EFFORT
        messages = list(bag.messages())
        assert [m.timestamp_ns for m in messages] == sorted(s for _, s, _ in written)
        assert sorted((m.topic, m.timestamp_ns, m.data) for m in messages) == sorted(written)
        only = list(bag.messages(["/latched"]))
        assert [(m.topic, m.data) for m in only] == [("/latched", written[-1][2])]
        assert list(bag.messages(["/not_recorded"])) == []
    # rosbags' own reader (what the tests of other packages and Foxglove-like tools see) agrees
    with Reader(tmp_path / "bag") as reader:
        assert reader.message_count == 5
        assert {c.topic for c in reader.connections} == {"/chatter", "/latched"}


def test_custom_message_definitions_are_stored_in_the_mcap(tmp_path: Path, types: MessageTypes) -> None:
    with BagWriter(tmp_path / "bag", types=types) as bag:
        bag.add_topic("/speech/syllables", SYLLABLE, [make_qos()])
        bag.add_topic("/gesture/horizon", "gesture_interfaces/msg/MotionHorizon", [make_qos()])
        message = types.typestore.types[SYLLABLE]
        stamp = types.typestore.types["builtin_interfaces/msg/Time"](sec=1, nanosec=2)
        header = types.typestore.types["std_msgs/msg/Header"](stamp=stamp, frame_id="voice_0")
        syllable = message(header=header, seq=7, start=stamp, end=stamp, peak=stamp, mean_f0_hz=120.0,
                           mean_df0_dt_hz_per_s=0.0, mean_intensity_db=60.0, voiced_fraction=1.0,
                           normalized_f0=0.0, normalized_df0_dt=0.0, normalized_intensity=0.0,
                           normalization_calibrated=True)
        bag.write("/speech/syllables", 10, bytes(types.typestore.serialize_cdr(syllable, SYLLABLE)))
    # an independent MCAP reader: the schema (full definition with dependencies) travels with the file
    with (tmp_path / "bag" / "bag.mcap").open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    schemas = {s.name: s for s in summary.schemas.values()}
    horizon = schemas["gesture_interfaces/msg/MotionHorizon"]
    assert horizon.encoding == "ros2msg"
    text = horizon.data.decode()
    assert "MotionParameters[] mean" in text and "MSG: gesture_interfaces/MotionParameters" in text
    assert "float32 log_curvature" in text
    channels = {c.topic: c for c in summary.channels.values()}
    assert channels["/speech/syllables"].message_encoding == "cdr"
    assert "reliability: reliable" in channels["/speech/syllables"].metadata["offered_qos_profiles"]
    # a typestore that never saw gesture_interfaces decodes the message from the stored definition alone
    with BagReader(tmp_path / "bag") as bag:
        definition = bag.topics["/speech/syllables"].definition
        data = next(bag.messages()).data
    from rosbags.typesys import get_types_from_msg

    fresh = get_typestore(Stores.EMPTY)
    fresh.register(get_typestore(Stores.ROS2_JAZZY).fielddefs)
    fresh.register(get_types_from_msg(definition, SYLLABLE))
    decoded = fresh.deserialize_cdr(data, SYLLABLE)
    assert (decoded.seq, decoded.header.frame_id, decoded.mean_f0_hz) == (7, "voice_0", 120.0)


def _rosidl_hash(package: str, name: str) -> str:
    for prefix in ament_prefixes():
        path = prefix / "share" / package / "msg" / f"{name}.json"
        if path.is_file():
            hashes = json.loads(path.read_text())["type_hashes"]
            return next(h["hash_string"] for h in hashes if h["type_name"] == f"{package}/msg/{name}")
    pytest.skip(f"no rosidl type description {package}/msg/{name}.json in the ament prefixes")


@pytest.mark.parametrize("msgtype", [f"gesture_interfaces/msg/{n}" for n in GESTURE_TYPES] + [
    JOINT_STATE, "trajectory_msgs/msg/JointTrajectory", "rosgraph_msgs/msg/Clock", STRING])
def test_type_hashes_equal_those_rclpy_publishes(msgtype: str, types: MessageTypes) -> None:
    package, _, name = msgtype.split("/")
    assert types.type_hash(msgtype) == _rosidl_hash(package, name)


def test_types_missing_from_the_typestore_are_read_from_the_ament_index(tmp_path: Path) -> None:
    share = tmp_path / "prefix" / "share" / "demo_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "Inner.msg").write_text("float64 value\n")
    (share / "Outer.msg").write_text("std_msgs/Header header\nInner[] items\nInner[2] pair\n")
    types = MessageTypes(prefixes=[tmp_path / "prefix"], preload_packages=())
    definition = types.definition("demo_msgs/msg/Outer")
    assert "MSG: demo_msgs/Inner" in definition
    assert types.msg_files["demo_msgs/msg/Inner"] == share / "Inner.msg"
    with pytest.raises(BagError, match="demo_msgs/msg/Missing"):
        types.ensure("demo_msgs/msg/Missing")
    with pytest.raises(BagError, match="no_such_pkg"):
        MessageTypes(prefixes=[tmp_path / "prefix"], preload_packages=("no_such_pkg",))


def test_existing_output_is_refused_unless_overwrite(tmp_path: Path, types: MessageTypes) -> None:
    write_example(tmp_path / "bag", "mcap", types)
    with pytest.raises(BagExistsError, match=re.escape(str(tmp_path / "bag"))):
        BagWriter(tmp_path / "bag", types=types).open()
    with BagReader(tmp_path / "bag") as bag:
        assert bag.message_count == 5  # untouched
    with BagWriter(tmp_path / "bag", "sqlite3", overwrite=True, types=types) as bag:
        bag.add_topic("/chatter", STRING)
        bag.write("/chatter", 1, string_cdr(types, "new"))
    with BagReader(tmp_path / "bag") as bag:
        assert (bag.storage, bag.message_count) == ("sqlite3", 1)


def test_overwrite_never_deletes_a_directory_that_is_not_a_bag(tmp_path: Path, types: MessageTypes) -> None:
    (tmp_path / "work").mkdir()
    (tmp_path / "work" / "notes.txt").write_text("keep me")
    with pytest.raises(BagExistsError, match="not a rosbag2 directory"):
        BagWriter(tmp_path / "work", overwrite=True, types=types).open()
    assert (tmp_path / "work" / "notes.txt").read_text() == "keep me"


def test_writer_errors_name_the_problem(tmp_path: Path, types: MessageTypes) -> None:
    with pytest.raises(BagError, match="storage 'rosbag1'"):
        BagWriter(tmp_path / "x", "rosbag1", types=types)
    with BagWriter(tmp_path / "bag", types=types) as bag:
        with pytest.raises(BagError, match="/undeclared was not added"):
            bag.write("/undeclared", 1, b"")
        with pytest.raises(BagError, match="no_pkg/msg/Nothing"):
            bag.add_topic("/t", "no_pkg/msg/Nothing")
        bag.add_topic("/t", STRING)
        with pytest.raises(BagError, match="already added"):
            bag.add_topic("/t", STRING)


def test_missing_and_corrupt_bags_raise_errors_naming_the_path(tmp_path: Path, types: MessageTypes) -> None:
    with pytest.raises(BagError, match=re.escape(f"{tmp_path / 'nothing'}: no such file")):
        BagReader(tmp_path / "nothing")
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(BagError, match=r"no metadata\.yaml"):
        BagReader(tmp_path / "empty_dir")
    write_example(tmp_path / "bag", "mcap", types)
    mcap = tmp_path / "bag" / "bag.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])  # truncated (killed mid-write)
    with pytest.raises(BagError, match=re.escape(str(tmp_path / "bag"))):
        reader = BagReader(tmp_path / "bag")
        list(reader.messages())
    (tmp_path / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: [not, a, mapping")
    with pytest.raises(BagError, match="cannot be read"):
        BagReader(tmp_path / "bag")
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x00" * 100)
    with pytest.raises(BagError, match=r"garbage\.mcap"):
        BagReader(garbage)


def test_adapted_qos_follows_rosbag2() -> None:
    reliable, best_effort = make_qos("reliable", depth=5), make_qos("best_effort", depth=50)
    latched = make_qos("reliable", "transient_local", depth=1)
    assert adapt_qos([]).reliable and not adapt_qos([]).transient_local
    assert adapt_qos([reliable, latched]).reliable
    assert not adapt_qos([reliable, best_effort]).reliable  # a reliable request would miss the best-effort one
    assert adapt_qos([latched]).transient_local and not adapt_qos([latched, reliable]).transient_local
    assert adapt_qos([best_effort], default_depth=10).depth == 50
    assert adapt_qos([reliable], default_depth=100).depth == 100
    with pytest.raises(BagError, match="unknown policy"):
        make_qos("sometimes")
