"""The tables of docs/sacd.md's shapes section, read from the files produce.sh writes here:

    ./run python docs/results/sacd/tables.py

the flight figures per class beside the PID on both suites, the robustness cases (control
lost, agent and PID), and the explanation truth targets at 1 s (expected mode, K = 16) with
the calibrated bounds, each where its file has been written.
"""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

HERE = Path(__file__).parent
RESULTS = HERE.parent


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.parent.name + "_tables", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SHAPES = _module(RESULTS / "shapes" / "tables.py")  # the per-class table
MANOEUVRES = _module(RESULTS / "manoeuvres" / "tables.py")  # the truth-target cells
JSBSIM = _module(RESULTS / "jsbsim" / "tables.py")  # the per-model rows


def flights() -> None:
    later = [HERE / run / f"evaluate-{s}.json"
             for run in ("fine-nstep", "turbulence", "turbulence-moderate", "calm-continued",
                         "turbulence-quarter", "turbulence-held-temperature", "t37-linear")
             for s in ("shapes", "pitch-family")]
    for path in (HERE / "evaluate-shapes.json", HERE / "evaluate-pitch-family.json",
                 HERE / "activity" / "evaluate-shapes.json", *later):
        if path.is_file():
            SHAPES.main(str(path))
            print()


def _moving_average(path: Path) -> dict[int, float]:
    with open(path) as f:
        return {int(r["episode"]): float(r["return_total_ma"]) for r in csv.DictReader(f)}


def lag_curves() -> None:
    """The training return (total, moving average over 100 episodes) of the shapes policy and
    of the lag levers ("-": past where the run stopped)."""
    runs = {"lookahead (policy/)": HERE / "policy", "+ fine error (fine/)": HERE / "fine",
            "+ fine error + 4-step targets (fine-nstep/)": HERE / "fine-nstep"}
    curves = {name: _moving_average(d / "metrics.csv") for name, d in runs.items()
              if (d / "metrics.csv").is_file()}
    if len(curves) < 2:
        return
    last = max(max(c) for c in curves.values())
    marks = [e for e in (100, 150, 200, 250, 290, 500, 750, 1000) if e <= last]
    print("training return, total (moving average over 100 episodes), by episode\n")
    print("| run | " + " | ".join(str(e) for e in marks) + " |")
    print("|---|" + "---|" * len(marks))
    for name, c in curves.items():
        print(f"| {name} | " + " | ".join(f"{c[e]:.2f}" if e in c else "-" for e in marks)
              + " |")
    print()


def robustness() -> None:
    for name in ("robustness", "robustness-turbulence", "fine-nstep/robustness",
                 "fine-nstep/robustness-turbulence", "turbulence/robustness-turbulence",
                 "turbulence-moderate/robustness-turbulence",
                 "calm-continued/robustness-turbulence",
                 "turbulence-quarter/robustness-turbulence",
                 "turbulence-held-temperature/robustness-turbulence"):
        path = HERE / f"{name}.json"
        if not path.is_file():
            continue
        data = json.loads(path.read_text())
        print(f"{name} ({data['suite']}, {len(data['profiles'])} profiles), agent / PID: "
              "profiles where control was lost, mean abs theta error, lowest altitude\n")
        print("| case | lost | mean abs theta error, deg | lowest altitude, m |\n|---|---|---|---|")
        for case in data["cases"]:
            a = case["controllers"]["agent"]["summary"]
            p = case["controllers"].get("PID", {}).get("summary")
            pair = lambda f, x, y: f"{f(x)} / {'-' if y is None else f(y)}"  # noqa: E731
            print(f"| {case['name']} | "
                  + pair(str, a["control_lost_count"], p and p["control_lost_count"]) + " | "
                  + pair("{:.3f}".format, a["mean"]["theta_error_mean_deg"],
                         p and p["mean"]["theta_error_mean_deg"]) + " | "
                  + pair("{:.0f}".format, a["worst"]["altitude_min_m"],
                         p and p["worst"]["altitude_min_m"]) + " |")
        print()


def turbulence() -> None:
    """One row per continuation of the combined policy (and the policy itself): calm tracking
    on both suites and control in severe turbulence, agent / PID."""
    runs = {"none (fine-nstep/)": "fine-nstep",
            "300 episodes in calm air (calm-continued/)": "calm-continued",
            "300 in turbulence to moderate (turbulence-moderate/)": "turbulence-moderate",
            "300 in turbulence to severe (turbulence/)": "turbulence",
            "300, a quarter of them in turbulence to severe (turbulence-quarter/)":
                "turbulence-quarter",
            "300 in turbulence to severe, the temperature held (turbulence-held-temperature/)":
                "turbulence-held-temperature"}
    figures = {"mean": lambda s: f"{s['mean']['theta_error_mean_deg']:.3f}",
               "lost": lambda s: str(s["control_lost_count"]),
               "lowest": lambda s: f"{s['worst']['altitude_min_m']:.0f}"}
    print("the combined policy continued, agent / PID: calm tracking, severe turbulence\n")
    print("| continued | shapes theta error, deg | pitch-family theta error, deg | severe: lost | "
          "severe: theta error, deg | severe: lowest altitude, m |\n|---|---|---|---|---|---|")
    for name, run in runs.items():
        shapes_file = HERE / run / "evaluate-shapes.json"
        robust_file = HERE / run / "robustness-turbulence.json"
        if not (shapes_file.is_file() and robust_file.is_file()):
            continue
        shapes = json.loads(shapes_file.read_text())
        cases = {c["name"]: c["controllers"] for c in json.loads(robust_file.read_text())["cases"]}
        cells = [(figures["mean"], shapes["summary"], shapes["pid"]["summary"])]
        for case, figure in (("nominal", "mean"), ("dryden-severe", "lost"),
                             ("dryden-severe", "mean"), ("dryden-severe", "lowest")):
            c = cases[case]
            cells.append((figures[figure], c["agent"]["summary"], c["PID"]["summary"]))
        print(f"| {name} | " + " | ".join(f"{f(x)} / {f(y)}" for f, x, y in cells) + " |")
    print()


def t37() -> None:
    """The T-37 policy on its own (linearised) model and on the nonlinear aircraft."""
    path = HERE / "t37-linear" / "jsbsim.json"
    if not path.is_file():
        return
    print("the T-37 policy on pitch-family, each model (xrlflight jsbsim)\n")
    print("| agent | flown on | mean abs theta error, deg (worst flight) | n range, g | h min, m "
          "| outside envelope | ended early |\n|---|---|---|---|---|---|---|")
    print("\n".join(JSBSIM.model_rows("SAC-D, linearised T-37", json.loads(path.read_text()))))
    print()


def truth(folder: Path) -> None:
    """The truth targets of the heads whose verify files lie in `folder`."""
    rows = [(f, folder / f"verify-{f}-1.json") for f in ("suite", "scenario-1", "scenario-2")]
    rows = [(f, p) for f, p in rows if p.is_file()]
    if not rows:
        return
    print(f"explanations at 1 s ({folder.relative_to(HERE.parent)})\n")
    cal = folder / "calibration.json"
    if cal.is_file():
        h = json.loads(cal.read_text())["horizons"]["1"]
        print(f"calibrated bounds at 1 s: total {MANOEUVRES.num(h['total'])}, per type "
              + ", ".join(MANOEUVRES.num(b) for b in h["per_type"]) + "\n")
    print("| flights | decisions stated | contradicted (stated) | greedy best (stated) | "
          "named sign agrees (stated, worst type) | impossible sign |")
    print("|---|---|---|---|---|---|")
    for flights_name, path in rows:
        t = json.loads(path.read_text())["truth"]
        print(f"| {flights_name} | {MANOEUVRES.target_cells(t)}")
    print()
    t = json.loads(rows[0][1].read_text())["truth"]
    print("| type | named (stated) | sign agrees |\n|---|---|---|")
    for name, m in t["per_type"].items():
        print(f"| {name} | {m['named_stated_comparisons']} | "
              f"{MANOEUVRES.pct(m['named_rdx_sign_agreement_stated'])} |")
    print()


if __name__ == "__main__":
    lag_curves()
    flights()
    robustness()
    turbulence()
    t37()
    truth(HERE)
    truth(HERE / "fine-nstep-heads")
