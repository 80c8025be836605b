"""Every node's main(): SIGINT or SIGTERM shutting the ROS context down while a callback publishes is a
normal stop (exit 0), not a traceback.

rclpy's signal handler shuts the context down from C, between two Python bytecodes of whatever callback
runs; that callback's next publish raises RCLError ("publisher's context is invalid"). It happened to the
planner in 1 of about 15 demo runs (exit 1, every test of the demo failed). Here the race is made
deterministic: the spin call shuts the context down the way the signal handler does, then publishes.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

pytestmark = pytest.mark.ros


class PublishingNode(Node):
    """Stands in for a node class: publishes right after the context was shut down under it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__("shutdown_during_publish")
        self.publisher = self.create_publisher(Bool, "shutdown_race", 1)
        self.publishes_after_shutdown = 0
        # what the mains read from their node besides spinning it
        self.done = self.finished = False
        self.params = {"exit_when_done": False, "source": "file"}
        self.reader = SimpleNamespace(close=lambda: None)
        self.action = SimpleNamespace(destroy=lambda: None)

    def publish_during_shutdown(self, *args: Any, **kwargs: Any) -> None:
        rclpy.get_default_context().handle.shutdown()  # what rclpy's SIGINT/SIGTERM handler does, from C
        self.publishes_after_shutdown += 1
        self.publisher.publish(Bool(data=True))  # raises RCLError: the context is invalid

    run = publish_during_shutdown  # bag_player's main calls node.run()

    def summary(self) -> str:
        return "summary"

    def wait_for_delivery(self) -> None:
        pass

    def close(self) -> None:
        pass


@pytest.fixture(autouse=True)
def _fresh_default_context(monkeypatch: pytest.MonkeyPatch) -> None:
    """A main that fails here leaves rclpy's default context shut down from C but not reset: the next
    test's rclpy.init would refuse it. Each test starts from (and restores) an empty default context."""
    import rclpy.utilities

    monkeypatch.setattr(rclpy.utilities, "g_default_context", None)


MAINS = [
    ("motion_planner.planner_node", "MotionPlannerNode"),
    ("gesture_model.model_node", "GestureModelNode"),
    ("prosody_audio.prosody_node", "ProsodyNode"),
    ("gesture_bag.player_node", "BagPlayer"),
    ("gesture_sim.simulator_node", "SimulatorNode"),
]


@pytest.mark.parametrize(("module_name", "node_class"), MAINS)
def test_a_publish_racing_the_shutdown_signal_exits_cleanly(module_name: str, node_class: str,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    module = importlib.import_module(module_name)
    created: list[PublishingNode] = []

    def make(*args: Any, **kwargs: Any) -> PublishingNode:
        created.append(PublishingNode())
        return created[-1]

    def spin(node: PublishingNode, *args: Any, **kwargs: Any) -> None:
        node.publish_during_shutdown()

    spin_once: Callable[..., None] = spin
    monkeypatch.setattr(module, node_class, make)
    monkeypatch.setattr(rclpy, "spin", spin)
    monkeypatch.setattr(rclpy, "spin_once", spin_once)
    try:
        code = module.main([])
    except SystemExit as stop:  # the mains that report their status through sys.exit
        code = stop.code
    assert code in (0, None)
    assert created and created[0].publishes_after_shutdown == 1, "the race was not exercised"
    assert not rclpy.ok()
