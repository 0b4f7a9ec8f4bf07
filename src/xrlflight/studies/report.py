"""A study's results, drawn from its run folders: aggregate CSVs, summary, projection, figures.

Everything here reads the run folders on disk (never numbers typed in) and writes atomically,
so it can be redone at any time (`xrlflight study --out DIR --summary-only`).

aggregate/<group>.csv, one row per episode:
    episode, runs, then for every metric M: M_mean, M_std, M_lo (mean - std), M_hi (mean + std)
with M every per-episode column of the runs' metrics.csv that is a return or a loss, plus
derived ones: <return or loss>_ma, the trailing moving average of the run's own window
(return_total_ma is the logged one), and loss_sum (the sum of a run's per-network losses,
DQN's single loss_total, so that methods compare) with loss_sum_ma. sigma is the sample
standard deviation over runs (the thesis's "sigma band": mean - sigma to mean + sigma); 0
where a group has one finished run.
"""

from __future__ import annotations

import heapq
import io
import itertools
import json
import math
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from xrlflight.common import config_io
from xrlflight.common.files import write_text_atomic
from xrlflight.common.plotting import REWARD_COLOURS, pyplot, save_figure
from xrlflight.runs.figures import read_metrics
from xrlflight.studies.study import FAILED, Plan, run_state

AGGREGATE_DIR = "aggregate"
FIGURES_DIR = "figures"
SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"
THESIS_SEEDS = 25
THESIS_EPISODES = 7000
METHOD_LABELS = {"drdqn": "drDQN", "dqn": "DQN", "drdsarsa": "drDSARSA", "dsarsa": "DSARSA"}
FULL_BASIS = "episodes with an update on every step"
GROUP_COLOURS = ("#D55E00", "#0072B2", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")


# --------------------------------------------------------------------------------------------
# Reading runs


def finished_runs(plan: Plan, study_dir: Path) -> dict[str, list[Path]]:
    """The finished run folders of each group, in seed order."""
    out: dict[str, list[Path]] = {}
    for spec in plan.pairs():
        run_dir = study_dir / spec.run_dir
        ok = False
        if spec.config is not None:
            try:
                ok = run_state(run_dir, spec.config) == "done"
            except Exception:
                ok = False
        out.setdefault(spec.group, [])
        if ok:
            out[spec.group].append(run_dir)
    return out


def trailing_mean(x: np.ndarray, window: int) -> np.ndarray:
    """y[i] = mean(x[max(0, i - window + 1) : i + 1]) (the training log's moving average)."""
    c = np.concatenate([[0.0], np.cumsum(x, dtype=float)])
    i = np.arange(1, len(x) + 1)
    lo = np.maximum(0, i - window)
    return (c[i] - c[lo]) / (i - lo)


def run_series(run_dir: Path) -> dict[str, np.ndarray]:
    """A run's per-episode returns and losses, with the derived columns (module doc)."""
    m = read_metrics(run_dir / "metrics.csv")
    cfg = config_io.read_file(run_dir / "config.toml")
    window = int(cfg.get("moving_average_episodes", 100))
    out = {"episode": m["episode"]}
    for k, v in m.items():
        if k.startswith("return_") or k.startswith("loss_"):
            out[k] = v
    losses = [k for k in m if k.startswith("loss_")]
    n = len(m["episode"])
    out["loss_sum"] = np.sum([m[k] for k in losses], axis=0) if losses else np.zeros(n)
    for k in list(out):
        if k != "episode" and not k.endswith("_ma"):
            out.setdefault(f"{k}_ma", trailing_mean(out[k], window))
    return out


def aggregate(run_dirs: Sequence[Path]) -> dict[str, np.ndarray]:
    """Mean and sigma over runs per episode (up to the shortest run)."""
    series = [run_series(d) for d in run_dirs]
    if not series:
        return {}
    n_ep = min(len(s["episode"]) for s in series)
    keys = [k for k in series[0] if k != "episode" and all(k in s for s in series)]
    out = {"episode": series[0]["episode"][:n_ep], "runs": np.full(n_ep, len(series), float)}
    for k in keys:
        x = np.stack([s[k][:n_ep] for s in series])
        mean = x.mean(axis=0)
        std = x.std(axis=0, ddof=1) if len(series) > 1 else np.zeros(n_ep)
        out[f"{k}_mean"], out[f"{k}_std"] = mean, std
        out[f"{k}_lo"], out[f"{k}_hi"] = mean - std, mean + std
    return out


def write_aggregate(agg: dict[str, np.ndarray], path: Path) -> Path:
    cols = list(agg)
    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    for i in range(len(agg["episode"])):
        row = []
        for c in cols:
            v = float(agg[c][i])
            row.append(str(int(v)) if c in ("episode", "runs") else f"{v:.7g}")
        buf.write(",".join(row) + "\n")
    return write_text_atomic(path, buf.getvalue())


# --------------------------------------------------------------------------------------------
# Timing


def process_seconds_per_episode(run_dir: Path) -> tuple[float, str]:
    """Steady wall seconds per episode of the process that trained a run, from the wall time
    logged at each chunk end: over the chunks whose every episode updated on every step (the
    first chunk, which holds the compilation, never counts). Returns (seconds, basis)."""
    m = read_metrics(run_dir / "metrics.csv")
    wall, ep, upd, steps = m["wall_time_s"], m["episode"], m["updates"], m["env_steps"]
    ends = np.flatnonzero(np.diff(np.concatenate([wall, [np.inf]])) != 0)  # chunk ends
    per_ep_steps = np.diff(np.concatenate([[0.0], steps]))
    full_t = full_e = any_t = any_e = 0.0
    for a, b in itertools.pairwise(ends):
        dt, de = wall[b] - wall[a], ep[b] - ep[a]
        any_t, any_e = any_t + dt, any_e + de
        if np.all(upd[a + 1 : b + 1] >= per_ep_steps[a + 1 : b + 1]):
            full_t, full_e = full_t + dt, full_e + de
    if full_e > 0:
        return full_t / full_e, FULL_BASIS
    if any_e > 0:
        return any_t / any_e, "all chunks after the first (some episodes without updates)"
    return float(wall[-1]) / max(float(ep[-1]), 1.0), "whole run, compilation included"


def _stats(x: Sequence[float]) -> dict:
    a = np.asarray(list(x), float)
    if a.size == 0:
        return {"n": 0}
    return {
        "n": int(a.size),
        "mean": round(float(a.mean()), 4),
        "std": round(float(a.std(ddof=1)) if a.size > 1 else 0.0, 4),
        "min": round(float(a.min()), 4),
        "max": round(float(a.max()), 4),
    }


def group_timing(run_dirs: Sequence[Path]) -> dict:
    times, costs, spe, overhead, bases, sizes = [], [], [], [], set(), []
    for d in run_dirs:
        info = json.loads((d / "run.json").read_text())
        k = int(info.get("group_size", 1))
        t = float(info["training_time_s"])
        s, basis = process_seconds_per_episode(d)
        times.append(t)
        costs.append(t / k)
        spe.append(s)
        overhead.append(max(0.0, t - s * float(info["episodes"])))
        bases.add(basis)
        sizes.append(k)
    return {
        "training_time_s": _stats(times),
        "cost_per_run_s": _stats(costs),
        "process_s_per_episode": _stats(spe),
        "overhead_s": _stats(overhead),
        "seeds_per_process": max(sizes) if sizes else 1,
        "basis": sorted(bases),
    }


def lpt_makespan(jobs: Sequence[float], slots: int) -> float:
    """Wall time of independent jobs on `slots` equal workers, longest job first to the least
    loaded worker (within 4/3 of the best schedule)."""
    loads = [0.0] * max(1, slots)
    heapq.heapify(loads)
    for j in sorted(jobs, reverse=True):
        heapq.heappush(loads, heapq.heappop(loads) + j)
    return max(loads)


def projection(
    per_method: dict[str, dict],
    *,
    slots_per_machine: int,
    machines: Sequence[int] = (1, 2, 5, 10, 25),
    seeds: int = THESIS_SEEDS,
    episodes: int = THESIS_EPISODES,
) -> dict:
    """Projected wall time of the thesis's study (every method, `seeds` seeds, `episodes`
    episodes) on 1..N machines like this one, each with `slots_per_machine` worker slots.

    per_method[m]: process_s_per_episode (steady), seeds_per_process (K of --vectorize) and
    overhead_s (start-up and compilation per process)."""
    jobs, methods = [], {}
    for m, t in per_method.items():
        k = max(1, int(t.get("seeds_per_process", 1)))
        run_s = float(t.get("overhead_s", 0.0)) + episodes * float(t["process_s_per_episode"])
        n_jobs = math.ceil(seeds / k)
        jobs += [run_s] * n_jobs
        methods[m] = {
            "process_s_per_episode": round(float(t["process_s_per_episode"]), 5),
            "seeds_per_process": k,
            "process_hours": round(run_s / 3600, 3),
            "processes": n_jobs,
        }
    rows = []
    for n in machines:
        wall = lpt_makespan(jobs, n * slots_per_machine)
        rows.append(
            {
                "machines": int(n),
                "worker_slots": int(n * slots_per_machine),
                "wall_hours": round(wall / 3600, 3),
            }
        )
    return {
        "study": f"{len(per_method)} method(s) x {seeds} seeds x {episodes} episodes",
        "seeds": seeds,
        "episodes": episodes,
        "slots_per_machine": slots_per_machine,
        "per_method": methods,
        "core_hours": round(sum(jobs) / 3600, 2),
        "wall_time": rows,
        "assumptions": (
            "per-episode times as measured here (with this study's workers side by side), "
            "steady after learning starts; machines like this one; a process per worker slot; "
            "longest-first scheduling"
        ),
    }


# --------------------------------------------------------------------------------------------
# Figures


def _pretty(col: str) -> str:
    name = col.removeprefix("return_").removeprefix("loss_").removesuffix("_ma")
    return name.replace("_", " ")


def _band_panels(
    plt, series: list[tuple[str, dict]], col: str, ylabel: str, title: str, zoom_fraction: float
):
    """Two panels: the whole run and the last part, y zoomed to the bands there."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for idx, ax in enumerate(axes):
        lo_y, hi_y = np.inf, -np.inf
        for i, (label, agg) in enumerate(series):
            if f"{col}_mean" not in agg:
                continue
            ep = agg["episode"]
            colour = GROUP_COLOURS[i % len(GROUP_COLOURS)]
            sel = slice(None)
            if idx == 1:
                start = ep[0] + (1 - zoom_fraction) * (ep[-1] - ep[0])
                sel = ep >= start
            n = int(agg["runs"][0])
            ax.plot(
                ep[sel],
                agg[f"{col}_mean"][sel],
                color=colour,
                lw=1.4,
                label=f"{label}: $\\mu$ ({n} run{'s' if n != 1 else ''})",
            )
            ax.fill_between(
                ep[sel],
                agg[f"{col}_lo"][sel],
                agg[f"{col}_hi"][sel],
                color=colour,
                alpha=0.2,
                lw=0,
                label=f"{label}: $\\sigma$ band",
            )
            lo_y = min(lo_y, float(np.min(agg[f"{col}_lo"][sel])))
            hi_y = max(hi_y, float(np.max(agg[f"{col}_hi"][sel])))
        if idx == 1 and np.isfinite(lo_y) and hi_y > lo_y:
            pad = 0.05 * (hi_y - lo_y)
            ax.set_ylim(lo_y - pad, hi_y + pad)
        ax.set_xlabel("episode")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.set_title(
            "total plot" if idx == 0 else f"zoomed in: last {zoom_fraction:.0%} of the episodes"
        )
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return fig


def figure_comparison(
    series: list[tuple[str, dict]],
    col: str,
    path: Path,
    *,
    ylabel: str,
    title: str,
    zoom_fraction: float = 1 / 3,
) -> Path:
    plt = pyplot()
    return save_figure(_band_panels(plt, series, col, ylabel, title, zoom_fraction), path)


def figure_types(
    series: list[tuple[str, dict]], prefix: str, path: Path, *, ylabel: str, title: str
) -> Path | None:
    """One panel per reward type (or loss type): the groups' mean curves with sigma bands."""
    cols = []
    for _, agg in series:
        for k in agg:
            if (
                k.startswith(prefix)
                and k.endswith("_ma_mean")
                and "total" not in k
                and "sum" not in k
            ):
                c = k.removesuffix("_mean")
                if c not in cols:
                    cols.append(c)
    if not cols:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(1, len(cols), figsize=(4.6 * len(cols), 4), squeeze=False)
    for ax, c in zip(axes[0], cols, strict=True):
        for i, (label, agg) in enumerate(series):
            if f"{c}_mean" not in agg:
                continue
            colour = GROUP_COLOURS[i % len(GROUP_COLOURS)]
            ax.plot(agg["episode"], agg[f"{c}_mean"], color=colour, lw=1.2, label=label)
            ax.fill_between(
                agg["episode"], agg[f"{c}_lo"], agg[f"{c}_hi"], color=colour, alpha=0.2, lw=0
            )
        ax.set_title(_pretty(c))
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    axes[0][0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, path)


def figure_loss_types(label: str, agg: dict, path: Path, zoom_fraction: float = 1 / 3):
    """A decomposed group's loss per network (one colour per reward type)."""
    cols = [
        k.removesuffix("_mean")
        for k in agg
        if k.startswith("loss_") and k.endswith("_ma_mean") and "sum" not in k
    ]
    if len(cols) < 2:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for idx, ax in enumerate(axes):
        ep = agg["episode"]
        sel = slice(None) if idx == 0 else ep >= ep[0] + (1 - zoom_fraction) * (ep[-1] - ep[0])
        for i, c in enumerate(cols):
            colour = REWARD_COLOURS[i % len(REWARD_COLOURS)]
            ax.plot(ep[sel], agg[f"{c}_mean"][sel], color=colour, lw=1.2, label=_pretty(c))
            ax.fill_between(
                ep[sel], agg[f"{c}_lo"][sel], agg[f"{c}_hi"][sel], color=colour, alpha=0.2, lw=0
            )
        ax.set_xlabel("episode")
        ax.set_ylabel("loss (moving average) [-]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(f"{label}: loss per network, averaged over {int(agg['runs'][0])} runs")
    return save_figure(fig, path)


def draw_figures(plan: Plan, study_dir: Path, aggs: dict[str, dict]) -> list[Path]:
    fig_dir = study_dir / FIGURES_DIR
    out: list[Path] = []
    present = [
        (METHOD_LABELS.get(g.label, g.label), aggs[g.label])
        for g in plan.groups
        if aggs.get(g.label)
    ]
    if not present:
        return out
    if plan.kind == "study":
        names = " and ".join(label for label, _ in present)
        out.append(
            figure_comparison(
                present,
                "return_total_ma",
                fig_dir / "learning_curves.png",
                ylabel="total reward per episode, moving average [-]",
                title=f"{names} learning curves averaged over runs (thesis Fig. 18)",
            )
        )
        out.append(
            figure_comparison(
                present,
                "loss_sum_ma",
                fig_dir / "loss_curves.png",
                ylabel="loss (sum over networks), moving average [-]",
                title=f"{names} loss curves averaged over runs",
            )
        )
        p = figure_types(
            present,
            "return_",
            fig_dir / "reward_types.png",
            ylabel="reward per episode, moving average [-]",
            title="reward per type, averaged over runs",
        )
        if p:
            out.append(p)
        for g in plan.groups:
            if aggs.get(g.label):
                label = METHOD_LABELS.get(g.label, g.label)
                path = fig_dir / f"loss_types_{_file(g.label)}.png"
                p = figure_loss_types(label, aggs[g.label], path)
                if p:
                    out.append(p)
    else:
        for name, _values in plan.params:
            series = [
                (g.value, aggs[g.label])
                for g in plan.groups
                if g.param == name and aggs.get(g.label)
            ]
            if not series:
                continue
            leaf = _file(name)
            out.append(
                figure_comparison(
                    series,
                    "return_total_ma",
                    fig_dir / f"sweep_{leaf}_learning.png",
                    ylabel="total reward per episode, moving average [-]",
                    title=f"learning curves averaged over runs, {name} (thesis Figs. 5.1-5.12)",
                )
            )
            out.append(
                figure_comparison(
                    series,
                    "loss_sum_ma",
                    fig_dir / f"sweep_{leaf}_loss.png",
                    ylabel="loss (sum over networks), moving average [-]",
                    title=f"loss curves averaged over runs, {name}",
                )
            )
    return out


def _file(label: str) -> str:
    from xrlflight.studies.study import safe_name

    return safe_name(label).replace("=", "_")


# --------------------------------------------------------------------------------------------
# Summary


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
            "final_moving_average": _stats(finals),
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
