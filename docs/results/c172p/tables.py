"""Print docs/jsbsim.md's tables of the Cessna 172 autopilot from this folder's files (written
by produce.sh): `./run python docs/results/c172p/tables.py`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def load(name: str) -> dict:
    return json.loads((HERE / name).read_text())


def activity(rows: list[dict]) -> float:
    return float(np.mean([r["control_activity_deg_s"] for r in rows]))


def summary_row(label: str, s: dict, rows: list[dict]) -> str:
    m, w = s["mean"], s["worst"]
    return (f"| {label} | {m['theta_error_mean_deg']:.3f} ({w['theta_error_mean_deg']:.3f}) | "
            f"{m['theta_nmae']:.3f} | {activity(rows):.2f} | "
            f"{100 * m['load_factor_outside_share']:.2f} % | {w['altitude_min_m']:.1f} | "
            f"{s['outside_envelope_count']}/{s['profiles']} |")


def main() -> None:
    r = load("c172p-linear/run.json")
    print("| run | episodes | steps | wall time | steps/s |\n|---|---|---|---|---|")
    print(f"| c172p-linear | {r['episodes']} | {r['env_steps']:,} | {r['training_time_s']:.0f} s "
          f"({r['training_time_s'] / 60:.1f} min) | {r['steps_per_s']:.0f} |")
    print()
    print("| pitch-family suite | mean abs theta error, deg (worst flight) | nMAE | control "
          "activity, deg/s | n outside [0.7, 1.3] g | h min, m | outside envelope |\n"
          "|---|---|---|---|---|---|---|")
    for model, name in (("linearised", "evaluate-c172p-linear"),
                        ("nonlinear", "evaluate-c172p-linear-on-nonlinear")):
        d = load(f"{name}.json")
        print(summary_row(f"autopilot, {model} 172", d["summary"], d["profiles"]))
        print(summary_row(f"PID, {model} 172", d["pid"]["summary"], d["pid"]["profiles"]))
    print()
    t = load("verify-c172p-linear-suite-expected-k8.json")["truth"]
    print("| verification (suite, expected, K = 8, one-step) | contradicted | impossible signs | "
          "named sign agreement, worst type | decisions without the alarm |\n|---|---|---|---|---|")
    print(f"| autopilot, linearised 172 | {100 * t['contradicted_share']:.1f} % | "
          f"{100 * t['impossible_sign_share']:.1f} % | "
          f"{100 * t['named_rdx_sign_agreement_min']:.0f} % | "
          f"{100 * t['no_alarm_decisions'] / t['decisions']:.1f} % |")


if __name__ == "__main__":
    main()
