"""The recorder's two halves, ROS-free: the byte channel from the ROS process to the bag writer, and
the writing side that turns what arrives into a bag.

``bag_recorder`` runs as two processes (see :mod:`gesture_bag.recorder_node`): a ROS process that
discovers topics and receives serialized messages, and the process the user started, which owns the
bag and never calls ROS. The ROS process sends *frames* through a pipe:

- ``open``: the bag settings (JSON ``{"output", "storage", "overwrite"}``), once, first;
- ``topic``: a topic to record (JSON ``{"type", "offers"}``, offers as rosbag2 QoS records);
- ``message``: one serialized message and its reception stamp (ns).

A frame is a little-endian header ``kind (u8), name length (u16), stamp ns (i64), payload length
(u32)`` followed by the UTF-8 name and the payload. :class:`RecordingSession` writes the frames into a
:class:`gesture_bag.bag_io.BagWriter` (holding messages stamped before the first sim-time clock).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from gesture_bag.bag_io import BagError, BagWriter

OPEN, TOPIC, MESSAGE = 1, 2, 3
_KIND_NAMES = {OPEN: "open", TOPIC: "topic", MESSAGE: "message"}
_HEADER = struct.Struct("<BHqI")
#: a frame larger than this is taken as a corrupt stream (rosbag2 messages are far smaller)
MAX_PAYLOAD_BYTES = 1 << 31


class ChannelError(RuntimeError):
    """The byte stream between the recorder's processes is not a sequence of valid frames."""


@dataclass(frozen=True)
class Frame:
    kind: int
    name: str
    stamp_ns: int
    payload: bytes


def encode(kind: int, name: str, stamp_ns: int, payload: bytes) -> bytes:
    """One frame: header, UTF-8 name, payload."""
    name_bytes = name.encode()
    return _HEADER.pack(kind, len(name_bytes), stamp_ns, len(payload)) + name_bytes + payload


def encode_open(output: str, storage: str, overwrite: bool) -> bytes:
    settings = {"output": output, "storage": storage, "overwrite": overwrite}
    return encode(OPEN, "", 0, json.dumps(settings).encode())


def encode_topic(topic: str, msgtype: str, offers: Sequence[Qos]) -> bytes:
    body = {"type": msgtype, "offers": [qos_to_json(offer) for offer in offers]}
    return encode(TOPIC, topic, 0, json.dumps(body).encode())


def encode_message(topic: str, stamp_ns: int, data: bytes) -> bytes:
    return encode(MESSAGE, topic, stamp_ns, data)


class FrameDecoder:
    """Incremental decoder: :meth:`feed` bytes as they come, get the complete frames."""

    def __init__(self) -> None:
        self._buffer = bytearray()

    @property
    def pending_bytes(self) -> int:
        """Bytes of an incomplete frame (non-zero at the end of a stream means it was cut)."""
        return len(self._buffer)

    def feed(self, data: bytes) -> list[Frame]:
        self._buffer += data
        frames: list[Frame] = []
        offset = 0
        while len(self._buffer) - offset >= _HEADER.size:
            kind, name_length, stamp_ns, payload_length = _HEADER.unpack_from(self._buffer, offset)
            if kind not in _KIND_NAMES:
                raise ChannelError(f"recorder channel: frame kind {kind} at byte {offset}: expected 1, 2 or 3")
            if payload_length > MAX_PAYLOAD_BYTES:
                raise ChannelError(f"recorder channel: frame payload of {payload_length} bytes: expected at "
                                   f"most {MAX_PAYLOAD_BYTES}")
            end = offset + _HEADER.size + name_length + payload_length
            if len(self._buffer) < end:
                break
            name_start = offset + _HEADER.size
            name = bytes(self._buffer[name_start:name_start + name_length]).decode()
            payload = bytes(self._buffer[name_start + name_length:end])
            frames.append(Frame(kind, name, stamp_ns, payload))
            offset = end
        del self._buffer[:offset]
        return frames


def qos_to_json(qos: Qos) -> list[Any]:
    """A rosbag2 QoS record as a JSON list (enums by value, times as [sec, nsec])."""
    return [qos.history.value, qos.depth, qos.reliability.value, qos.durability.value,
            list(qos.deadline), list(qos.lifespan), qos.liveliness.value,
            list(qos.liveliness_lease_duration), qos.avoid_ros_namespace_conventions]


def qos_from_json(value: Any) -> Qos:
    """Inverse of :func:`qos_to_json`; ChannelError if ``value`` is not such a list."""
    try:
        history, depth, reliability, durability, deadline, lifespan, liveliness, lease, avoid = value
        return Qos(QosHistory(history), int(depth), QosReliability(reliability), QosDurability(durability),
                   QosTime(*deadline), QosTime(*lifespan), QosLiveliness(liveliness), QosTime(*lease), bool(avoid))
    except (TypeError, ValueError) as error:
        raise ChannelError(f"recorder channel: QoS record {value!r}: {error}") from error


def open_settings(frame: Frame) -> tuple[str, str, bool]:
    """(output, storage, overwrite) of an ``open`` frame."""
    try:
        settings = json.loads(frame.payload)
        return str(settings["output"]), str(settings["storage"]), bool(settings["overwrite"])
    except (ValueError, KeyError, TypeError) as error:
        raise ChannelError(f"recorder channel: open frame {frame.payload[:200]!r}: {error}") from error


class RecordingSession:
    """Writes ``topic`` and ``message`` frames into an open :class:`BagWriter`.

    Under sim time, messages stamped 0 (received before the first /clock) are held and written with
    the first valid stamp, in order: a 0 timestamp would put the bag's start at the epoch and make a
    replay wait decades for the second message. A topic the writer refuses is reported once through
    ``on_error`` and its messages are dropped.
    """

    def __init__(self, writer: BagWriter, on_error: Callable[[str], None]) -> None:
        self.writer = writer
        self.on_error = on_error
        self.held: list[tuple[str, bytes]] = []
        self._failed_topics: set[str] = set()

    def handle(self, frame: Frame) -> None:
        if frame.kind == TOPIC:
            try:
                body = json.loads(frame.payload)
                msgtype, offers = str(body["type"]), [qos_from_json(o) for o in body["offers"]]
            except (ValueError, KeyError, TypeError) as error:
                raise ChannelError(f"recorder channel: topic frame for {frame.name}: {error}") from error
            self.add_topic(frame.name, msgtype, offers)
        elif frame.kind == MESSAGE:
            self.write(frame.name, frame.stamp_ns, frame.payload)
        else:
            raise ChannelError(f"recorder channel: a second {_KIND_NAMES[frame.kind]} frame")

    def add_topic(self, topic: str, msgtype: str, offers: Sequence[Qos]) -> None:
        try:
            self.writer.add_topic(topic, msgtype, offers)
        except BagError as error:
            self._failed_topics.add(topic)
            self.on_error(f"not recording {topic}: {error}")

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        if topic in self._failed_topics:
            return
        if stamp_ns <= 0:
            self.held.append((topic, data))
            return
        for held_topic, held_data in self.held:
            self.writer.write(held_topic, stamp_ns, held_data)
        self.held.clear()
        self.writer.write(topic, stamp_ns, data)

    def close(self) -> dict[str, int]:
        """Finalise the bag; messages still held (the clock never started) are stored at time 0."""
        if self.held and self.writer.is_open:
            self.on_error(f"{len(self.held)} messages received before any /clock are stored at time 0")
            for topic, data in self.held:
                self.writer.write(topic, 0, data)
        self.held.clear()
        self.writer.close()
        return dict(self.writer.counts)
