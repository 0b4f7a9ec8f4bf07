"""A study's results written out: the aggregate CSVs, summary.json, summary.md and the figures.

Everything is drawn from the run folders on disk and written atomically, so it can be redone
at any time (`xrlflight study --out DIR --summary-only`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path

from xrlflight.common.files import write_text_atomic
from xrlflight.studies.aggregate import AGGREGATE_DIR, aggregate, finished_runs, write_aggregate
from xrlflight.studies.figures import draw_figures
from xrlflight.studies.plan import Plan
from xrlflight.studies.state import FAILED
from xrlflight.studies.timing import FULL_BASIS, group_timing, projection, stats

SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"


def write_results(
    plan: Plan,
    study_dir: Path,
    outcomes: Sequence[dict],
    *,
    figures: bool = True,
    machines: Sequence[int] = (1, 2, 5, 10, 25),
    workers: int = 1,
    log: Callable[[str], None] = lambda s: None,
) -> dict:
    """Aggregate CSVs, summary.json, summary.md and the figures of a study folder."""
    runs = finished_runs(plan, study_dir)
    failed_now = {(o["group"], o["seed"]): o for o in outcomes if o["status"] == FAILED}
    aggs: dict[str, dict] = {}
    groups = {}
    for g in plan.groups:
        dirs = runs.get(g.label, [])
        agg = aggregate(dirs) if dirs else {}
        aggs[g.label] = agg
        if agg:
            write_aggregate(agg, study_dir / AGGREGATE_DIR / f"{g.folder}.csv")
        finals = [
            float(json.loads((d / "run.json").read_text())["final_moving_average"]) for d in dirs
        ]
        done_seeds = sorted(int(d.name.removeprefix("seed_")) for d in dirs)
        entry = {
            "method": g.method,
            "param": g.param,
            "value": g.value,
            "runs_planned": len(plan.seeds),
            "runs_finished": len(dirs),
            "seeds_finished": done_seeds,
            "seeds_missing": [s for s in plan.seeds if s not in done_seeds],
            "episodes": (g.config or {}).get("episodes"),
            "final_moving_average": stats(finals),
            "aggregate": f"{AGGREGATE_DIR}/{g.folder}.csv" if agg else None,
            "error": g.error,
        }
        if dirs:
            entry |= group_timing(dirs)
        groups[g.label] = entry

    summary: dict = {
        "format": "xrlflight-study-summary/1",
        "kind": plan.kind,
        "updated": datetime.now(UTC).isoformat(timespec="seconds"),
        "seeds": list(plan.seeds),
        "workers": workers,
        "groups": groups,
        "failed": [
            {
                "group": o["group"],
                "seed": o["seed"],
                "run_dir": o["run_dir"],
                "error": o.get("error"),
            }
            for o in failed_now.values()
        ],
    }
    timed = {label: e for label, e in groups.items() if e.get("cost_per_run_s", {}).get("n")}
    if plan.kind == "study":
        by_method = {e["method"]: e for e in timed.values()}
        if "drdqn" in by_method and "dqn" in by_method:
            d, q = by_method["drdqn"], by_method["dqn"]
            summary["time_ratio_drdqn_dqn"] = {
                "training_time_per_run": round(
                    d["cost_per_run_s"]["mean"] / q["cost_per_run_s"]["mean"], 3
                ),
                "seconds_per_episode": round(
                    d["process_s_per_episode"]["mean"] / q["process_s_per_episode"]["mean"], 3
                ),
                "thesis": "almost three times longer",
            }
        if timed:
            summary["projection"] = projection(
                {
                    e["method"]: {
                        "process_s_per_episode": e["process_s_per_episode"]["mean"],
                        "seeds_per_process": e["seeds_per_process"],
                        "overhead_s": e["overhead_s"]["mean"],
                    }
                    for e in timed.values()
                },
                slots_per_machine=workers,
                machines=machines,
            )
    fig_paths = []
    if figures:
        try:
            fig_paths = draw_figures(plan, study_dir, aggs)
        except Exception as err:  # figures must never lose the summary
            log(f"warning: could not draw the figures: {err}")
    summary["figures"] = [str(p.relative_to(study_dir)) for p in fig_paths]
    write_text_atomic(study_dir / SUMMARY_JSON, json.dumps(summary, indent=2) + "\n")
    write_text_atomic(study_dir / SUMMARY_MD, summary_markdown(summary, study_dir))
    return summary


def _pm(s: dict, digits: int = 1) -> str:
    if not s or not s.get("n"):
        return "-"
    return f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f}"


def projection_markdown(p: dict) -> str:
    lines = [f"## Projection: the thesis's study ({p['study']})", ""]
    lines.append("| method | s per episode (one process) | seeds per process | hours per process |")
    lines.append("| --- | ---: | ---: | ---: |")
    for m, t in p["per_method"].items():
        lines.append(
            f"| {m} | {t['process_s_per_episode']:.4f} | {t['seeds_per_process']} | "
            f"{t['process_hours']:.2f} |"
        )
    lines += [
        "",
        f"{p['core_hours']:.1f} core-hours in all; "
        f"{p['slots_per_machine']} worker slot(s) per machine.",
        "",
        "| machines | worker slots | wall time [h] |",
        "| ---: | ---: | ---: |",
    ]
    for r in p["wall_time"]:
        lines.append(f"| {r['machines']} | {r['worker_slots']} | {r['wall_hours']:.2f} |")
    lines += ["", f"Assumptions: {p['assumptions']}.", ""]
    return "\n".join(lines)


def summary_markdown(summary: dict, study_dir: Path) -> str:
    lines = [
        f"# {summary['kind'].capitalize()} summary: {study_dir.name}",
        "",
        f"Updated {summary['updated']}; seeds {summary['seeds']}; "
        f"{summary['workers']} worker slot(s).",
        "",
        "| group | runs | episodes | training time per run [s] | cost per run [s] | "
        "s per episode | final moving-average reward |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for label, g in summary["groups"].items():
        lines.append(
            f"| {label} | {g['runs_finished']}/{g['runs_planned']} | {g['episodes'] or '-'} | "
            f"{_pm(g.get('training_time_s', {}))} | {_pm(g.get('cost_per_run_s', {}))} | "
            f"{_pm(g.get('process_s_per_episode', {}), 4)} | "
            f"{_pm(g.get('final_moving_average', {}))} |"
        )
    lines += [
        "",
        "Mean ± sample standard deviation over the finished runs. Cost per run: "
        "training time divided by the seeds that shared its process (--vectorize).",
        "",
    ]
    partial = [
        label
        for label, g in summary["groups"].items()
        if g.get("basis") and g["basis"] != [FULL_BASIS]
    ]
    if partial:
        lines += [
            f"Note: the seconds per episode of {', '.join(partial)} come from episodes "
            "without an update on every step (runs that end before learning has gone on "
            "for two chunks), so they and the projection below are too low.",
            "",
        ]
    r = summary.get("time_ratio_drdqn_dqn")
    if r:
        lines += [
            f"**drDQN / DQN training time: {r['training_time_per_run']:.2f}x per run** "
            f"({r['seconds_per_episode']:.2f}x per steady episode; the thesis: "
            f"{r['thesis']}).",
            "",
        ]
    if summary.get("projection"):
        lines.append(projection_markdown(summary["projection"]))
    if summary["failed"]:
        lines += ["## Failed pairs", ""]
        for f in summary["failed"]:
            lines.append(f"- {f['group']} seed {f['seed']} ({f['run_dir']}): {f['error']}")
        lines.append("")
    if summary.get("figures"):
        lines += ["## Figures", ""] + [f"- [{p}]({p})" for p in summary["figures"]] + [""]
    return "\n".join(lines)
