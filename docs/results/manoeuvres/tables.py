"""Print the tables of docs/manoeuvres.md from the files beside this script.

Run: ./run python docs/results/manoeuvres/tables.py
"""

from __future__ import annotations

import json
import re
from pathlib import Path

HERE = Path(__file__).parent
HORIZONS = ("step", "0.25", "0.5", "1")


def pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def num(x) -> str:
    return "never" if x is None else f"{x:.3g}"


def calibration() -> None:
    c = json.loads((HERE / "calibration.json").read_text())
    names = c["q_names"]
    print(f"Calibrated sign bounds (alpha {c['alpha']:g}, {len(c['profiles'])} training-family "
          f"flights, K = {c['continuations']}); in brackets the {c['quantile']:g} quantile of "
          "the absolute errors:\n")
    print("| horizon | " + " | ".join(names) + " | total |")
    print("|---" * (len(names) + 2) + "|")
    for key in HORIZONS:
        b = c["horizons"][key]
        cells = [f"{num(t)} ({e:.3g})" for t, e in
                 zip(b["per_type"], b["abs_error_quantile_per_type"], strict=True)]
        cells.append(f"{num(b['total'])} ({b['abs_error_quantile_total']:.3g})")
        print(f"| {key} | " + " | ".join(cells) + " |")
    print()


def target_cells(t: dict) -> str:
    """The truth targets of a verification's `truth`, as table cells: decisions stated,
    contradicted (stated), greedy best (stated), named sign agreement (worst), impossible."""
    return (f"{pct(t['stated_decision_share'])} | {pct(t['contradicted_share_stated'])} | "
            f"{pct(t['greedy_best_share_stated'])} | "
            f"{pct(t['named_rdx_sign_agreement_stated_min'])} | "
            f"{pct(t['impossible_sign_share'])} |")


def suite() -> None:
    print("The manoeuvres agent on the pitch-family suite (22 profiles), expected mode, "
          "K = 16:\n")
    print("| horizon | decisions stated | comparisons stated | contradicted (stated) | "
          "greedy best (stated) | named sign agrees (stated, worst type) | "
          "contradicted (all) | impossible sign |")
    print("|---|---|---|---|---|---|---|---|")
    for key in HORIZONS:
        path = HERE / f"verify-suite-{key}.json"
        if not path.is_file():
            continue
        t = json.loads(path.read_text())["truth"]
        print(f"| {key} | {pct(t['stated_decision_share'])} | "
              f"{t['stated_comparisons']} of {t['comparisons']} | "
              f"{pct(t['contradicted_share_stated'])} | {pct(t['greedy_best_share_stated'])} | "
              f"{pct(t['named_rdx_sign_agreement_stated_min'])} | "
              f"{pct(t['contradicted_share'])} | {pct(t['impossible_sign_share'])} |")
    print()
    path = HERE / "verify-suite-1.json"
    if path.is_file():
        t = json.loads(path.read_text())["truth"]
        print("Per type at 1 s, among stated comparisons naming the type:\n")
        print("| type | named (stated) | sign agrees |")
        print("|---|---|---|")
        for name, m in t["per_type"].items():
            print(f"| {name} | {m['named_stated_comparisons']} | "
                  f"{pct(m['named_rdx_sign_agreement_stated'])} |")
        print()
        rows = json.loads(path.read_text())["profiles"]
        print("Per profile at 1 s:\n")
        print("| profile | stated | contradicted (stated) | greedy best (stated) |")
        print("|---|---|---|---|")
        for r in rows:
            print(f"| {r['name']} | {pct(r['stated_decision_share'])} | "
                  f"{pct(r['contradicted_share_stated'])} | {pct(r['greedy_best_share_stated'])} |")
        print()


def ablation() -> None:
    data = json.loads((HERE / "ablation-calibration.json").read_text())
    print("The levers at 300 episodes: each run's calibrated sign bound on the total gap (alpha "
          "0.02, 4 training-family flights, K = 8) at 1 s and 0.5 s, and the 0.9 quantile of the "
          "absolute error of the total at 1 s; lower is a more trustworthy gap:\n")
    print("| lever | seeds | bound at 1 s, mean (per seed) | bound at 0.5 s, mean | "
          "error quantile at 1 s, mean |")
    print("|---|---|---|---|---|")
    for lever, runs in data.items():
        seeds = sorted(k for k in runs if k.startswith("seed"))

        def mean(key, field, seeds=seeds, runs=runs):
            vals = [runs[s][key][field] for s in seeds]
            return None if any(v is None for v in vals) else sum(vals) / len(vals)
        per = ", ".join(num(runs[s]["1"]["total"]) for s in seeds)
        print(f"| {lever} | {len(seeds)} | {num(mean('1', 'total'))} ({per}) | "
              f"{num(mean('0.5', 'total'))} | {num(mean('1', 'abs_error_quantile_total'))} |")
    print()


def scenarios() -> None:
    print("The thesis scenarios at 1 s, expected mode, K = 16:\n")
    print("| scenario | decisions stated | contradicted (stated) | greedy best (stated) | "
          "named sign agrees (stated, worst type) | impossible sign |")
    print("|---|---|---|---|---|---|")
    for s in (1, 2):
        t = json.loads((HERE / f"verify-scenario-{s}-1.json").read_text())["truth"]
        print(f"| scenario-{s} | {target_cells(t)}")
    print()


def ensemble_plan() -> None:
    both = json.loads((HERE / "ensemble-plan" / "calibration.json").read_text())["horizons"]
    shipped = json.loads((HERE / "calibration.json").read_text())["horizons"]
    print("Calibrated bound on the total (alpha 0.02, 8 flights, K = 8), the shipped default "
          "against the ensemble of 3 with plan heads at the same budget:\n")
    print("| horizon | shipped (advantage) | ensemble + plan heads |")
    print("|---|---|---|")
    for key in HORIZONS[1:]:
        print(f"| {key} | {num(shipped[key]['total'])} | {num(both[key]['total'])} |")
    print()


def true_gaps() -> None:
    g = json.loads((HERE / "true-gaps.json").read_text())
    print(f"What a perfect critic could state ({len(g['profiles'])} training-family flights "
          f"past the calibration's, expected, K = {g['continuations']}): the true total gap "
          "of the comparison with holding the elevator steady:\n")
    cuts = list(next(iter(g["holds"].values()))["steady_share_above"])
    print("| hold | median (p25-p75) | " + " | ".join(f"share above {c}" for c in cuts)
          + " | other increment, median | greedy holds steady | perfect critic states |")
    print("|---" * (len(cuts) + 5) + "|")
    for hold, h in g["holds"].items():
        q = h["steady_abs_gap_quantiles"]
        shares = " | ".join(pct(h["steady_share_above"][c]) for c in cuts)
        print(f"| {hold} s | {q['0.5']:.3g} ({q['0.25']:.2g}-{q['0.75']:.2g}) | {shares} | "
              f"{h['other_abs_gap_median']:.3g} | {pct(h['greedy_steady_share'])} | "
              f"{pct(h['perfect_critic_stated_decision_share'])} |")
    print()


def activity() -> None:
    """The policy lever (activity/): tracking beside the PID, and what a perfect critic could
    state of the policy that prices its elevator's work, beside the default agent's policy."""
    d = json.loads((HERE / "activity" / "evaluate-suite.json").read_text())
    base = json.loads((HERE / "evaluate-suite.json").read_text())
    print("| policy | mean abs theta error, deg (worst) | nMAE | control activity, deg/s | "
          "n outside [0.7, 1.3] g | outside envelope |\n|---|---|---|---|---|---|")
    for label, s, rows in (
            ("autopilot (the manoeuvres agent's policy)", base["summary"], base["profiles"]),
            ("autopilot + activity type", d["summary"], d["profiles"]),
            ("PID", d["pid"]["summary"], d["pid"]["profiles"])):
        act = sum(r["control_activity_deg_s"] for r in rows) / len(rows)
        print(f"| {label} | {s['mean']['theta_error_mean_deg']:.3f} "
              f"({s['worst']['theta_error_mean_deg']:.3f}) | {s['mean']['theta_nmae']:.3f} | "
              f"{act:.3f} | {pct(s['mean']['load_factor_outside_share'])} | "
              f"{s['outside_envelope_count']}/{s['profiles']} |")
    print()
    g = json.loads((HERE / "activity" / "true-gaps.json").read_text())
    g0 = json.loads((HERE / "true-gaps.json").read_text())
    print("| policy | hold | greedy holds steady | steady gap median | decisions whose every "
          "true gap exceeds 0.3 / 0.6 / 1 | perfect critic states |\n|---|---|---|---|---|---|")
    for label, gg in (("autopilot", g0), ("autopilot + activity type", g)):
        for hold, h in gg["holds"].items():
            every = h.get("decisions_every_gap_above")
            every = " / ".join(pct(every[c]) for c in ("0.3", "0.6", "1")) if every else "-"
            print(f"| {label} | {hold} s | {pct(h['greedy_steady_share'])} | "
                  f"{h['steady_abs_gap_quantiles']['0.5']:.3g} | {every} | "
                  f"{pct(h['perfect_critic_stated_decision_share'])} |")
    print()


def activity_truth() -> None:
    """The truth targets at 1 s (expected, K = 16) of the activity policy's manoeuvre heads
    (the default agent) beside the manoeuvres agent's, where their verifications were
    written, and per type the named comparisons of the default's."""
    a = HERE / "activity"
    if not (a / "verify-suite-1.json").is_file():
        return
    cal = json.loads((a / "calibration.json").read_text())["horizons"]["1"]["total"]
    print(f"The default agent, activity (calibrated total bound at 1 s: {cal:.2f}), beside the "
          "manoeuvres agent, 1 s, expected mode, K = 16:\n")
    print("| agent | flights | decisions stated | contradicted (stated) | greedy best (stated) | "
          "named sign agrees (stated, worst type) | impossible sign |")
    print("|---|---|---|---|---|---|---|")
    for label, folder in (("manoeuvres", HERE), ("activity (the default)", a)):
        for flights, name in (("suite", "verify-suite-1"), ("scenario-1", "verify-scenario-1-1"),
                              ("scenario-2", "verify-scenario-2-1")):
            path = folder / f"{name}.json"
            if not path.is_file():
                continue
            t = json.loads(path.read_text())["truth"]
            print(f"| {label} | {flights} | {target_cells(t)}")
    print()
    t = json.loads((a / "verify-suite-1.json").read_text())["truth"]
    print("The default agent at 1 s over the suite, per type among stated comparisons naming it "
          "(its calibrated per-type sign bound in brackets):\n")
    print("| type | named (stated) | sign agrees |\n|---|---|---|")
    per_type = json.loads((a / "calibration.json").read_text())["horizons"]["1"]["per_type"]
    for (name, m), tau in zip(t["per_type"].items(), per_type, strict=True):
        print(f"| {name} ({num(tau)}) | {m['named_stated_comparisons']} | "
              f"{pct(m['named_rdx_sign_agreement_stated'])} |")
    print()


def default_targets() -> None:
    """The default agent (activity/) against the targets of the manoeuvre issue at 1 s."""
    a = HERE / "activity"
    truth = {f: json.loads((a / f"verify-{f}-1.json").read_text())["truth"]
             for f in ("suite", "scenario-1", "scenario-2")}
    ev = json.loads((a / "evaluate-suite.json").read_text())["summary"]
    bench = (a / "benchmark.txt").read_text().splitlines()
    one_step, held = (re.search(r"(\d+\.\d+) s", line).group(1) + " s" for line in bench[1:3])

    def cells(key):
        return "; ".join(f"{pct(truth[f][key])}" for f in truth)

    print("The default agent against the targets (suite; scenario-1; scenario-2), 1 s, expected, "
          "K = 16:\n")
    print("| target | reached |\n|---|---|")
    print(f"| at most 5 % of stated explanations contradicted | "
          f"{cells('contradicted_share_stated')} |")
    print(f"| at least 50 % of decisions with a stated explanation | "
          f"{cells('stated_decision_share')} |")
    print(f"| named-type RDX sign agreement at least 90 % for every type | "
          f"{cells('named_rdx_sign_agreement_stated_min')} |")
    print(f"| no impossible sign | {cells('impossible_sign_share')} |")
    print(f"| the plan verified best on at least 90 % of stated decisions | "
          f"{cells('greedy_best_share_stated')} |")
    print(f"| suite mean abs theta error at most 0.65 deg, no envelope exit, load factor in "
          f"[0.7, 1.3] g | {ev['mean']['theta_error_mean_deg']:.3f} deg; "
          f"{ev['outside_envelope_count']} exits; "
          f"{pct(ev['worst']['load_factor_outside_share'])} outside (worst profile) |")
    print(f"| verifying one 30 s flight at 1 s under 30 s on one core | "
          f"{held} (one-step: {one_step}) |")
    print()


if __name__ == "__main__":
    calibration()
    suite()
    scenarios()
    ablation()
    ensemble_plan()
    true_gaps()
    activity()
    activity_truth()
    default_targets()
