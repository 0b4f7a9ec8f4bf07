#!/usr/bin/env bash
# How the files of docs/results/sacd/ were made, from the repository root:
#   bash docs/results/sacd/produce.sh STAGE...   (stages in the order below)
# Every figure of docs/sacd.md's shapes, lag and turbulence sections is read from these files
# (tables.py prints them). Runs go to runs/ (not kept: the checkpoints hold the replay
# buffer); the run files of the policy, of its manoeuvre heads, of the lag levers and of the
# continuations in turbulence are kept in policy/, heads/, fine/, fine-nstep/,
# fine-nstep-heads/, turbulence/, turbulence-moderate/, calm-continued/, turbulence-quarter/
# and t37-linear/ (the T-37 policy, with its export to the nonlinear aircraft).
set -euo pipefail
R=docs/results/sacd
X="./run xrlflight"
RUN_FILES="config.toml metrics.csv run.json learning_curve.png agent.npz"

relative_init() {  # a kept run's init_agent as a repository path (training stores it absolute)
  ./run python - "$1" "$PWD/" <<'PY'
import json, sys
from pathlib import Path
from xrlflight.runs import checkpoint
folder, root = Path(sys.argv[1]), sys.argv[2]
config = folder / "config.toml"
config.write_text(config.read_text().replace(root, ""))
arrays, meta = checkpoint.read_npz(folder / "agent.npz", checkpoint.AGENT_FORMAT)
meta = json.loads(json.dumps(meta).replace(root, ""))
checkpoint.save_arrays(folder / "agent.npz", arrays, meta)
PY
}

policy() {  # SAC-D on the shapes family with the lookahead observation, seed 0
  $X train --preset autopilot-sacd-shapes --seed 0 --out runs/sacd-shapes --no-progress
  mkdir -p "$R/policy"
  for f in $RUN_FILES; do cp "runs/sacd-shapes/$f" "$R/policy/$f"; done
}

evaluate() {  # both suites beside the PID (shipped gains)
  for s in shapes pitch-family; do
    $X evaluate --agent "$R/policy" --suite "$s" --controller both --json > "$R/evaluate-$s.json"
  done
}

robustness() {  # the standard cases and Dryden turbulence, beside the PID
  $X robustness --agent "$R/policy" --json > "$R/robustness.json"
  $X robustness --agent "$R/policy" --cases turbulence --json > "$R/robustness-turbulence.json"
}

activity() {  # the same with the elevator-activity type (0.002 per deg/s): run files, shapes
  $X train --preset autopilot-sacd-shapes-activity --seed 0 --out runs/sacd-shapes-activity \
    --no-progress
  mkdir -p "$R/activity"
  for f in config.toml metrics.csv run.json learning_curve.png; do
    cp "runs/sacd-shapes-activity/$f" "$R/activity/$f"
  done
  $X evaluate --agent runs/sacd-shapes-activity --suite shapes --controller both --json \
    > "$R/activity/evaluate-shapes.json"
}

lag() {  # the levers against lag, seed 0: a fine error reading, then 4-step targets on top.
  # The committed fine/ holds config.toml and metrics.csv of this very run interrupted at
  # episode 290 (so that the combined run had both cores); the stage trains it to the end.
  $X train --preset autopilot-sacd-shapes-fine --seed 0 --out runs/sacd-shapes-fine --no-progress
  mkdir -p "$R/fine"
  for f in config.toml metrics.csv; do cp "runs/sacd-shapes-fine/$f" "$R/fine/$f"; done
  $X train --preset autopilot-sacd-shapes-fine-nstep --seed 0 --out runs/sacd-shapes-fine-nstep \
    --no-progress
  mkdir -p "$R/fine-nstep"
  for f in $RUN_FILES; do cp "runs/sacd-shapes-fine-nstep/$f" "$R/fine-nstep/$f"; done
  for s in shapes pitch-family; do
    $X evaluate --agent "$R/fine-nstep" --suite "$s" --controller both --json \
      > "$R/fine-nstep/evaluate-$s.json"
  done
  $X robustness --agent "$R/fine-nstep" --json > "$R/fine-nstep/robustness.json"
  $X robustness --agent "$R/fine-nstep" --cases turbulence --json \
    > "$R/fine-nstep/robustness-turbulence.json"
}

lag_heads() {  # manoeuvre heads on the frozen combined policy, their bounds, their truth at 1 s
  local H="$R/fine-nstep-heads"
  $X train --preset autopilot-sacd-shapes-fine-nstep-manoeuvres --init-from "$R/fine-nstep" \
    --seed 0 --episodes "${HEAD_EPISODES:-600}" --out runs/sacd-shapes-fine-nstep-heads --no-progress
  mkdir -p "$H"
  for f in $RUN_FILES; do cp "runs/sacd-shapes-fine-nstep-heads/$f" "$H/$f"; done
  relative_init "$H"
  $X calibrate "$H" --profiles 8 --json > "$H/calibration.json"
  for s in 1 2; do
    $X verify --agent "$H" --reference "scenario-$s" --mode expected --continuations 16 \
      --horizon 1 --json > "$H/verify-scenario-$s-1.json"
  done
  $X verify --agent "$H" --suite pitch-family --mode expected --continuations 16 \
    --horizon 1 --json > "$H/verify-suite-1.json"
}

ship() {  # the combined policy with its calibrated manoeuvre heads, shipped by name
  # (`--agent sacd`; not the default: its explanations miss the truth targets), with the
  # heads' run files and the flights of both thesis scenarios
  local S=src/xrlflight/data/agents/autopilot-sacd
  mkdir -p "$S"
  for f in $RUN_FILES; do cp "$R/fine-nstep-heads/$f" "$S/$f"; done
  bash docs/results/shipped_evaluation.sh "$S" "$S/evaluation.json"
}

t37() {  # the combined policy's preset on the linearised T-37; flown on both T-37 models
  # (pitch-family), and on the nonlinear one over both suites beside the T-37's PID
  local T="$R/t37-linear" P=docs/results/jsbsim/pid-t37-linear.toml
  $X train --preset jsbsim-linear-sacd --seed 0 --out runs/sacd-t37-linear --no-progress
  mkdir -p "$T"
  for f in $RUN_FILES; do cp "runs/sacd-t37-linear/$f" "$T/$f"; done
  $X jsbsim --agent "$T" --export "$T/on-nonlinear.npz" --overwrite --json > "$T/jsbsim.json"
  for s in shapes pitch-family; do
    $X evaluate --agent "$T/on-nonlinear.npz" --suite "$s" --controller both --gains "$P" \
      --json > "$T/evaluate-$s.json"
  done
}

turbulence() {  # the combined policy continued 300 episodes: in turbulence from calm air to
  # the severe level, to the moderate level, and in calm air (the control: the same
  # continuation with no turbulence, the lag preset's settings); then to the severe level in a
  # quarter of the episodes, and in all of them with the temperature held
  local run
  for run in turbulence turbulence-moderate calm-continued turbulence-quarter \
      turbulence-held-temperature; do
    if [ "$run" = calm-continued ]; then
      set -- --preset autopilot-sacd-shapes-fine-nstep --episodes 300
    else
      set -- --preset "autopilot-sacd-${run}-finetune"
    fi
    $X train "$@" --init-from "$R/fine-nstep" --seed 0 --out "runs/sacd-$run" --no-progress
    mkdir -p "$R/$run"
    for f in $RUN_FILES; do cp "runs/sacd-$run/$f" "$R/$run/$f"; done
    relative_init "$R/$run"
    $X evaluate --agent "$R/$run" --suite shapes --controller both --json \
      > "$R/$run/evaluate-shapes.json"
    $X robustness --agent "$R/$run" --cases turbulence --only nominal,dryden-severe --json \
      > "$R/$run/robustness-turbulence.json"
  done
  $X evaluate --agent "$R/turbulence" --suite pitch-family --controller both --json \
    > "$R/turbulence/evaluate-pitch-family.json"
}

heads() {  # manoeuvre heads on the frozen policy, then their error bounds (8 profiles)
  $X train --preset autopilot-sacd-shapes-manoeuvres --init-from "$R/policy" --seed 0 \
    --episodes "${HEAD_EPISODES:-600}" --out runs/sacd-shapes-heads --no-progress
  $X calibrate runs/sacd-shapes-heads --profiles 8 --json > "$R/calibration.json"
  mkdir -p "$R/heads"
  for f in $RUN_FILES; do cp "runs/sacd-shapes-heads/$f" "$R/heads/$f"; done
}

verify() {  # the explanations at 1 s against simulation, expected mode, K = 16
  for s in 1 2; do
    $X verify --agent "$R/heads" --reference "scenario-$s" --mode expected --continuations 16 \
      --horizon 1 --json > "$R/verify-scenario-$s-1.json"
  done
  $X verify --agent "$R/heads" --suite pitch-family --mode expected --continuations 16 \
    --horizon 1 --json > "$R/verify-suite-1.json"
}

for stage in "$@"; do "$stage"; done
