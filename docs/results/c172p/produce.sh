#!/usr/bin/env bash
# How the files of docs/results/c172p/ were made, from the repository root:
#   bash docs/results/c172p/produce.sh STAGE...   (`all` runs every stage in order)
set -euo pipefail
R=docs/results/c172p
X="./run xrlflight"

pid() {  # the PID baseline tuned on 64 training-family profiles of the linearised Cessna 172
  $X tune-pid --preset c172p-linear-autopilot --out "$R/pid-c172p-linear.toml" --overwrite \
    --no-progress > "$R/pid-c172p-linear.txt"
}

train() {  # the autopilot's task and agent on the linearised Cessna 172 (resumable)
  $X train --preset c172p-linear-autopilot --seed 0 --out runs/c172p-linear --no-progress
}

stages=("$@")
[ "${stages[0]:-all}" = all ] && stages=(pid train)
for s in "${stages[@]}"; do "$s"; done
