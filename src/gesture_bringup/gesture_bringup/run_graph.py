"""Start a node graph of config/graph.yaml as processes: the pip environment's `ros2 launch`.

    run_graph pipeline [use_sim_time:=true] [video_path:=out.mp4]
    run_graph sim --dry-run      # print the command lines as JSON

Each node runs from the executable colcon installed (install/<package>/lib/<package>/<executable>,
where launch_ros looks too) with `--ros-args -r __node:=<name> --params-file <yaml> -r ... -p ...`,
exactly the arguments launch/*.launch.py give launch_ros (test/launch/test_launch_equivalence.py
checks it). A node is ready when it has subscribed to its inputs (the graph file's `inputs`), as the ROS
graph shows them; the sources (`starts_last`: the speech, the bag) start once the others are ready. The
run ends as under ros2 launch: when a node exits, the others get the graph's shutdown_delay_s, then all
stop; a node failing stops the graph at once and exits 1. Ctrl-C stops every node with SIGINT, then
SIGTERM after a grace period. Every failure exits non-zero with its cause as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from gesture_bringup.graph_spec import STOP_GRACE_S, GraphSpec, GraphSpecError, NodeSpec, load_graph, ros_arguments

#: SIGINT -> SIGTERM after STOP_GRACE_S, then SIGKILL after this long more
KILL_GRACE_S = 5.0
#: the nodes subscribe to their inputs once their models, libraries and simulations are loaded
READY_TIMEOUT_S = 90.0
POLL_S = 0.05


class GraphRunError(RuntimeError):
    """The graph cannot start or finish; the message names the node and the cause."""


def find_executable(node: NodeSpec) -> Path:
    """Look the executable up in every AMENT_PREFIX_PATH prefix, as launch_ros does."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes:
        candidate = Path(prefix) / "lib" / node.package / node.executable
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise GraphSpecError(
        f"node {node.name}: executable {node.executable!r} of package {node.package!r} not found in "
        f"AMENT_PREFIX_PATH ({len(prefixes)} prefixes); run `bash scripts/setup.sh` and `source scripts/env.sh`"
    )


def plan(spec: GraphSpec, graph: str, values: dict[str, str]) -> list[dict[str, Any]]:
    """Command lines for every node of ``graph``, without starting anything."""
    overrides = spec.parameter_overrides(graph, values)
    commands = []
    for node in spec.nodes_of(graph):
        commands.append({
            "name": node.name,
            "package": node.package,
            "executable": node.executable,
            "ros_args": ros_arguments(node, overrides[node.name]),
        })
    return commands


class GraphProbe:
    """A small rclpy node of its own context that reads the ROS graph: who subscribes to a topic.

    Graph queries read the middleware's discovery cache, so the probe needs no spinning.
    """

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions

        self._context = Context()
        rclpy.init(context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node(f"run_graph_probe_{os.getpid()}", context=self._context,
                                       start_parameter_services=False)

    def subscribers(self, topic: str) -> set[str]:
        """Fully qualified names of the nodes with a subscription on ``topic`` (an absolute name)."""
        return {f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                for info in self._node.get_subscriptions_info_by_topic(topic)}

    def has_publisher(self, topic: str) -> bool:
        return self._node.count_publishers(topic) > 0

    def close(self) -> None:
        self._node.destroy_node()
        self._context.try_shutdown()


class GraphRun:
    """The nodes of a graph as child processes (each in its own session); every output line goes to ``sink``.

    ``extra_args`` appends arguments to a node's command line (after its ``--ros-args``).
    """

    def __init__(self, spec: GraphSpec, graph: str, values: dict[str, str],
                 sink: Callable[[str, str], None] | None = None,
                 extra_args: Mapping[str, list[str]] | None = None, cwd: Path | None = None) -> None:
        self.spec = spec
        self.graph = graph
        self.argv: dict[str, list[str]] = {}
        for command in plan(spec, graph, values):
            name = str(command["name"])
            self.argv[name] = [str(find_executable(spec.nodes[name])), *command["ros_args"],
                               *(extra_args or {}).get(name, [])]
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._readers: list[threading.Thread] = []
        self._sink = sink if sink is not None else _print_line
        self._cwd = cwd
        self._lock = threading.Lock()
        self._probe: GraphProbe | None = None

    # ----- processes ------------------------------------------------------------------------------------

    def start(self, names: Iterable[str] | None = None) -> None:
        """Start these nodes (default: every node not started yet), in the graph's order."""
        wanted = set(self.argv) if names is None else set(names)
        unknown = sorted(wanted - set(self.argv))
        if unknown:
            raise GraphRunError(f"graph {self.graph} has no node(s) {unknown}; it has {list(self.argv)}")
        for name in self.argv:
            if name not in wanted or name in self.procs:
                continue
            argv = self.argv[name]
            proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    start_new_session=True, cwd=self._cwd)
            self.procs[name] = proc
            reader = threading.Thread(target=self._pump, args=(name, proc), daemon=True)
            reader.start()
            self._readers.append(reader)
            self._emit("run_graph", f"started {name} (pid {proc.pid}): {' '.join(argv)}")

    def _pump(self, name: str, proc: subprocess.Popen[bytes]) -> None:
        assert proc.stdout is not None
        for raw in iter(proc.stdout.readline, b""):
            self._emit(name, raw.decode(errors="replace").rstrip("\n"))

    def _emit(self, name: str, line: str) -> None:
        with self._lock:
            self._sink(name, line)

    def exited(self, name: str) -> int | None:
        """The node's exit code, or None while it runs (or was never started)."""
        proc = self.procs.get(name)
        return None if proc is None else proc.poll()

    def failed(self) -> dict[str, int]:
        return {n: code for n in self.procs if (code := self.exited(n)) not in (None, 0)}

    def finished(self) -> list[str]:
        return [n for n in self.procs if self.exited(n) == 0]

    def stop(self) -> dict[str, int]:
        """SIGINT every running node, SIGTERM after STOP_GRACE_S, SIGKILL after KILL_GRACE_S more; exit codes."""
        running = [n for n, p in self.procs.items() if p.poll() is None]
        for name in running:
            _signal_group(self.procs[name], signal.SIGINT)
        for sig, grace in ((signal.SIGTERM, STOP_GRACE_S), (signal.SIGKILL, KILL_GRACE_S)):
            deadline = time.monotonic() + grace
            for name in running:
                proc = self.procs[name]
                try:
                    proc.wait(timeout=max(POLL_S, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self._emit("run_graph", f"{name} did not stop within {grace:.0f} s; sending {sig.name}")
                    _signal_group(proc, sig)
        for proc in self.procs.values():
            proc.wait()
        for reader in self._readers:
            reader.join(timeout=2.0)
        if self._probe is not None:
            self._probe.close()
            self._probe = None
        return {n: p.returncode for n, p in self.procs.items()}

    def stop_node(self, name: str) -> int:
        """Stop one node as :meth:`stop` does (SIGINT, then SIGTERM and SIGKILL after their graces) and forget
        it, so that :meth:`start` can start it again; its exit code."""
        proc = self.procs.pop(name, None)
        if proc is None:
            raise GraphRunError(f"node {name} was not started")
        for sig, grace in ((signal.SIGINT, STOP_GRACE_S), (signal.SIGTERM, KILL_GRACE_S)):
            if proc.poll() is not None:
                break
            _signal_group(proc, sig)
            try:
                proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                self._emit("run_graph", f"{name} did not stop within {grace:.0f} s after {sig.name}")
        if proc.poll() is None:
            _signal_group(proc, signal.SIGKILL)
        code = proc.wait()
        self._emit("run_graph", f"stopped {name} (exit code {code})")
        return code

    # ----- readiness from the ROS graph -------------------------------------------------------------------

    def inputs(self, names: Iterable[str] | None = None) -> dict[str, list[str]]:
        """Per node, the topics it subscribes to when ready: its ``inputs``, remapped as in the graph."""
        chosen = self.procs if names is None else names
        result = {}
        for name in chosen:
            node = self.spec.nodes[name]
            remaps = dict(node.remappings)
            result[name] = [_absolute(remaps.get(topic, topic)) for topic in node.inputs]
        return result

    def missing_subscriptions(self, wanted: Mapping[str, Iterable[str]]) -> list[str]:
        """``node on topic`` for every wanted subscription the ROS graph does not show (yet); for a node with
        ``inputs_if_published``, only topics that have a publisher count."""
        if self._probe is None:
            self._probe = GraphProbe()
        missing = []
        for name, topics in wanted.items():
            when_published = name in self.spec.nodes and self.spec.nodes[name].inputs_if_published
            for topic in topics:
                if when_published and not self._probe.has_publisher(topic):
                    continue
                if f"/{name}" not in self._probe.subscribers(topic):
                    missing.append(f"{name} on {topic}")
        return missing

    def wait_subscribed(self, wanted: Mapping[str, Iterable[str]] | None = None,
                        timeout_s: float = READY_TIMEOUT_S, stop: threading.Event | None = None) -> bool:
        """Wait until each node has subscribed to each topic (default: every started node to its inputs).

        Returns True then, False if ``stop`` is set first. GraphRunError when a node exits meanwhile or the
        time runs out, naming what is missing.
        """
        wanted = self.inputs() if wanted is None else wanted
        deadline = time.monotonic() + timeout_s
        while True:
            if stop is not None and stop.is_set():
                return False
            for name in self.procs:
                code = self.exited(name)
                if code is not None:
                    raise GraphRunError(f"node {name} exited with code {code} while the graph was starting")
            missing = self.missing_subscriptions(wanted)
            if not missing:
                return True
            if time.monotonic() > deadline:
                raise GraphRunError(f"not subscribed within {timeout_s:.0f} s: {', '.join(missing)}")
            time.sleep(POLL_S)

    # ----- the end of the run ----------------------------------------------------------------------------

    def wait_for_end(self, stop: threading.Event | None = None, deadline: float | None = None) -> str:
        """Block until the run is over; returns why (a node finished or failed, stop set, deadline passed).

        A node exiting with 0 is the graph's natural end: the others get ``shutdown_delay_s`` more.
        """
        end_at: float | None = None
        reason = ""
        while True:
            failed = self.failed()
            if failed:
                name, code = next(iter(failed.items()))
                return f"node {name} exited with code {code}"
            now = time.monotonic()
            if end_at is None:
                done = self.finished()
                if done:
                    reason = f"node {done[0]} finished"
                    end_at = now + self.spec.shutdown_delay_s
                elif stop is not None and stop.is_set():
                    return "stopped"
                elif deadline is not None and now >= deadline:
                    return "time is up"
            if end_at is not None and (now >= end_at or all(p.poll() is not None for p in self.procs.values())):
                return reason
            time.sleep(POLL_S)


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def _signal_group(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def _print_line(name: str, line: str) -> None:
    print(f"[{name}] {line}", flush=True)


def run(spec: GraphSpec, graph: str, values: dict[str, str]) -> int:
    """The CLI's run: start every node, report readiness, stop at the run's end; 0, or 1 with the cause."""
    graph_run = GraphRun(spec, graph, values)
    stopping = threading.Event()

    def request_stop(signum: int, _frame: object) -> None:
        stopping.set()

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    cause = None
    sources = [name for name in graph_run.argv if spec.nodes[name].starts_last]
    try:
        graph_run.start(name for name in graph_run.argv if name not in sources)
        wanted = {name: topics for name, topics in graph_run.inputs().items() if topics}
        if wanted:
            try:
                if graph_run.wait_subscribed(wanted, stop=stopping):
                    ready = "; ".join(f"{name} on {', '.join(topics)}" for name, topics in wanted.items())
                    print(f"[run_graph] ready (subscribed): {ready}", flush=True)
            except GraphRunError as error:
                if not graph_run.finished():  # a node that ended normally already is the run's end, not an error
                    cause = str(error)
        if cause is None and not graph_run.finished() and not stopping.is_set():
            graph_run.start(sources)
        if cause is None:
            reason = graph_run.wait_for_end(stopping)
            print(f"[run_graph] {reason}; stopping the graph", flush=True)
            if graph_run.failed():
                cause = reason
    finally:
        codes = graph_run.stop()
    late = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
    if cause is None and late:
        cause = f"nodes failed while stopping (exit codes {late})"
    if cause is not None:
        print(f"run_graph: {cause}", file=sys.stderr, flush=True)
        return 1
    return 0


def _epilog(spec: GraphSpec | None, error: str | None) -> str:
    if spec is None:
        return f"(cannot list graphs and arguments: {error})"
    lines = [f"graphs ({spec.source}):"]
    lines += [f"  {name:10s} {', '.join(members)}" for name, members in spec.graphs.items()]
    lines.append("launch arguments (name:=value):")
    for arg in spec.arguments.values():
        lines.append(f"  {arg.name} ({arg.value_type}, default {arg.default!r}): {arg.description}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    graph_file = None
    if "--graph-file" in argv[:-1]:
        graph_file = argv[argv.index("--graph-file") + 1]
    try:
        listed: GraphSpec | None = load_graph(graph_file)
        list_error = None
    except GraphSpecError as error:
        listed, list_error = None, str(error)
    parser = argparse.ArgumentParser(prog="run_graph", description=__doc__, epilog=_epilog(listed, list_error),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("graph", help="graph name in the graph file (listed below)")
    parser.add_argument("arguments", nargs="*", help="launch arguments as name:=value (listed below)")
    parser.add_argument("--graph-file", help="graph file (default: the installed config/graph.yaml)")
    parser.add_argument("--dry-run", action="store_true", help="print the command lines as JSON and exit")
    args = parser.parse_intermixed_args(argv)
    try:
        values: dict[str, str] = {}
        for item in args.arguments:
            name, sep, value = item.partition(":=")
            if not sep or not name:
                raise GraphSpecError(f"launch argument {item!r}: expected name:=value")
            values[name] = value
        if listed is None:
            raise GraphSpecError(str(list_error))
        if args.dry_run:
            print(json.dumps(plan(listed, args.graph, values), indent=2))
            return 0
        return run(listed, args.graph, values)
    except GraphSpecError as exc:
        print(f"run_graph: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
