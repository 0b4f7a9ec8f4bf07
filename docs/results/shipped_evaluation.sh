#!/usr/bin/env bash
# The evaluation.json a shipped agent's folder holds: `xrlflight evaluate --reference S --json`
# for S = scenario-1, scenario-2, in one file. From the repository root (the produce.sh ship
# stages call it):   bash docs/results/shipped_evaluation.sh AGENT OUT.json
set -euo pipefail
agent=$1 out=$2
T=$(mktemp -d)
for s in 1 2; do
  ./run xrlflight evaluate --agent "$agent" --reference "scenario-$s" --json > "$T/s$s.json"
done
python3 -c 'import json, sys; print(json.dumps({"scenario-1": json.load(open(sys.argv[1])),
  "scenario-2": json.load(open(sys.argv[2]))}, indent=2))' "$T/s1.json" "$T/s2.json" > "$out"
rm -r "$T"
