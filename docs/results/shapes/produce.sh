#!/usr/bin/env bash
# How the files of docs/results/shapes/ were made, from the repository root:
#   bash docs/results/shapes/produce.sh
# The flights are deterministic (greedy agent, PID); one core is enough (about 6 minutes).
set -euo pipefail
R=docs/results/shapes
CORE=${CORE:-0}  # the CPU core to pin to: taskset -c $CORE

# the shipped autopilot and the PID baseline (shipped gains) on the suite of shapes
taskset -c "$CORE" ./run xrlflight evaluate --agent autopilot --suite shapes --controller both \
  --json > "$R/autopilot-shapes.json"
# the per-class table of docs/shapes.md, read from that file
./run python "$R/tables.py" "$R/autopilot-shapes.json" > "$R/autopilot-shapes.md"
