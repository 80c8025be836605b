"""The bag process of ``bag_recorder``: it owns the bag and never initialises ROS.

Two processes, so that stopping never depends on ROS. rclpy keeps the GIL in every call except its
wait-set and clock waits (graph queries, entity creation, take, publish, shutdown): a call stuck
there (a DDS lock, a busy domain) stops every Python thread of its process, signal handlers
included, so a recorder that wrote the bag in its ROS process could ignore SIGINT/SIGTERM for
minutes and, killed, leave a bag without its summary. Hence:

- The process the user starts (``main``) owns the bag and never initialises ROS: it starts the *ROS
  process* (this module again, told by ``CHANNEL_ENV`` where to write), reads its frames from a pipe
  (:mod:`gesture_bag.recording`: bag settings, topics, serialized messages) and writes them with a
  :class:`~gesture_bag.recording.RecordingSession`, flushing the file every ``FLUSH_PERIOD_S``.
  SIGINT/SIGTERM set a flag its loop sees within 0.1 s; it then sends SIGTERM to the ROS process,
  writes what still comes for at most ``STOP_TIMEOUT_S`` (until the pipe's end), closes the bag,
  kills the ROS process if it is still there and exits 0. A second signal skips that wait. A stop
  before the ROS process sent the bag settings leaves no bag (nothing was recorded) and exits 0; a
  signal during the first second or so (Python still importing, before ``main`` runs) ends the
  process by its default action, also before any bag exists. A ROS process stuck holding its GIL
  takes the frames it had not yet sent (its last ``SEND_BATCH_S`` or so) with it.
- The ROS process (:class:`BagRecorder`, :func:`run_ros_process`) spins its executor in a worker
  thread whose callbacks only queue frames; its main thread sends them down the pipe. It ignores
  SIGINT (a terminal's Ctrl-C reaches the whole process group; the bag process decides), stops on
  SIGTERM, and dies with the bag process (``PR_SET_PDEATHSIG``).
- A killed recorder (SIGKILL, power loss) keeps what it flushed: every ``FLUSH_PERIOD_S`` the open
  MCAP chunk is closed and written to the file (:meth:`gesture_bag.bag_io.BagWriter.flush`), sqlite3
  commits. The MCAP then lacks its summary and the bag its metadata.yaml, so rosbags cannot open it,
  but the ``mcap`` library's ``StreamReader`` (or ``mcap recover`` / ``ros2 bag reindex``) reads every
  flushed message.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from types import FrameType

from gesture_bag.bag_io import BagError, BagWriter
from gesture_bag.recording import OPEN, ChannelError, FrameDecoder, RecordingSession, open_settings

#: how often written messages go to the file (what a SIGKILL can lose at most)
FLUSH_PERIOD_S = 1.0
#: how long the ROS process may take, after the stop, to send what it has and exit
STOP_TIMEOUT_S = 3.0
_READ_BYTES = 1 << 20


class _Stop:
    """SIGINT/SIGTERM counter: the first asks for a stop, a second one to stop waiting for the ROS process."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, _signum: int, _frame: FrameType | None) -> None:
        self.count += 1


def _log(line: str) -> None:
    print(f"[bag_recorder] {line}", file=sys.stderr, flush=True)


def _start_ros_process(args: list[str] | None, ros_process: list[str],
                       channel_env: str) -> tuple[subprocess.Popen[bytes], int]:
    """The ROS process, with the ROS arguments of ``args`` (``sys.argv`` if None)."""
    read_fd, write_fd = os.pipe()
    arguments = (sys.argv if args is None else args)[1:]
    environment = dict(os.environ, **{channel_env: f"{write_fd}:{os.getpid()}"})
    try:
        process = subprocess.Popen([sys.executable, *ros_process, *arguments],
                                   env=environment, pass_fds=(write_fd,), stdin=subprocess.DEVNULL)
    finally:
        os.close(write_fd)
    return process, read_fd


def _read(channel_fd: int, timeout_s: float) -> bytes | None:
    """What the pipe has within ``timeout_s`` (b"" if nothing yet; None at its end)."""
    ready, _, _ = select.select([channel_fd], [], [], timeout_s)
    if not ready:
        return b""
    data = os.read(channel_fd, _READ_BYTES)
    return data if data else None


class _BagProcess:
    """The bag side of :func:`main`: frames from the pipe into a RecordingSession, flushed periodically."""

    def __init__(self, channel_fd: int) -> None:
        self.channel_fd = channel_fd
        self.decoder = FrameDecoder()
        self.session: RecordingSession | None = None
        self.ended = False  # the pipe reached its end (the ROS process closed it or exited)
        self._next_flush = time.monotonic() + FLUSH_PERIOD_S

    def pump(self, timeout_s: float) -> None:
        """Read and write what arrives within ``timeout_s``; BagError (cannot open) and ChannelError propagate."""
        data = _read(self.channel_fd, timeout_s)
        if data is None:
            self.ended = True
            return
        for frame in self.decoder.feed(data):
            if self.session is None:
                if frame.kind != OPEN:
                    raise ChannelError(f"recorder channel: first frame of kind {frame.kind}: expected the "
                                       f"bag settings")
                output, storage, overwrite = open_settings(frame)
                writer = BagWriter(output, storage, overwrite=overwrite)
                writer.open()
                self.session = RecordingSession(writer, on_error=_log)
                _log(f"recording to {writer.path} ({storage})")
            else:
                self.session.handle(frame)
        if self.session is not None and time.monotonic() >= self._next_flush:
            self.session.writer.flush()
            self._next_flush = time.monotonic() + FLUSH_PERIOD_S

    def close(self) -> None:
        if self.session is None:
            return
        counts = self.session.close()
        summary = ", ".join(f"{topic}: {count}" for topic, count in sorted(counts.items())) or "no topics"
        _log(f"bag {self.session.writer.path} closed, {sum(counts.values())} messages ({summary})")


def _end(process: subprocess.Popen[bytes], timeout_s: float) -> int:
    """The ROS process's exit code, killed (-9) if it has not exited within ``timeout_s``."""
    try:
        return process.wait(timeout=max(timeout_s, 0.0))
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


def record_bag(args: list[str] | None, ros_process: list[str], channel_env: str) -> int:
    """Start the ROS process (``sys.executable`` with ``ros_process`` and the ROS arguments of ``args``,
    told through ``channel_env`` where to write) and write its frames to the bag until a signal or the
    pipe's end; returns the exit code."""
    stop = _Stop()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    process, channel_fd = _start_ros_process(args, ros_process, channel_env)
    bag = _BagProcess(channel_fd)
    code = 0
    stop_deadline = float("inf")
    try:
        while not stop.count and not bag.ended:
            bag.pump(timeout_s=0.1)  # a signal's handler runs during this wait
        if stop.count:  # the ROS process sends what it has queued, then closes the pipe
            stop_deadline = time.monotonic() + STOP_TIMEOUT_S
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
            while not bag.ended and stop.count < 2 and time.monotonic() < stop_deadline:
                bag.pump(timeout_s=min(0.1, max(stop_deadline - time.monotonic(), 0.0)))
    except BagError as error:  # the bag cannot be created: nothing was recorded
        _log(str(error))
        code = 2
    except ChannelError as error:
        _log(f"{error}; closing the bag")
        code = 1
    finally:
        bag.close()
        os.close(channel_fd)
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
        # a ROS process that ended its pipe gets the rest of STOP_TIMEOUT_S to leave the DDS domain cleanly
        grace_s = STOP_TIMEOUT_S if stop_deadline == float("inf") else stop_deadline - time.monotonic()
        ros_code = _end(process, 0.0 if stop.count >= 2 else max(grace_s, 0.5))
    if code == 0 and not stop.count and ros_code != 0:  # the ROS process ended by itself, with an error
        code = ros_code if ros_code > 0 else 1
    return code

