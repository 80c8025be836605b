"""Rosbag2 files without ROS: byte-level writer and reader over the ``rosbags`` library.

The pipeline records and replays *serialized* messages (the CDR bytes exactly as they travel over
DDS), so this module never decodes a message: the nodes convert with
``rclpy.serialization.serialize_message`` / ``deserialize_message`` when they need objects.

What a bag written here contains (so ``ros2 bag info``, ``ros2 bag play`` and Foxglove open it):

* a rosbag2 directory: ``metadata.yaml`` (rosbag2 format version 9) and one storage file,
  ``<name>.mcap`` (default) or ``<name>.db3`` (sqlite3);
* per topic: name, type (``pkg/msg/Name``), serialization format ``cdr``, the publishers'
  ``offered_qos_profiles`` as rosbag2 writes them (a list of QoS dicts; in MCAP also in each
  channel's metadata), and the RIHS01 type hash (``type_description_hash``);
* the full message definition of every type (MCAP schema records, encoding ``ros2msg``; sqlite3
  ``message_definitions`` table), so a reader that has never seen ``gesture_interfaces`` decodes it.

Message definitions and type hashes come from a ``rosbags`` typestore (:class:`MessageTypes`):
the built-in store of the newest ROS 2 distribution the library knows (Kilted when available,
else Jazzy), plus types read from ``.msg`` files found through the ament index
(``<prefix>/share/<package>/msg/<Name>.msg`` for every prefix on ``AMENT_PREFIX_PATH``) — the
project's ``gesture_interfaces`` and anything else a recorded topic uses. The RIHS01 hashes this
produces equal those that rosidl generates for Kilted (checked in ``test/gesture_bag``).

Errors: every failure a user can cause (missing or corrupt bag, existing output, unknown type,
bad QoS metadata) is a :class:`BagError` whose message names the path or topic.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

#: The pipeline's topics: what the recorder records when no topic list is given. The voice activity and
#: the emphasis onsets are among them so that a replay's model and planner hear what the live ones did.
DEFAULT_TOPICS: tuple[str, ...] = (
    "/speech/syllables",
    "/speech/voice_activity",
    "/speech/emphasis",
    "/gesture/horizon",
    "/joint_trajectory",
    "/joint_states",
    "/clock",
    "/audio",
)
STORAGES: tuple[str, ...] = ("mcap", "sqlite3")
_STORAGE_PLUGINS = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_STORAGE_SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}
#: rosbag2 metadata version written (Jazzy and later read it; QoS enums as names)
BAG_FORMAT_VERSION: Literal[9] = 9
#: rmw's "infinite" duration (deadline, lifespan, lease) as rosbag2 stores it
INFINITE_DURATION = QosTime(9223372036, 854775807)
#: newest ROS 2 distributions first: the first one the installed rosbags knows is used
_PREFERRED_STORES = ("ROS2_KILTED", "ROS2_JAZZY")


class BagError(RuntimeError):
    """A bag that cannot be written or read; the message names the path (or topic) and the problem."""


class BagExistsError(BagError):
    """The output path already exists and overwriting was not asked for."""


# ----- message types ------------------------------------------------------------------------


def _default_store() -> Stores:
    for name in _PREFERRED_STORES:
        if name in Stores.__members__:
            return Stores[name]
    raise BagError(f"the installed rosbags library knows none of {_PREFERRED_STORES}; upgrade rosbags")


def ament_prefixes(environ: dict[str, str] | None = None) -> list[Path]:
    """The install prefixes of the ament index (``AMENT_PREFIX_PATH``, first wins)."""
    value = (os.environ if environ is None else environ).get("AMENT_PREFIX_PATH", "")
    return [Path(p) for p in value.split(os.pathsep) if p]


def _referenced_types(fields: Any) -> Iterator[str]:
    """Names of the message types a rosbags field list refers to (nested in arrays/sequences too)."""
    for _, description in fields:
        node = description
        while node[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            node = node[1][0]
        if node[0] == Nodetype.NAME:
            yield str(node[1])


class MessageTypes:
    """A rosbags typestore that finds missing message types in the ament index.

    ``ensure(msgtype)`` makes ``msgtype`` (and every type it refers to) known, reading
    ``share/<pkg>/msg/<Name>.msg`` from the first prefix that has it. Types are always named
    ``pkg/msg/Name`` (the form rclpy's graph API and rosbag2 use).
    """

    def __init__(
        self,
        store: Stores | None = None,
        prefixes: Sequence[Path] | None = None,
        preload_packages: Iterable[str] = ("gesture_interfaces",),
    ) -> None:
        self.store = store if store is not None else _default_store()
        self.typestore: Typestore = get_typestore(self.store)
        self.prefixes = list(prefixes) if prefixes is not None else ament_prefixes()
        self.msg_files: dict[str, Path] = {}  # types read from .msg files, and where from
        for package in preload_packages:
            self.load_package(package)

    def _find_msg_file(self, msgtype: str) -> Path | None:
        package, kind, name = _split_type(msgtype)
        for prefix in self.prefixes:
            candidate = prefix / "share" / package / kind / f"{name}.msg"
            if candidate.is_file():
                return candidate
        return None

    def load_package(self, package: str) -> list[str]:
        """Register every ``.msg`` of ``package`` from the ament index; returns the type names.

        Raises BagError when no prefix has ``share/<package>/msg``.
        """
        for prefix in self.prefixes:
            folder = prefix / "share" / package / "msg"
            if folder.is_dir():
                names = [f"{package}/msg/{path.stem}" for path in sorted(folder.glob("*.msg"))]
                for name in names:
                    self.ensure(name)
                return names
        searched = ", ".join(str(p) for p in self.prefixes) or "(AMENT_PREFIX_PATH is empty)"
        raise BagError(f"message package {package!r}: no share/{package}/msg in the ament prefixes {searched}")

    def ensure(self, msgtype: str) -> None:
        """Make ``msgtype`` known (with its dependencies); BagError naming the type if impossible."""
        pending = [msgtype]
        while pending:
            name = pending.pop()
            if name in self.typestore.fielddefs:
                continue
            path = self._find_msg_file(name)
            if path is None:
                raise BagError(
                    f"message type {name!r}: not in the rosbags {self.store.value} typestore and no "
                    f"share/{'/'.join(_split_type(name)[:2])}/{_split_type(name)[2]}.msg in the ament prefixes"
                )
            try:
                types = get_types_from_msg(path.read_text(encoding="utf-8"), name)
            except Exception as error:  # rosbags raises its own parser errors
                raise BagError(f"message type {name!r}: cannot parse {path}: {error}") from error
            self.typestore.register(types)
            self.msg_files[name] = path
            for _, fields in types.values():
                pending.extend(t for t in _referenced_types(fields) if t not in self.typestore.fielddefs)

    def definition(self, msgtype: str) -> str:
        """The full ``ros2msg`` definition (with the definitions it depends on), as rosbag2 stores it."""
        self.ensure(msgtype)
        text, _ = self.typestore.generate_msgdef(msgtype, ros_version=2)
        return text

    def type_hash(self, msgtype: str) -> str:
        """The RIHS01 type hash (``RIHS01_<sha256>``), as rosidl computes it."""
        self.ensure(msgtype)
        return self.typestore.hash_rihs01(msgtype)


def _split_type(msgtype: str) -> tuple[str, str, str]:
    parts = msgtype.split("/")
    if len(parts) == 2:  # "std_msgs/String": accept the short form
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise BagError(f"message type {msgtype!r}: expected 'package/msg/Name'")
    return parts[0], parts[1], parts[2]


# ----- QoS ------------------------------------------------------------------------------------


def make_qos(
    reliability: str = "reliable",
    durability: str = "volatile",
    depth: int = 10,
    history: str = "keep_last",
) -> Qos:
    """A QoS profile record as rosbag2 stores it (names as in rosbag2 metadata: ``reliable``, ...)."""
    try:
        return Qos(
            history=QosHistory[history.upper()],
            depth=int(depth),
            reliability=QosReliability[reliability.upper()],
            durability=QosDurability[durability.upper()],
            deadline=INFINITE_DURATION,
            lifespan=INFINITE_DURATION,
            liveliness=QosLiveliness.AUTOMATIC,
            liveliness_lease_duration=INFINITE_DURATION,
            avoid_ros_namespace_conventions=False,
        )
    except KeyError as error:
        raise BagError(f"QoS: unknown policy value {error} "
                       f"(reliability {reliability!r}, durability {durability!r}, history {history!r})") from None


@dataclass(frozen=True)
class AdaptedQos:
    """The QoS to subscribe (recorder) or publish (player) with, adapted from the publishers' offers."""

    reliable: bool
    transient_local: bool
    depth: int


def adapt_qos(offered: Sequence[Qos], default_depth: int = 10) -> AdaptedQos:
    """Reliable only if every offering publisher is; transient-local only if every one is.

    This is rosbag2's adaptation. Recorder: a reliable request would not match a best-effort
    publisher, so one best-effort offer makes the subscription best-effort; transient-local is
    requested only when every publisher keeps history for late joiners. Player: offering what
    every original publisher offered lets the same subscribers match as in the live run. The
    depth is the largest offered KEEP_LAST depth, at least ``default_depth`` (DDS does not tell
    subscribers a publisher's depth: graph-derived profiles carry depth 0, history unknown).
    """
    if not offered:
        return AdaptedQos(reliable=True, transient_local=False, depth=default_depth)
    reliable = all(q.reliability == QosReliability.RELIABLE for q in offered)
    transient_local = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
    depths = [q.depth for q in offered if q.history == QosHistory.KEEP_LAST]
    return AdaptedQos(reliable, transient_local, max([default_depth, *depths]))


# ----- writer ---------------------------------------------------------------------------------


def _looks_like_bag(path: Path) -> bool:
    """A directory holding only rosbag2 files (metadata.yaml, *.mcap, *.db3 and sqlite side files)."""
    if not path.is_dir():
        return False
    allowed = (".mcap", ".db3", ".yaml", ".db3-wal", ".db3-shm", ".db3-journal")
    entries = list(path.iterdir())
    return bool(entries) and all(e.is_file() and e.name.endswith(allowed) for e in entries)


def check_storage(storage: str) -> str:
    if storage not in STORAGES:
        raise BagError(f"storage {storage!r}: expected one of {STORAGES}")
    return storage


class BagWriter:
    """Write serialized (CDR) messages to a new rosbag2 bag.

    Usage::

        with BagWriter("out/run1", storage="mcap") as bag:
            bag.add_topic("/speech/syllables", "gesture_interfaces/msg/SyllableProsody", [make_qos()])
            bag.write("/speech/syllables", stamp_ns, cdr_bytes)

    ``path`` is the bag directory. An existing path is refused (:class:`BagExistsError`) unless
    ``overwrite`` is true, and even then only a directory that holds nothing but bag files (or
    an empty one) is deleted. The bag is valid only after :meth:`close` (MCAP summary, metadata.yaml).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        storage: str = "mcap",
        *,
        overwrite: bool = False,
        types: MessageTypes | None = None,
    ) -> None:
        self.path = Path(path)
        self.storage = check_storage(storage)
        self.overwrite = overwrite
        self.types = types if types is not None else MessageTypes()
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    def open(self) -> None:
        if self.path.exists() or self.path.is_symlink():
            if not self.overwrite:
                raise BagExistsError(
                    f"bag output {self.path} already exists; choose another path or set overwrite (it is not replaced)"
                )
            empty_dir = self.path.is_dir() and not any(self.path.iterdir())
            if not (empty_dir or _looks_like_bag(self.path)):
                raise BagExistsError(
                    f"bag output {self.path} exists and is not a rosbag2 directory; refusing to delete it "
                    f"even with overwrite"
                )
            shutil.rmtree(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        writer = Writer(self.path, version=BAG_FORMAT_VERSION, storage_plugin=_STORAGE_PLUGINS[self.storage])
        try:
            writer.open()
        except Exception as error:
            raise BagError(f"bag output {self.path}: cannot create ({error})") from error
        self._writer = writer

    def add_topic(self, topic: str, msgtype: str, offered_qos_profiles: Sequence[Qos] = ()) -> None:
        """Declare a topic before writing to it (message definition and type hash from :attr:`types`)."""
        writer = self._require_open()
        if topic in self._connections:
            known = self._connections[topic].msgtype
            raise BagError(f"bag {self.path}: topic {topic} already added with type {known}")
        definition = self.types.definition(msgtype)
        connection = writer.add_connection(
            topic,
            msgtype,
            msgdef=definition,
            rihs01=self.types.type_hash(msgtype),
            offered_qos_profiles=list(offered_qos_profiles),
        )
        self._connections[topic] = connection
        self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized message received at ``timestamp_ns`` (ROS time, ns)."""
        writer = self._require_open()
        connection = self._connections.get(topic)
        if connection is None:
            raise BagError(f"bag {self.path}: topic {topic} was not added before writing")
        if timestamp_ns < 0:
            raise BagError(f"bag {self.path}: topic {topic}: negative timestamp {timestamp_ns} ns")
        writer.write(connection, int(timestamp_ns), data)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Put everything written so far into the file, so a killed writer leaves it readable.

        MCAP: close the pending chunk (rosbags starts a new one) and flush the file buffer; sqlite3:
        commit. The file then lacks its summary (MCAP) and the bag its metadata.yaml, but the
        ``mcap`` library's ``StreamReader`` (or ``mcap recover``) reads every flushed message. Uses
        the storage objects of rosbags' Writer (it has no public flush); without them it does nothing.
        """
        storage = getattr(self._writer, "storage", None)
        if storage is None:
            return
        if hasattr(storage, "close_chunk") and hasattr(storage, "bio") and hasattr(storage, "chunk"):
            if storage.chunk.bio.tell() > 0:
                storage.close_chunk()
            storage.bio.flush()
        elif hasattr(storage, "conn"):
            storage.conn.commit()

    def close(self) -> None:
        """Finish the storage file and write metadata.yaml; closing twice is harmless."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()

    def _require_open(self) -> Writer:
        if self._writer is None:
            raise BagError(f"bag {self.path}: not open for writing")
        return self._writer

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


# ----- reader ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class TopicInfo:
    """One recorded topic."""

    name: str
    msgtype: str
    message_count: int
    offered_qos_profiles: tuple[Qos, ...]
    #: full ros2msg definition stored in the bag ("" if the bag has none)
    definition: str
    type_hash: str


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, receive time (ns) and the serialized CDR bytes."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


class BagReader:
    """Read a rosbag2 bag (a directory with metadata.yaml, or a bare ``.mcap`` / ``.db3`` file).

    Opening checks the path exists and the storage parses; every failure is a
    :class:`BagError` naming the path. :meth:`messages` yields :class:`BagMessage` in
    timestamp order, optionally for some topics only.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"bag {self.path}: no such file or directory")
        if self.path.is_dir() and not (self.path / "metadata.yaml").is_file():
            raise BagError(
                f"bag {self.path}: no metadata.yaml (not a rosbag2 directory, or the recorder was killed "
                f"before closing the bag)"
            )
        if self.path.is_file() and self.path.suffix not in _STORAGE_SUFFIXES:
            raise BagError(f"bag {self.path}: expected a rosbag2 directory or a .mcap/.db3 file")
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except Exception as error:  # rosbags raises ReaderError, sqlite3, YAML and struct errors
            raise BagError(f"bag {self.path}: cannot be read (corrupt or truncated?): {error}") from error
        self._connections = list(self._reader.connections)
        self.topics: dict[str, TopicInfo] = {}
        for connection in self._connections:
            ext = connection.ext
            qos = tuple(ext.offered_qos_profiles) if isinstance(ext, ConnectionExtRosbag2) else ()
            previous = self.topics.get(connection.topic)
            count = connection.msgcount + (previous.message_count if previous else 0)
            self.topics[connection.topic] = TopicInfo(
                name=connection.topic,
                msgtype=connection.msgtype,
                message_count=count,
                offered_qos_profiles=qos,
                definition=connection.msgdef.data,
                type_hash=connection.digest,
            )

    @property
    def storage(self) -> str:
        if self.path.is_file():
            return _STORAGE_SUFFIXES[self.path.suffix]
        files = [p.suffix for p in self.path.iterdir() if p.suffix in _STORAGE_SUFFIXES]
        return _STORAGE_SUFFIXES[files[0]] if files else "unknown"

    @property
    def message_count(self) -> int:
        return int(self._reader.message_count)

    @property
    def start_time_ns(self) -> int:
        """Timestamp of the earliest message (0 for an empty bag)."""
        return int(self._reader.start_time) if self.message_count else 0

    @property
    def end_time_ns(self) -> int:
        """Timestamp of the latest message (0 for an empty bag)."""
        return int(self._reader.end_time) - 1 if self.message_count else 0

    @property
    def duration_ns(self) -> int:
        return self.end_time_ns - self.start_time_ns

    def messages(
        self, topics: Iterable[str] | None = None, start_ns: int | None = None, stop_ns: int | None = None
    ) -> Iterator[BagMessage]:
        """Messages in timestamp order; ``topics`` restricts to those names (unknown names are ignored)."""
        wanted = None if topics is None else set(topics)
        connections = [c for c in self._connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        try:
            for connection, timestamp, data in self._reader.messages(connections, start_ns, stop_ns):
                yield BagMessage(connection.topic, connection.msgtype, int(timestamp), bytes(data))
        except Exception as error:
            raise BagError(f"bag {self.path}: reading messages failed (corrupt or truncated?): {error}") from error

    def close(self) -> None:
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
