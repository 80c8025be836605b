"""Plain CDR (little endian, XCDR1) for the project's flat messages, both ways, without message objects.

What a publisher sends and a raw subscription takes: a 4-byte encapsulation header (``00 01 00 00``), then
each field in order, every primitive aligned to its size counted from after the header; a string is its
length with the terminating NUL (uint32), its bytes and the NUL; a sequence its count (uint32) and its
elements. A message object per element costs microseconds to build and convert (a MotionHorizon carries
two sequences of nine MotionParameters), so the nodes on the replay's hot path write and read these bytes
directly; ``rclpy.serialization`` of the same message gives the same fields (the tests compare both ways).
"""

from __future__ import annotations

import struct

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian; alignment counts from after it
_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_TIME = struct.Struct("<iI")


class CdrError(ValueError):
    """Bytes that are not the expected message: names the message type, the field and what was wrong."""


class CdrWriter:
    """Appends fields in order; :meth:`bytes` is the serialised message."""

    def __init__(self) -> None:
        self._parts: list[bytes] = [ENCAPSULATION]
        self._offset = 0

    def _put(self, data: bytes, align: int) -> None:
        pad = -self._offset % align
        if pad:
            self._parts.append(bytes(pad))
        self._parts.append(data)
        self._offset += pad + len(data)

    def u32(self, value: int) -> None:
        self._put(_U32.pack(value), 4)

    def time(self, sec: int, nanosec: int) -> None:
        """builtin_interfaces Time or Duration (int32 sec, uint32 nanosec)."""
        self._put(_TIME.pack(sec, nanosec), 4)

    def string(self, value: str) -> None:
        data = value.encode()
        self._put(_U32.pack(len(data) + 1) + data + b"\x00", 4)

    def boolean(self, value: bool) -> None:
        self._put(b"\x01" if value else b"\x00", 1)

    def float32_rows(self, rows: np.ndarray) -> None:
        """A sequence of messages of float32 fields only, one row each (columns in field order)."""
        values = np.ascontiguousarray(rows, dtype="<f4")
        self._put(_U32.pack(values.shape[0]), 4)
        self._put(values.tobytes(), 4)

    def bytes(self) -> bytes:
        return b"".join(self._parts)


class CdrReader:
    """Reads fields in order from serialised ``msgtype`` bytes; a field that does not fit raises
    :class:`CdrError` naming it."""

    def __init__(self, data: bytes | memoryview, msgtype: str) -> None:
        self._data = memoryview(data)
        self.msgtype = msgtype
        if bytes(self._data[:4]) != ENCAPSULATION:
            raise CdrError(f"{msgtype}: encapsulation {bytes(self._data[:4]).hex()}, expected "
                           f"{ENCAPSULATION.hex()} (plain CDR, little endian)")
        self._offset = 0  # counted from after the header, as the alignment is

    def _take(self, size: int, align: int, field: str) -> int:
        """The data index of ``size`` bytes of ``field`` at the next ``align`` boundary."""
        start = self._offset + (-self._offset % align)
        if 4 + start + size > len(self._data):
            raise CdrError(f"{self.msgtype}.{field}: needs {size} bytes at byte {4 + start}, the message has "
                           f"{len(self._data)}")
        self._offset = start + size
        return 4 + start

    def u32(self, field: str) -> int:
        return int(_U32.unpack_from(self._data, self._take(4, 4, field))[0])

    def time_ns(self, field: str) -> int:
        """builtin_interfaces Time or Duration as integer nanoseconds."""
        sec, nanosec = _TIME.unpack_from(self._data, self._take(8, 4, field))
        return int(sec) * 1_000_000_000 + int(nanosec)

    def string(self, field: str) -> str:
        size = self.u32(field)
        if size == 0:  # some writers send no terminator for ""
            return ""
        start = self._take(size, 1, field)
        raw = bytes(self._data[start:start + size])
        if raw[-1:] != b"\x00":
            raise CdrError(f"{self.msgtype}.{field}: string of {size} bytes without its NUL terminator")
        try:
            return raw[:-1].decode()
        except UnicodeDecodeError as error:
            raise CdrError(f"{self.msgtype}.{field}: not UTF-8 ({error})") from None

    def boolean(self, field: str) -> bool:
        return self._data[self._take(1, 1, field)] != 0

    def float32_rows(self, columns: int, field: str) -> np.ndarray:
        """A sequence of messages of ``columns`` float32 fields each -> (n, columns) float array."""
        count = self.u32(field)
        start = self._take(4 * columns * count, 4, field)
        return np.frombuffer(self._data, "<f4", columns * count, start).reshape(count, columns).astype(float)

    def _remaining(self) -> int:
        return len(self._data) - 4 - self._offset

    def end(self) -> None:
        """Check that nothing but alignment padding follows the last field."""
        if self._remaining() >= 8:  # a writer pads to at most 8 bytes
            raise CdrError(f"{self.msgtype}: {self._remaining()} bytes after its last field")
