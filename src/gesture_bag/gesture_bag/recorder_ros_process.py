"""The ROS process of ``bag_recorder`` (see :mod:`gesture_bag.recorder_process` for why there are two).

It spins its executor in a worker thread whose callbacks only queue frames; its main thread sends them
down the pipe. It ignores SIGINT (a terminal's Ctrl-C reaches the whole process group; the bag process
decides), stops on SIGTERM, and dies with the bag process (``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import ctypes
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Protocol

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from gesture_bag.recorder_process import STOP_TIMEOUT_S
from gesture_ros.parameters import ParameterError

#: the ROS process sends what its callbacks queued within this time in one write
SEND_BATCH_S = 0.01


class FrameSource(Protocol):
    """A node whose callbacks queue encoded frames; ``closing`` drops later messages."""

    frames: queue.SimpleQueue[bytes]
    closing: bool


def _die_with(parent_pid: int) -> None:
    """Have the kernel SIGKILL this process when the bag process ends (Linux; elsewhere a no-op)."""
    if sys.platform.startswith("linux"):
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent_pid:  # it ended before the request took effect
        os._exit(1)


def _spin(executor: SingleThreadedExecutor, stop: threading.Event, errors: list[BaseException]) -> None:
    """The executor loop of the worker thread: until ``stop`` or rclpy shutdown; errors go to ``errors``."""
    try:
        while not stop.is_set() and executor.context.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    except BaseException as error:  # reported by the main thread
        if executor.context.ok():
            errors.append(error)
    finally:
        stop.set()


def _send_queued(node: FrameSource, channel_fd: int, timeout_s: float) -> None:
    """Write every queued frame to the pipe (waiting up to ``timeout_s`` for the first) in one batch."""
    batch: list[bytes] = []
    try:
        batch.append(node.frames.get(timeout=timeout_s) if timeout_s > 0 else node.frames.get_nowait())
        if timeout_s > 0:
            time.sleep(SEND_BATCH_S)  # one write (and one GIL hand-over) per batch, not per message
        while len(batch) < 10_000:
            batch.append(node.frames.get_nowait())
    except queue.Empty:
        pass
    data = memoryview(b"".join(batch))
    while data:  # a pipe takes a large write in parts
        data = data[os.write(channel_fd, data):]


def run_ros_process(channel_fd: int, parent_pid: int, args: list[str] | None,
                    make_node: Callable[[], FrameSource]) -> int:
    """The ROS half: the frames of the node ``make_node`` builds down the pipe ``channel_fd`` until SIGTERM or a
    closed pipe."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda _signum, _frame: stop.set())
    _die_with(parent_pid)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = make_node()
    except ParameterError as error:
        print(f"bag_recorder: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    assert isinstance(node, Node)
    executor.add_node(node)
    errors: list[BaseException] = []
    worker = threading.Thread(target=_spin, args=(executor, stop, errors), name="bag_recorder_executor",
                              daemon=True)
    worker.start()
    try:
        while not stop.is_set():
            _send_queued(node, channel_fd, timeout_s=0.1)  # SIGTERM's handler runs during this wait
        node.closing = True
        while not node.frames.empty():
            _send_queued(node, channel_fd, timeout_s=0.0)
    except BrokenPipeError:  # the bag process is gone: nothing to send to
        stop.set()
    finally:
        os.close(channel_fd)  # the bag process sees the pipe's end: everything is sent
    rclpy.try_shutdown()  # wakes the worker out of its wait
    worker.join(STOP_TIMEOUT_S)
    if worker.is_alive():  # stuck in a callback: the interpreter's exit would wait on it
        os._exit(0)
    executor.shutdown(timeout_sec=STOP_TIMEOUT_S)
    node.destroy_node()
    if errors:
        print(f"bag_recorder: {type(errors[0]).__name__}: {errors[0]}", file=sys.stderr)
        return 1
    return 0
