"""What a perfect critic could state: the simulated gaps of the default agent's comparisons.

For flights of the agent's training family past those it was calibrated on (profiles 8-15),
expected mode (K = 8), the true total gap V(s) - Q(s, a, h) of every comparison, split into the
comparison with holding the elevator steady (the 0 deg action) and with the other increment,
at holds of 1 and 2 s; and the share of decisions whose every comparison clears the
equal-reward alarm on the true values, and the share whose every comparison's true gap exceeds
each threshold (what a critic whose sign is trusted only above that size could state). Writes
true-gaps.json beside this script (or --out).

Run: ./run python docs/results/manoeuvres/true_gaps.py [--agent NAME|PATH] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from xrlflight.common.files import write_text_atomic
from xrlflight.explain.alarm import alarm_from_delta
from xrlflight.flights.calibration import training_profiles
from xrlflight.flights.flight import fly
from xrlflight.flights.verify import simulated_values
from xrlflight.runs.agent_file import load_agent

HERE = Path(__file__).parent
HOLDS_S = (1.0, 2.0)
THRESHOLDS = (0.1, 0.3, 0.6, 1.0, 2.0)
STEADY = 1  # the 0 deg action: the elevator held where it is


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agent", default="manoeuvres", help="a shipped agent's name or a path")
    ap.add_argument("--out", default=str(HERE / "true-gaps.json"), help="the JSON to write")
    args = ap.parse_args()
    agent = load_agent(args.agent)
    dt_s = agent.spec.dt_s
    flights = [fly(agent, p) for p in training_profiles(agent, 16)[8:16]]
    out = {"agent": args.agent, "profiles": [f.reference for f in flights],
           "continuations": 8, "mode": "expected", "holds": {}}
    for hold_s in HOLDS_S:
        steady, other, stated, greedy_steady, smallest = [], [], [], [], []
        for flight in flights:
            v = simulated_values(agent, flight, continuations=8,
                                 hold_steps=round(hold_s / dt_s))
            g, n = v.greedy, v.greedy.size
            delta = v.realised[np.arange(n), g][:, None, :] - v.realised  # [n, A, C]
            others = [[a for a in range(v.realised.shape[1]) if a != g[t]] for t in range(n)]
            for t in range(n):
                for a in others[t]:
                    (steady if a == STEADY else other).append(abs(delta[t, a].sum()))
            alarm = np.array([[bool(alarm_from_delta(delta[t, a])) for a in others[t]]
                              for t in range(n)])
            stated.append(~alarm.any(1))
            smallest.append([min(abs(delta[t, a].sum()) for a in others[t]) for t in range(n)])
            greedy_steady.append(g == STEADY)
        steady, other = np.array(steady), np.array(other)
        smallest = np.concatenate(smallest)
        out["holds"][f"{hold_s:g}"] = {
            "steady_abs_gap_quantiles": {f"{q:g}": float(np.quantile(steady, q))
                                         for q in (0.25, 0.5, 0.75, 0.9)},
            "steady_share_above": {f"{x:g}": float(np.mean(steady > x)) for x in THRESHOLDS},
            "other_abs_gap_median": float(np.median(other)),
            "steady_comparisons": int(steady.size),
            "other_comparisons": int(other.size),
            "perfect_critic_stated_decision_share": float(np.concatenate(stated).mean()),
            "greedy_steady_share": float(np.concatenate(greedy_steady).mean()),
            "decisions_every_gap_above": {f"{x:g}": float(np.mean(smallest > x))
                                          for x in THRESHOLDS},
        }
    write_text_atomic(Path(args.out), json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
