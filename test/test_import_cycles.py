"""No import cycles inside src/: each module's imports of the project's own modules form a DAG.

Function-local imports count too (hiding an import inside a function hides the cycle, it does not
remove it). An import of ``package.module`` is also an edge to ``package`` (its ``__init__`` runs
first), unless ``package`` contains the importing module (then it is already being imported).
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"


def project_modules() -> dict[str, Path]:
    """Dotted name -> file, for every Python module of every package under src/."""
    modules: dict[str, Path] = {}
    for package_dir in sorted(p for p in SRC.iterdir() if (p / "package.xml").is_file()):
        top = package_dir / package_dir.name
        if not (top / "__init__.py").is_file():
            continue  # an interface package: no Python of its own
        for path in sorted(top.rglob("*.py")):
            parts = list(path.relative_to(package_dir).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def imported(path: Path, name: str, modules: dict[str, Path]) -> set[str]:
    """The project modules ``path`` (module ``name``) imports."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name in modules)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                if f"{base}.{alias.name}" in modules:
                    found.add(f"{base}.{alias.name}")
                elif base in modules:
                    found.add(base)
    own_packages = {name.rsplit(".", k)[0] for k in range(name.count(".") + 1)}
    for target in list(found):
        parts = target.split(".")
        found.update(p for p in (".".join(parts[:k]) for k in range(1, len(parts))) if p in modules)
    return found - own_packages


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle as a path that starts and ends on the same module, or None for a DAG."""
    state: dict[str, int] = {}  # 1 on the current path, 2 finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for target in sorted(graph[node]):
            if state.get(target) == 1:
                return [*path[path.index(target):], target]
            if target not in state:
                cycle = visit(target)
                if cycle:
                    return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state:
            cycle = visit(start)
            if cycle:
                return cycle
    return None


def test_the_cycle_finder_finds_a_cycle_and_passes_a_dag() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_importing_a_submodule_runs_its_package_first() -> None:
    modules = project_modules()
    edges = imported(modules["gesture_model.model_io"], "gesture_model.model_io", modules)
    assert "gesture_model.models.base" in edges and "gesture_model.models" in edges
    assert "gesture_model" not in edges  # its own package: already being imported


def test_no_import_cycle_inside_src() -> None:
    modules = project_modules()
    assert "gesture_model.models.base" in modules and "motion_planner.planner_node" in modules
    graph = {name: imported(path, name, modules) for name, path in modules.items()}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])
