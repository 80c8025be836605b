"""The graph split across two hosts: the audio node in one network namespace, model and planner in another.

Two network namespaces joined by a veth pair with addresses on a private /30 (10.213.7.1 and .2) stand in
for the robot (microphone + prosody_audio) and a workstation (gesture_model + motion_planner). DDS has to
discover and talk across the veth link: Fast DDS uses only UDPv4 (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, so
the shared-memory transport cannot short-cut the network on this one machine), discovery is unicast to the
other host (``ROS_STATIC_PEERS``) with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``. The test passes when
horizons that answer the robot's syllables, and the planner's trajectories, arrive back on the robot side.

Needs root and ``ip netns`` (skips with the reason otherwise). The namespaces and every process started in
them are removed by the fixture's finalizer, whatever happens.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SUBNET = ("10.213.7.1", "10.213.7.2")  # /30: the robot and the workstation


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)


class TwoHosts:
    def __init__(self, tag: str) -> None:
        self.robot, self.workstation = f"gst_robot_{tag}", f"gst_ws_{tag}"
        self.veth = (f"gvr{tag}"[:15], f"gvw{tag}"[:15])
        self.processes: list[subprocess.Popen[str]] = []

    def create(self) -> None:
        for ns in (self.robot, self.workstation):
            result = _ip("netns", "add", ns)
            if result.returncode != 0:
                raise PermissionError(f"ip netns add {ns}: {result.stderr.strip()}")
        steps = [
            ("link", "add", self.veth[0], "type", "veth", "peer", "name", self.veth[1]),
            ("link", "set", self.veth[0], "netns", self.robot),
            ("link", "set", self.veth[1], "netns", self.workstation),
        ]
        for ns, dev, address in ((self.robot, self.veth[0], SUBNET[0]), (self.workstation, self.veth[1], SUBNET[1])):
            steps += [
                ("-n", ns, "addr", "add", f"{address}/30", "dev", dev),
                ("-n", ns, "link", "set", dev, "multicast", "on"),
                ("-n", ns, "link", "set", dev, "up"),
                ("-n", ns, "link", "set", "lo", "up"),
                # DDS multicast (SPDP) goes out of the veth, not into the void
                ("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev),
            ]
        for step in steps:
            result = _ip(*step)
            if result.returncode != 0:
                raise RuntimeError(f"ip {' '.join(step)}: {result.stderr.strip()}")

    def env(self, peer: str) -> dict[str, str]:
        env = dict(os.environ)
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", ROS_STATIC_PEERS=peer, FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
        return env

    def start(self, ns: str, argv: list[str], peer: str) -> subprocess.Popen[str]:
        proc = subprocess.Popen(["ip", "netns", "exec", ns, *argv], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True, env=self.env(peer), cwd=REPO, start_new_session=True)
        self.processes.append(proc)
        return proc

    def destroy(self) -> None:
        for proc in self.processes:
            if proc.poll() is None:
                os.killpg(proc.pid, 2)
        for proc in self.processes:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, 9)
                proc.wait()
        for ns in (self.robot, self.workstation):
            _ip("netns", "del", ns)  # takes its end of the veth pair with it


@pytest.fixture
def two_hosts() -> Iterator[TwoHosts]:
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (run the suite as root to test the split graph)")
    if shutil.which("ip") is None:
        pytest.skip("'ip' (iproute2) is not installed: no network namespaces")
    hosts = TwoHosts(str(os.getpid() % 100000))
    try:
        hosts.create()
    except PermissionError as error:
        hosts.destroy()
        pytest.skip(f"network namespaces unavailable here: {error}")
    except BaseException:
        hosts.destroy()
        raise
    yield hosts
    hosts.destroy()


def _node_argv(name: str, parameters: dict[str, bool | int | float | str]) -> list[str]:
    """The graph's command line for one node (params file, remappings) plus ``parameters``."""
    from gesture_bringup.graph_spec import load_graph, ros_arguments
    from gesture_bringup.run_graph import find_executable

    node = load_graph().nodes[name]
    return [str(find_executable(node)), *ros_arguments(node, parameters)]


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(90)
def test_syllables_cross_to_the_workstation_and_horizons_and_trajectories_come_back(two_hosts: TwoHosts) -> None:
    from gesture_bringup.demo import default_utterance

    speech = default_utterance(1)
    robot_peer, workstation_peer = SUBNET[1], SUBNET[0]
    # the workstation: model and planner
    model = two_hosts.start(two_hosts.workstation, _node_argv("gesture_model", {}), workstation_peer)
    planner = two_hosts.start(two_hosts.workstation, _node_argv("motion_planner", {}), workstation_peer)
    # the robot: the audio node (starts its file once the model on the other host subscribes) and a probe
    prosody = two_hosts.start(two_hosts.robot, _node_argv("prosody_audio", {
        "file.path": str(speech), "file.wait_for_subscribers": 1, "file.loop": True}), robot_peer)
    probe = two_hosts.start(two_hosts.robot, [sys.executable, str(Path(__file__).with_name("horizon_probe.py")),
                                              "--min-seq", "3", "--trajectory", "--timeout", "50"], robot_peer)
    try:
        out, _ = probe.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        out = "probe did not finish"
    logs = {}
    for name, proc in (("model", model), ("planner", planner), ("prosody", prosody)):
        if proc.poll() is not None:
            logs[name] = f"exited {proc.returncode}: {proc.stdout.read()[-1500:] if proc.stdout else ''}"
    assert probe.returncode == 0, f"probe: {out}; nodes: {logs}"
    received = json.loads(out.strip().splitlines()[-1])
    assert received["max_syllable_seq"] >= 3 and received["trajectories"] > 0
    # the link really is the only way: the robot namespace cannot see the workstation's address otherwise
    route = _ip("-n", two_hosts.robot, "route", "get", SUBNET[1])
    assert two_hosts.veth[0] in route.stdout
