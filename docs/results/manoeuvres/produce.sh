#!/usr/bin/env bash
# How the files of docs/results/manoeuvres/ were made, from the repository root:
#   bash docs/results/manoeuvres/produce.sh STAGE...   (stages in the order below; `all` runs all)
# Every figure in docs/manoeuvres.md's results is read from these files (tables.py prints them).
set -euo pipefail
R=docs/results/manoeuvres
X="./run xrlflight"
AGENT=src/xrlflight/data/agents/autopilot-manoeuvres
RUN_FILES="config.toml metrics.csv run.json learning_curve.png agent.npz"

train() {  # the default agent: the autopilot's frozen policy with manoeuvre heads
  $X train --preset autopilot-manoeuvres --init-from autopilot --seed 0 --out runs/am --no-progress
}

calibrate() {  # its error bounds on the first 8 profiles of its training family
  $X calibrate runs/am --profiles 8 --json > "$R/calibration.json"
}

ship() {  # the run folder's files (not the checkpoint: it holds the replay buffer)
  for f in $RUN_FILES; do cp "runs/am/$f" "$AGENT/$f"; done
}

evaluate() {  # its flight figures on the suite beside the PID (its policy is the autopilot's)
  $X evaluate --agent manoeuvres --suite pitch-family --json > "$R/evaluate-suite.json"
}

verify() {  # the pitch-family suite at the horizons compared, expected mode, K = 16
  for h in 1 0.5; do
    $X verify --agent manoeuvres --suite pitch-family --mode expected --continuations 16 \
      --horizon "$h" --json > "$R/verify-suite-$h.json"
  done
}

ablation() {  # the levers: 3 seeds x {advantage, direct, an ensemble of 3, plan heads}
  for seed in 0 1 2; do
    for p in manoeuvres-advantage manoeuvres-direct manoeuvres-ensemble manoeuvres-plan; do
      out=runs/manoeuvre-ablation/$p-s$seed
      $X train --preset "$p" --init-from autopilot --seed "$seed" --out "$out" --no-progress
      $X calibrate "$out" --profiles 4 --continuations 8
    done
  done
  # every run's calibrated bounds, as calibrate stored them in its agent file
  ./run python - <<'PY' > "$R/ablation-calibration.json"
import json, sys
from pathlib import Path
from xrlflight.runs import checkpoint
out = {}
for d in sorted(Path("runs/manoeuvre-ablation").glob("manoeuvres-*-s*")):
    if not (d / "agent.npz").is_file():
        continue
    b = checkpoint.read_npz_meta(d / "agent.npz", checkpoint.AGENT_FORMAT).get(
        "manoeuvre_error_bounds")
    if b is None:
        continue
    lever, seed = d.name.rsplit("-s", 1)
    out.setdefault(lever, {})[f"seed{seed}"] = {
        k: {"total": v["total"], "per_type": v["per_type"],
            "abs_error_quantile_total": v["abs_error_quantile_total"]}
        for k, v in b["horizons"].items()}
    out[lever] |= {"profiles": len(b["profiles"]), "continuations": b["continuations"],
                   "alpha": b["alpha"]}
json.dump(out, sys.stdout, indent=2)
print()
PY
}

scenarios() {  # both thesis scenarios at the default horizon, expected mode, K = 16
  for s in 1 2; do
    $X verify --agent manoeuvres --reference "scenario-$s" --mode expected --continuations 16 \
      --horizon 1 --json > "$R/verify-scenario-$s-1.json"
  done
}

ensemble_plan() {  # the two bound-lowering levers together at the full budget (not shipped)
  out=runs/manoeuvres-ensemble-plan
  $X train --preset autopilot-manoeuvres-ensemble-plan --init-from autopilot --seed 0 \
    --out "$out" --no-progress
  $X calibrate "$out" --profiles 8 --json > "$R/ensemble-plan/calibration.json"
  for f in config.toml metrics.csv run.json; do cp "$out/$f" "$R/ensemble-plan/$f"; done
}

true_gaps() {  # what a perfect critic could state: the simulated gaps at holds of 1 and 2 s
  ./run python "$R/true_gaps.py"
}

activity() {  # the policy lever: the autopilot continued with an elevator-activity type, its
  # tracking beside the PID and what a perfect critic could state of it; then its manoeuvre heads
  A="$R/activity"
  $X train --preset autopilot-activity-finetune --init-from autopilot --seed 0 \
    --out runs/activity-ft --no-progress
  mkdir -p "$A/finetune"
  for f in $RUN_FILES; do cp "runs/activity-ft/$f" "$A/finetune/$f"; done
  $X evaluate --agent "$A/finetune" --suite pitch-family --controller both --json \
    > "$A/evaluate-suite.json"
  ./run python "$R/true_gaps.py" --agent "$A/finetune" --out "$A/true-gaps.json"
  $X evaluate --agent "$A/finetune" --suite shapes --controller both --json > "$A/evaluate-shapes.json"
  $X train --preset autopilot-activity-manoeuvres --init-from "$A/finetune" --seed 0 \
    --out runs/activity-manoeuvres --no-progress
  mkdir -p "$A/manoeuvres"
  for f in $RUN_FILES; do cp "runs/activity-manoeuvres/$f" "$A/manoeuvres/$f"; done
  $X calibrate "$A/manoeuvres" --profiles 8 --json > "$A/calibration.json"
  $X verify --agent "$A/manoeuvres" --suite pitch-family --mode expected --continuations 16 \
    --horizon 1 --json > "$A/verify-suite-1.json"
  for s in 1 2; do
    $X verify --agent "$A/manoeuvres" --reference "scenario-$s" --mode expected \
      --continuations 16 --horizon 1 --json > "$A/verify-scenario-$s-1.json"
  done
  ./run python benchmarks/verify_manoeuvres.py --agent "$A/manoeuvres" > "$A/benchmark.txt"
}

ship_activity() {  # the activity policy's calibrated manoeuvre heads, shipped as the default
  # (`--agent activity`), with their run files and their flights of both thesis scenarios
  S=src/xrlflight/data/agents/autopilot-activity
  mkdir -p "$S"
  for f in $RUN_FILES; do cp "$R/activity/manoeuvres/$f" "$S/$f"; done
  bash docs/results/shipped_evaluation.sh "$S" "$S/evaluation.json"
  $X robustness --agent activity --no-progress --overwrite --out "$R/activity/robustness.json" \
    > "$R/activity/robustness.txt"
}

benchmark() {  # a flight's verification at the default horizon on one core
  ./run python benchmarks/verify_manoeuvres.py --agent manoeuvres > "$R/benchmark.txt"
}

stages=("$@")
[ "${stages[0]:-all}" = all ] && stages=(train calibrate ship evaluate verify scenarios ablation ensemble_plan true_gaps activity ship_activity benchmark)
for s in "${stages[@]}"; do "$s"; done
