"""Start a node graph of config/graph.yaml as processes: the pip environment's `ros2 launch`.

    python scripts/run_graph.py pipeline [use_sim_time:=true] [video_path:=out.mp4] [--until simulator]
    python scripts/run_graph.py sim --dry-run      # print the command lines as JSON

Each node runs from the executable colcon installed (install/<package>/lib/<package>/<executable>,
where launch_ros looks too) with `--ros-args -r __node:=<name> --params-file <yaml> -r ... -p ...`,
exactly the arguments launch/*.launch.py give launch_ros (test/launch/test_launch_equivalence.py
checks it). Ctrl-C stops every node with SIGINT, then SIGTERM after a grace period.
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
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "launch"))
from graph_spec import DEFAULT_GRAPH_FILE, GraphSpec, GraphSpecError, NodeSpec, load_graph, ros_arguments

GRACE_S = 10.0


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


def _pump(name: str, stream, out) -> None:
    for line in iter(stream.readline, b""):
        out.write(f"[{name}] {line.decode(errors='replace')}")
        out.flush()


def run(spec: GraphSpec, graph: str, values: dict[str, str], until: str | None) -> int:
    procs: dict[str, subprocess.Popen[bytes]] = {}
    commands = plan(spec, graph, values)
    for command in commands:
        node = spec.nodes[str(command["name"])]
        argv = [str(find_executable(node)), *command["ros_args"]]
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
        procs[node.name] = proc
        threading.Thread(target=_pump, args=(node.name, proc.stdout, sys.stdout), daemon=True).start()
        print(f"[run_graph] started {node.name} (pid {proc.pid}): {' '.join(argv)}", flush=True)

    stopping = threading.Event()

    def request_stop(signum: int, _frame: object) -> None:
        stopping.set()

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    failed: list[str] = []
    while not stopping.is_set():
        finished = {name: p.returncode for name, p in procs.items() if p.poll() is not None}
        for name, code in finished.items():
            if code != 0 and name not in failed:
                failed.append(name)
                print(f"[run_graph] {name} exited with code {code}", flush=True)
        if failed or len(finished) == len(procs) or (until is not None and until in finished):
            break
        time.sleep(0.1)
    for proc in procs.values():
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    deadline = time.monotonic() + GRACE_S
    for name, proc in procs.items():
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            print(f"[run_graph] {name} ignored SIGINT for {GRACE_S:.0f} s; terminating", flush=True)
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait()
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("graph", help="graph name in the graph file (e.g. pipeline, sim)")
    parser.add_argument("arguments", nargs="*", help="launch arguments as name:=value")
    parser.add_argument("--graph-file", default=str(DEFAULT_GRAPH_FILE))
    parser.add_argument("--dry-run", action="store_true", help="print the command lines as JSON and exit")
    parser.add_argument("--until", help="stop the whole graph when this node exits")
    args = parser.parse_intermixed_args(argv)
    try:
        values: dict[str, str] = {}
        for item in args.arguments:
            name, sep, value = item.partition(":=")
            if not sep or not name:
                raise GraphSpecError(f"launch argument {item!r}: expected name:=value")
            values[name] = value
        spec = load_graph(args.graph_file)
        if args.dry_run:
            print(json.dumps(plan(spec, args.graph, values), indent=2))
            return 0
        return run(spec, args.graph, values, args.until)
    except GraphSpecError as exc:
        print(f"run_graph: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
