"""Print docs/jsbsim.md's tables of the agents trained on the T-37 from this folder's files
(written by produce.sh): `./run python docs/results/jsbsim/tables.py`."""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def load(name: str) -> dict:
    return json.loads((HERE / name).read_text())


def run_line(run: str) -> str:
    r = load(f"{run}/run.json")
    return (f"| {run} | {r['episodes']} | {r['env_steps']:,} | {r['training_time_s']:.0f} s "
            f"({r['training_time_s'] / 60:.1f} min) | {r['steps_per_s']:.0f} |")


def flight_rows() -> list[str]:
    rows = []
    for label, name in (("Citation autopilot, moved (never saw a T-37)", "moved-autopilot-jsbsim"),
                        ("trained on the linearised T-37", "t37-linear-jsbsim"),
                        ("... then 300 episodes on the nonlinear T-37", "t37-nonlinear-jsbsim"),
                        ("nonlinear T-37 from random weights, 1250 episodes",
                         "t37-nonlinear-scratch-jsbsim")):
        rows += model_rows(label, load(f"{name}.json"))
    return rows


def model_rows(label: str, d: dict) -> list[str]:
    """One row per model an agent flew (`xrlflight jsbsim --json`'s summaries)."""
    return [f"| {label} | {model} | {s['theta_error_mean_deg_mean']:.3f} "
            f"({s['theta_error_mean_deg_worst']:.3f}) | {s['load_factor_min_g_worst']:.2f} .. "
            f"{s['load_factor_max_g_worst']:.2f} | {s['altitude_min_m_worst']:.1f} | "
            f"{s['outside_envelope_count']}/{s['profiles']} | {s['terminated_count']} |"
            for model, s in d.items()]


def evaluate_rows() -> list[str]:
    rows = []
    pid = None
    for label, name in (("Citation autopilot, moved", "evaluate-moved-autopilot"),
                        ("trained on the linearised T-37", "evaluate-t37-linear-on-nonlinear"),
                        ("... then on the nonlinear T-37", "evaluate-t37-nonlinear"),
                        ("nonlinear T-37 from random weights", "evaluate-t37-nonlinear-scratch")):
        d = load(f"{name}.json")
        rows.append(summary_row(label, d["summary"]))
        pid = d["pid"]["summary"]
    rows.append(summary_row("PID tuned on the linearised T-37", pid))
    return rows


def summary_row(label: str, s: dict) -> str:
    m, w = s["mean"], s["worst"]
    return (f"| {label} | {m['theta_error_mean_deg']:.3f} ({w['theta_error_mean_deg']:.3f}) | "
            f"{m['theta_nmae']:.3f} | {100 * m['load_factor_outside_share']:.2f} % | "
            f"{w['altitude_min_m']:.1f} | {s['outside_envelope_count']}/{s['profiles']} |")


def truth_row(label: str, name: str, mode: str | None = None) -> str:
    d = load(f"{name}.json")
    if mode is not None and d.get("mode") != mode:
        d = d["other_modes"][mode]
    t, per = d["truth"], d["truth"]["per_type"]
    named = " / ".join(f"{100 * per[q]['named_rdx_sign_agreement']:.0f}" for q in per)
    theta = per["theta tracking"]["calibration"]
    return (f"| {label} | {d.get('mode')} (K = {d.get('continuations')}) | "
            f"{100 * t['contradicted_share']:.1f} % | {100 * t['impossible_sign_share']:.1f} % | "
            f"{named} % | {100 * t['greedy_best_share_no_alarm']:.0f} % of "
            f"{t['no_alarm_decisions']} | {theta['slope']:.2f}, {theta['r2']:.2f} | "
            f"{wall(d)} |")


def wall(d: dict) -> str:
    return f"{d['wall_time_s']:.0f} s" if "wall_time_s" in d else "-"


def main() -> None:
    print("| run | episodes | steps | wall time | steps/s |\n|---|---|---|---|---|")
    for run in ("t37-linear", "t37-nonlinear", "t37-nonlinear-scratch"):
        print(run_line(run))
    print()
    print("| agent | flown on | mean abs theta error, deg (worst flight) | n range, g | "
          "h min, m | outside envelope | ended early |\n|---|---|---|---|---|---|---|")
    print("\n".join(flight_rows()))
    print()
    print("| on the nonlinear T-37 | mean abs theta error, deg (worst) | nMAE | n outside "
          "[0.7, 1.3] g | h min, m | outside envelope |\n|---|---|---|---|---|---|")
    print("\n".join(evaluate_rows()))
    print()
    print("| agent | mode | contradicted | impossible signs | named sign agreement theta / n / h"
          " | greedy best, no alarm | theta calibration slope, R^2 | wall time |\n"
          "|---|---|---|---|---|---|---|---|")
    print(truth_row("trained on the linearised T-37, suite, on the linearised T-37",
                    "verify-t37-linear-suite-expected-k8"))
    print(truth_row("trained on the linearised T-37, scenario 2, on the nonlinear T-37",
                    "verify-t37-linear-on-nonlinear-scenario-2-realised"))
    for mode in ("expected", "realised"):
        print(truth_row("then on the nonlinear T-37, scenario 2",
                        "verify-t37-nonlinear-scenario-2-k4", mode))
    for mode in ("expected", "realised"):
        print(truth_row("nonlinear T-37 from random weights, scenario 2",
                        "verify-t37-nonlinear-scratch-scenario-2-k4", mode))
    print(truth_row("Citation autopilot moved, scenario 2, nonlinear T-37",
                    "verify-moved-autopilot-scenario-2-expected-k4"))


if __name__ == "__main__":
    main()
