#!/usr/bin/env bash
# The project's test command (the README's): setup, lint, type check, then the test suite.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
echo "== ruff"
ruff check src test bench scripts launch
echo "== mypy (every module under src/ but graph_launch; scripts/ and launch/ that import no ROS)"
python scripts/typecheck.py
echo "== pytest"
exec python -m pytest "$@"
