#!/usr/bin/env bash
# How the files of docs/results/robustness-turbulence/ were made, from the repository root:
# the shipped turbulence cases (light, moderate and severe Dryden turbulence, MIL-F-8785C at
# 2000 m) under the default agent and the first autopilot, each beside the PID.
set -euo pipefail
R=docs/results/robustness-turbulence
for agent in activity autopilot; do
  ./run xrlflight robustness --agent "$agent" --cases turbulence --no-progress --overwrite \
    --out "$R/$agent.json" > "$R/$agent.txt"
done
