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

collect() {  # the run folder's files (not the checkpoint: it holds the replay buffer)
  mkdir -p "$R/c172p-linear"
  for f in config.toml metrics.csv run.json learning_curve.png agent.npz; do
    cp "runs/c172p-linear/$f" "$R/c172p-linear/$f"
  done
}

evaluate() {  # over the pitch-family suite beside the 172's PID; on both of its models
  $X evaluate --agent "$R/c172p-linear" --suite pitch-family --controller both \
    --gains "$R/pid-c172p-linear.toml" --json > "$R/evaluate-c172p-linear.json"
  $X jsbsim --agent "$R/c172p-linear" --json > "$R/c172p-linear-jsbsim.json"
  # the agent moved to the nonlinear 172 (not kept: rewritten here), beside the same PID there
  $X jsbsim --agent "$R/c172p-linear" --export "$R/c172p-linear-on-nonlinear.npz" --overwrite \
    > /dev/null
  $X evaluate --agent "$R/c172p-linear-on-nonlinear.npz" --suite pitch-family --controller both \
    --gains "$R/pid-c172p-linear.toml" --json > "$R/evaluate-c172p-linear-on-nonlinear.json"
}

verify() {  # its explanations against simulation over the suite (expected, K = 8)
  $X verify --agent "$R/c172p-linear" --suite pitch-family --mode expected --continuations 8 \
    --json > "$R/verify-c172p-linear-suite-expected-k8.json"
}

ship() {  # the agent shipped by name (`--agent c172p-linear`) with its run files
  A=src/xrlflight/data/agents/c172p-linear-drdqn
  mkdir -p "$A"
  for f in config.toml metrics.csv run.json learning_curve.png agent.npz; do
    cp "$R/c172p-linear/$f" "$A/$f"
  done
  bash docs/results/shipped_evaluation.sh "$R/c172p-linear" "$A/evaluation.json"
}

stages=("$@")
[ "${stages[0]:-all}" = all ] && stages=(pid train collect evaluate verify ship)
for s in "${stages[@]}"; do "$s"; done
