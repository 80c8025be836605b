#!/usr/bin/env bash
# The one-command demo: speech in, a gesturing character out.
#   bash scripts/demo.sh [--wav FILE | --mic | --bag BAG] [-o output/demo] [--phrases 1-4] [--seconds S]
# Sets the project up (scripts/setup.sh, idempotent), builds the default model and motion library on the first
# run (cached in .cache/), then runs the node graph in real time and writes demo.mp4, bag/ (MCAP) and plot.png
# to the output folder (default output/demo). See docs/demo.md.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
exec python -m gesture_bringup.demo "$@"
