#!/usr/bin/env bash
# How the files of docs/results/jsbsim/ were made, from the repository root:
#   bash docs/results/jsbsim/produce.sh STAGE...   (stages in the order below; `all` runs all)
# Every figure in docs/jsbsim.md's "Trained on the T-37" section is read from these files.
set -euo pipefail
R=docs/results/jsbsim
X="./run xrlflight"
RUN_FILES="config.toml metrics.csv run.json learning_curve.png agent.npz"

train_linear() {  # the autopilot's task and agent on the linearised T-37 (compiled path)
  $X train --preset jsbsim-linear-autopilot --seed 0 --out runs/t37-linear --no-progress
}

train_nonlinear() {  # that agent continued on the nonlinear T-37 (JSBSim in the loop)
  $X train --preset jsbsim-finetune --init-from runs/t37-linear --seed 0 \
    --out runs/t37-nonlinear --no-progress
}

train_scratch() {  # for comparison: the nonlinear preset from random weights, 1250 episodes
  $X train --preset jsbsim-autopilot --seed 0 --episodes 1250 --out runs/t37-nonlinear-scratch \
    --no-progress
}

collect() {  # the run folders' files (not the checkpoints: they hold the replay buffer)
  for run in t37-linear t37-nonlinear t37-nonlinear-scratch; do
    mkdir -p "$R/$run"
    for f in $RUN_FILES; do cp "runs/$run/$f" "$R/$run/$f"; done
  done
}

pid() {  # the PID baseline tuned on the linearised T-37's training family
  $X tune-pid --preset jsbsim-linear-autopilot --out "$R/pid-t37-linear.toml" --overwrite \
    --no-progress > "$R/pid-t37-linear.txt"
}

moved() {  # the Citation's shipped autopilot, moved to the nonlinear T-37
  $X jsbsim --agent autopilot --export "$R/moved-autopilot.npz" --json > "$R/moved-autopilot-jsbsim.json"
}

evaluate() {  # each agent on each model, over the pitch-family suite, beside the T-37 PID
  $X jsbsim --agent "$R/t37-linear" --json > "$R/t37-linear-jsbsim.json"
  $X jsbsim --agent "$R/t37-nonlinear" --json > "$R/t37-nonlinear-jsbsim.json"
  $X jsbsim --agent "$R/t37-nonlinear-scratch" --json > "$R/t37-nonlinear-scratch-jsbsim.json"
  $X jsbsim --agent "$R/t37-linear" --export "$R/t37-linear-on-nonlinear.npz" > /dev/null
  for a in t37-linear-on-nonlinear.npz t37-nonlinear t37-nonlinear-scratch moved-autopilot.npz; do
    $X evaluate --agent "$R/$a" --suite pitch-family --controller both \
      --gains "$R/pid-t37-linear.toml" --json > "$R/evaluate-${a%.npz}.json"
  done
}

verify() {  # explanations against simulation: the linear agent over the suite (expected), the
  # nonlinear agent on scenario 2 (both modes; re-simulation, minutes)
  $X verify --agent "$R/t37-linear" --suite pitch-family --mode expected --continuations 8 \
    --json > "$R/verify-t37-linear-suite-expected-k8.json"
  $X verify --agent "$R/t37-nonlinear" --reference scenario-2 --mode both --continuations 4 \
    --json > "$R/verify-t37-nonlinear-scenario-2-k4.json"
  $X verify --agent "$R/t37-linear-on-nonlinear.npz" --reference scenario-2 --mode realised \
    --json > "$R/verify-t37-linear-on-nonlinear-scenario-2-realised.json"
  $X verify --agent "$R/t37-nonlinear-scratch" --reference scenario-2 --mode both \
    --continuations 4 --json > "$R/verify-t37-nonlinear-scratch-scenario-2-k4.json"
  $X verify --agent "$R/moved-autopilot.npz" --reference scenario-2 --mode expected \
    --continuations 4 --json > "$R/verify-moved-autopilot-scenario-2-expected-k4.json"
}

stages=("$@")
[ "${stages[*]:-}" = all ] && stages=(train_linear train_nonlinear train_scratch collect pid moved evaluate verify)
for s in "${stages[@]}"; do "$s"; done
