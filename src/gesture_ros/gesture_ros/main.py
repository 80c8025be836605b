"""The ``main()`` every node shares: ``--help``, init, construct, spin, a clean stop and the exit status.

:func:`run_node` gives each node the same behaviour at its edges:

- ``--help`` / ``-h`` (before ``--ros-args``) prints the node's description and parameter table and
  returns 0 before ``rclpy.init``: nothing starts, nothing is created.
- A :class:`~gesture_ros.parameters.ParameterError` while the node is built (or any exception type
  the node maps to an exit status) ends the process with that status and the cause as its *last*
  line, ``<node>: <message>``, without a traceback (status 2 for parameters).
- Ctrl-C (SIGINT) and SIGTERM are a normal stop (status 0): rclpy's signal handler shuts the context
  down, the spin ends with ``KeyboardInterrupt`` or ``ExternalShutdownException``, or -- when the
  signal lands inside a callback -- that callback's next rclpy call fails (a publish raises rclpy's
  ``RCLError``, a ``RuntimeError``). An exception that comes once the context is shut down is taken
  as that race and not reported; rclpy has no public name for ``RCLError``, and the context's state is
  what tells the race from a bug (a bug while the context is fine still raises).
- The node's last words (``on_exit``) go to its logger, unless a signal stopped it: then to stderr
  (see :func:`say`). Logging would publish them to ``/rosout``, and rclpy shuts the context down from
  a thread of its own after the signal, so a log call at that moment prints "Failed to publish log
  message to rosout: publisher's context is invalid" (the context can still read as valid when the
  ``KeyboardInterrupt`` arrives).
"""

from __future__ import annotations

import sys
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from typing import TypeVar

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from gesture_ros.parameters import ParameterError, ParameterTable

NodeT = TypeVar("NodeT", bound=Node)
#: contexts of nodes that a signal is stopping (their context is shut down, or about to be)
_SIGNALLED: weakref.WeakSet[Context] = weakref.WeakSet()


def user_arguments(args: Sequence[str] | None) -> list[str]:
    """The program's own arguments: ``args`` (``sys.argv`` if None) without the program and ROS's part."""
    argv = list(sys.argv if args is None else args)[1:]
    return argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv


def help_requested(args: Sequence[str] | None) -> bool:
    return any(argument in ("-h", "--help") for argument in user_arguments(args))


def say(node: Node, text: str, error: bool = False) -> None:
    """Log ``text`` on the node's logger, or print it to stderr once a signal stops the node."""
    logger = node.get_logger()
    if node.context.ok() and node.context not in _SIGNALLED:
        (logger.error if error else logger.info)(text)
    else:  # the node's handle is gone with the context too: name it by its logger
        print(f"[{logger.name}] {text}", file=sys.stderr, flush=True)


#: a take that fails because a signal is shutting the context down can raise before rclpy.ok() turns False
#: (seen once at load 10: "Unable to convert call argument" from a subscription's take, the context still ok)
SHUTDOWN_RACE_S = 1.0


def _shut_down_within(timeout_s: float) -> bool:
    """Whether rclpy's default context is shut down now or within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while rclpy.ok():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True


def _one_line(error: BaseException) -> str:
    return "; ".join(line.strip() for line in str(error).splitlines() if line.strip()) or type(error).__name__


def run_node(make_node: Callable[[], NodeT], args: Sequence[str] | None = None, *, name: str, description: str,
             parameters: ParameterTable, spin: Callable[[NodeT], object] | None = None,
             exit_codes: Mapping[type[BaseException], int] | None = None,
             on_exit: Callable[[NodeT], None] | None = None) -> int:
    """Run one node to its end and return the process exit status (see the module docstring).

    ``make_node`` builds the node (after ``rclpy.init(args=args)``); ``spin`` runs it (default
    ``rclpy.spin``); ``exit_codes`` maps the node's own start-up errors (a bad model file, a missing
    bag) to exit statuses, checked in order; ``on_exit`` runs before the node is destroyed, whatever
    the end (use :func:`say` there).
    """
    if help_requested(args):
        print(parameters.help_text(name, description))
        return 0
    codes: dict[type[BaseException], int] = {ParameterError: 2, **(exit_codes or {})}
    rclpy.init(args=None if args is None else list(args))
    node: NodeT | None = None
    status, last_line = 0, ""
    try:
        node = make_node()
        if spin is None:
            rclpy.spin(node)
        else:
            spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        if node is not None:
            _SIGNALLED.add(node.context)
    except Exception as error:
        status = next((code for kind, code in codes.items() if isinstance(error, kind)), 0)
        if status:
            last_line = f"{name}: {_one_line(error)}"
        elif isinstance(error.__cause__ or error.__context__, KeyboardInterrupt):
            # Ctrl-C inside a pybind11 call (a subscription's or an action client's take) surfaces as the
            # binding's TypeError or RuntimeError caused by the KeyboardInterrupt
            if node is not None:
                _SIGNALLED.add(node.context)
        elif not _shut_down_within(SHUTDOWN_RACE_S):
            raise
        elif node is not None:  # SIGINT/SIGTERM shut the context down under a callback, whose next rclpy call failed
            _SIGNALLED.add(node.context)
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()  # also after a signal shut the context down (resets rclpy's default context)
    if last_line:
        print(last_line, file=sys.stderr, flush=True)
    return status
