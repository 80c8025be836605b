"""Print the README's layout figures: lines per node module and the size of each package under src/.

    python scripts/layout_sizes.py

Lines are physical lines of the Python files (docstrings and comments included); a package's size is
the sum over its Python files (its tests live in test/ and are counted apart).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def lines(path: Path) -> int:
    return len(path.read_text().splitlines())


def main() -> int:
    packages = sorted(p for p in (ROOT / "src").iterdir() if (p / "package.xml").is_file())
    print("| node module | lines |\n|---|---|")
    for package in packages:
        for node in sorted((package / package.name).glob("*_node.py")):
            print(f"| `{node.relative_to(ROOT / 'src')}` | {lines(node)} |")
    print("\n| package | Python modules | lines | test lines |\n|---|---|---|---|")
    for package in packages:
        modules = sorted((package / package.name).rglob("*.py")) if (package / package.name).is_dir() else []
        tests = sorted((ROOT / "test" / package.name).rglob("*.py")) if (ROOT / "test" / package.name).is_dir() else []
        print(f"| `{package.name}` | {len(modules)} | {sum(map(lines, modules))} | {sum(map(lines, tests))} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
