#!/usr/bin/env bash
# The project's test command (the README's): setup, lint, type check, then the test suite.
#   bash scripts/test.sh [--stress] [PYTEST ARGS...]
# --stress runs two CPU-hog processes beside the whole command (a busy machine: the suite must stay green).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
if [[ "${1:-}" == "--stress" ]]; then
    shift
    hogs=()
    for _ in 1 2; do python3 -c 'while True: pass' & hogs+=("$!"); done
    trap 'kill "${hogs[@]}" 2>/dev/null || true' EXIT
    echo "== stress: CPU hogs ${hogs[*]} beside the suite"
fi
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
echo "== ruff"
ruff check src test bench scripts launch
echo "== mypy (every module under src/ but graph_launch; scripts/ and launch/ that import no ROS)"
python scripts/typecheck.py
echo "== pytest"
start=$(date +%s)
status=0
python -m pytest "$@" || status=$?
echo "== pytest took $(( $(date +%s) - start )) s (load average now: $(cut -d' ' -f1-3 /proc/loadavg))"
exit "$status"
