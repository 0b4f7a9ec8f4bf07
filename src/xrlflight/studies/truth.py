"""The truth table of a study: every finished run's flight figures on an evaluation suite
beside how far its explanations hold (`xrlflight.flights.truth_metrics`), per group.

For each run folder of a study (or sweep) with an exported agent:
- flight figures on every profile of the suite (`xrlflight.flights.evaluate.flight_metrics`,
  summarised as `xrlflight evaluate --suite` does);
- truth metrics of its explanations on the first `verify_profiles` profiles of the suite
  (pooled over their decisions), against the expected values over `continuations`
  continuations (`xrlflight verify`'s expected mode).

Each run's result is written to `truth.json` in its folder (atomically; reused when the
contents of the agent file and of the suite, and the settings, are unchanged: keyed by their
sha256, never by a name or a time), and the table of group means and standard deviations
over seeds to `truth.json` and `truth.md` in the study folder.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from xrlflight.common.files import file_sha256

SCHEMA = "xrlflight-study-truth/1"
RUN_FILE = "truth.json"
TABLE_FILE = "truth.json"
TABLE_MD = "truth.md"


@dataclass(frozen=True)
class TruthSettings:
    suite: str = "pitch-family"
    verify_profiles: int = 6  # the first N profiles of the suite are verified
    continuations: int = 8
    seed: int = 0
    # the manoeuvre horizon of the explanations judged: "default" (each agent's own), "step"
    # (the one-step comparison) or seconds ("1")
    horizon: str = "default"

    def __post_init__(self):
        if self.verify_profiles < 1 or self.continuations < 1:
            raise ValueError("verify_profiles and continuations must be at least 1")
        if self.horizon != "default":
            from xrlflight.flights.manoeuvre_values import parse_horizon

            parse_horizon(self.horizon)


# (key in a run's figures, heading, format) in table order
COLUMNS = (
    ("theta_error_mean_deg", "mean abs theta err [deg]", ".3f"),
    ("theta_nmae", "nMAE", ".3f"),
    ("load_factor_outside_share", "n outside band", ".2%"),
    ("altitude_min_m", "h min [m]", ".1f"),
    ("stated_decision_share", "stated decisions", ".1%"),
    ("contradicted_share_stated", "contradicted (stated)", ".1%"),
    ("greedy_best_share_stated", "greedy best (stated)", ".1%"),
    ("named_rdx_sign_agreement_stated_min", "named sign agrees (stated, worst type)", ".1%"),
    ("contradicted_share", "contradicted", ".1%"),
    ("greedy_best_share_no_alarm", "greedy best (no alarm)", ".1%"),
    ("named_rdx_sign_agreement_min", "named sign agrees (worst type)", ".1%"),
    ("impossible_sign_share", "impossible sign", ".1%"),
)


def _valid_cache(old, stamp: dict) -> bool:
    """A cached run result of these inputs whose figures are numbers or None (a damaged or
    hand-edited file is computed anew, never read as figures)."""
    if not isinstance(old, dict) or old.get("schema") != SCHEMA or old.get("stamp") != stamp:
        return False
    figures, per_type = old.get("figures"), old.get("per_type")
    if not isinstance(figures, dict) or not isinstance(per_type, dict) or not per_type:
        return False
    if any(not _number_or_none(figures.get(k)) for k, _, _ in COLUMNS):
        return False
    for m in per_type.values():
        cal = m.get("calibration") if isinstance(m, dict) else None
        if not isinstance(cal, dict) or not all(_number_or_none(v) for v in (
                m.get("named_rdx_sign_agreement"), m.get("impossible_sign_share"),
                cal.get("slope"), cal.get("r2"))):
            return False
    return True


def _number_or_none(x) -> bool:
    return x is None or (isinstance(x, int | float) and not isinstance(x, bool)
                         and math.isfinite(x))


def run_truth(run_dir: Path, settings: TruthSettings, suite=None) -> dict:
    """The figures of one run (computed, or read back from its truth.json). The cache is
    keyed by content: the sha256 of the agent file and of the suite (its text and every
    profile it flies), and the settings."""
    from xrlflight.common.files import write_text_atomic
    from xrlflight.flights import manoeuvre_values
    from xrlflight.flights.evaluate import flight_metrics
    from xrlflight.flights.flight import fly
    from xrlflight.flights.suites import load_suite, suite_summary
    from xrlflight.flights.verify_suite import verify_suite
    from xrlflight.runs import run_folder
    from xrlflight.runs.agent_file import load_agent

    suite = suite or load_suite(settings.suite)
    agent_file = run_dir / run_folder.AGENT_FILE
    stamp = {"agent_sha256": file_sha256(agent_file), "suite_sha256": suite.digest,
             "settings": asdict(settings)}
    cached = run_dir / RUN_FILE
    if cached.is_file():
        try:
            old = json.loads(cached.read_text())
            if _valid_cache(old, stamp):
                return old
        except (json.JSONDecodeError, OSError, UnicodeDecodeError):
            pass  # unreadable: computed anew
    agent = load_agent(agent_file)
    rows = [flight_metrics(fly(agent, p)) for p in suite.profiles]
    flights = suite_summary(rows)
    horizon = (manoeuvre_values.default_horizon(agent) if settings.horizon == "default"
               else manoeuvre_values.parse_horizon(settings.horizon))
    manoeuvre_values.check_horizon(agent, horizon)
    truth = verify_suite(agent, suite.profiles[: settings.verify_profiles], mode="expected",
                         continuations=settings.continuations, seed=settings.seed,
                         horizon_s=horizon)
    t = truth["truth"]
    figures = {**flights["mean"], **{k: t[k] for k in (
        "contradicted_share", "greedy_best_share_no_alarm", "named_rdx_sign_agreement_min",
        "impossible_sign_share", "stated_decision_share", "contradicted_share_stated",
        "greedy_best_share_stated", "named_rdx_sign_agreement_stated_min")}}
    out = {
        "schema": SCHEMA,
        "stamp": stamp,
        "horizon": manoeuvre_values.horizon_key(horizon),
        "figures": figures,
        "per_type": t["per_type"],
        "worst_profile_theta_error_deg": flights["worst"]["theta_error_mean_deg"],
    }
    write_text_atomic(cached, json.dumps(out, indent=2))
    return out


def study_truth(study_dir: Path, settings: TruthSettings, log=print) -> dict:
    """Every finished run of the study folder; the table per group, written beside it."""
    from xrlflight.common.files import write_text_atomic
    from xrlflight.flights.suites import load_suite

    finished = finished_runs(study_dir, log)
    suite = load_suite(settings.suite)
    # Every file it writes, checked before the work: a read-only folder is refused now.
    for path in [study_dir, *{run_dir for _, run_dir in finished}]:
        if not os.access(path, os.W_OK):
            raise PermissionError(f"{path}: cannot write {RUN_FILE} there (no permission); "
                                  "give write access to the study folder and its runs")
    groups: dict[str, dict[str, dict]] = {}
    for group, run_dir in finished:
        log(f"{group}/{run_dir.name} ...")
        groups.setdefault(group, {})[run_dir.name] = run_truth(run_dir, settings, suite)
    table = {}
    for name, runs in groups.items():
        row = {"runs": len(runs)}
        for key, _, _ in COLUMNS:
            values = [r["figures"][key] for r in runs.values() if r["figures"].get(key) is not None]
            row[key] = {
                "mean": float(np.mean(values)) if values else None,
                "std": float(np.std(values, ddof=1)) if len(values) > 1 else 0.0,
            }
        row["per_type"] = _per_type(runs)
        table[name] = row
    out = {"schema": SCHEMA, "settings": asdict(settings), "groups": table}
    write_text_atomic(study_dir / TABLE_FILE, json.dumps(out, indent=2))
    write_text_atomic(study_dir / TABLE_MD, format_table(out))
    return out


def finished_runs(study_dir: Path, log=print) -> list[tuple[str, Path]]:
    """(group, run folder) of every finished run of a study folder; an error where there is
    none (an empty table is no answer)."""
    from xrlflight.runs import run_folder

    runs_root = study_dir / "runs"
    if not runs_root.is_dir():
        raise FileNotFoundError(f"{study_dir}: not a study folder (no runs/)")
    out = []
    for group_dir in sorted(p for p in runs_root.iterdir() if p.is_dir()):
        for run_dir in sorted(p for p in group_dir.iterdir() if p.is_dir()):
            if all((run_dir / f).is_file() for f in (run_folder.AGENT_FILE, run_folder.RUN_FILE)):
                out.append((group_dir.name, run_dir))
            else:
                log(f"{group_dir.name}/{run_dir.name}: not finished, left out")
    if not out:
        raise FileNotFoundError(f"{study_dir}: no finished run (none has {run_folder.AGENT_FILE} "
                                f"and {run_folder.RUN_FILE}); finish the study first")
    return out


def _mean_of(values):
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def _per_type(runs: dict[str, dict]) -> dict:
    """Per reward type, the mean over a group's runs of what its explanations claim."""
    names = next(iter(runs.values()))["per_type"]
    out = {}
    for name in names:
        per = [r["per_type"][name] for r in runs.values()]
        out[name] = {
            "named_rdx_sign_agreement": _mean_of(m["named_rdx_sign_agreement"] for m in per),
            "calibration_slope": _mean_of(m["calibration"]["slope"] for m in per),
            "calibration_r2": _mean_of(m["calibration"]["r2"] for m in per),
            "impossible_sign_share": _mean_of(m["impossible_sign_share"] for m in per),
        }
    return out


def _cell(x, fmt) -> str:
    return "-" if x is None else format(x, fmt)


def format_table(t: dict) -> str:
    s = t["settings"]
    lines = [
        f"Flight figures on suite {s['suite']} (all profiles) and truth of the explanations on "
        f"its first {s['verify_profiles']} profiles (expected mode, {s['continuations']} "
        f"continuations, horizon {s.get('horizon', 'default')}); mean +- standard deviation "
        "over seeds.",
        "",
        "| group | runs | " + " | ".join(h for _, h, _ in COLUMNS) + " |",
        "| --- | --- |" + " --- |" * len(COLUMNS),
    ]
    for name, row in t["groups"].items():
        cells = []
        for key, _, fmt in COLUMNS:
            m = row[key]
            if m["mean"] is None:
                cells.append("-")
            else:
                cells.append(f"{format(m['mean'], fmt)} +- {format(m['std'], fmt)}")
        lines.append(f"| {name} | {row['runs']} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Per reward type, mean over seeds: named RDX sign agreement, calibration of verified "
        "on predicted Q (slope, R^2), impossible sign share.",
        "",
        "| group | reward type | named sign agrees | calibration slope | R^2 | impossible sign |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, row in t["groups"].items():
        for rtype, m in row.get("per_type", {}).items():
            lines.append(
                f"| {name} | {rtype} | {_cell(m['named_rdx_sign_agreement'], '.1%')} | "
                f"{_cell(m['calibration_slope'], '+.3f')} | {_cell(m['calibration_r2'], '.2f')} | "
                f"{_cell(m['impossible_sign_share'], '.1%')} |"
            )
    return "\n".join(lines) + "\n"
