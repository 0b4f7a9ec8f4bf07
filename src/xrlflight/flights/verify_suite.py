"""Verify an agent over every profile of an evaluation suite: one row per profile, and the
truth metrics (`xrlflight.flights.truth_metrics`) of all their decisions pooled, overall and
by altitude band."""

from __future__ import annotations

import numpy as np

from xrlflight.explain import THESIS, MSXOptions
from xrlflight.flights.flight import fly
from xrlflight.flights.manoeuvre_values import horizon_key
from xrlflight.flights.truth_metrics import truth_metrics
from xrlflight.flights.verify import DEFAULT_CONTINUATIONS, verify_flight
from xrlflight.flights.verify_report import altitude_bands_of, confidence_of, signs_of

SCHEMA = "xrlflight-verify-suite/1"
ROW_KEYS = (
    ("stated_decision_share", "stated"),
    ("contradicted_share_stated", "contradicted (stated)"),
    ("greedy_best_share_stated", "greedy best (stated)"),
    ("contradicted_share", "contradicted"),
    ("greedy_best_share_no_alarm", "greedy best (no alarm)"),
    ("named_rdx_sign_agreement_min", "named sign agrees (worst type)"),
    ("impossible_sign_share", "impossible sign"),
)


def verify_suite(
    agent, profiles, *, mode: str = "expected", continuations: int = DEFAULT_CONTINUATIONS,
    seed: int = 0, options: MSXOptions = THESIS, horizon_s: float | None = None,
) -> dict:
    """Fly and verify `agent` on each profile; the rows and the pooled metrics (at the
    manoeuvre horizon `horizon_s`; None: the one-step comparison; MSX under `options`)."""
    rows, pooled, heights = [], [], []
    options = dict(options=options)
    for profile in profiles:
        flight = fly(agent, profile)
        v = verify_flight(agent, flight, mode=mode, continuations=continuations, seed=seed,
                          horizon_s=horizon_s)
        t = truth_metrics(v.predicted, v.realised, v.greedy, v.q_names, signs_of(v), **options,
                          **confidence_of(v))
        rows.append({"name": flight.reference, **{k: t[k] for k, _ in ROW_KEYS}})
        pooled.append(v)
        h = flight.physical.get("h_m")
        heights.append(None if h is None else np.asarray(h)[: flight.n_steps])
    first = pooled[0]
    cat = lambda name: np.concatenate([getattr(v, name) for v in pooled])  # noqa: E731
    pred, real, greedy = cat("predicted"), cat("realised"), cat("greedy")
    conf = {k: None if first.uncertain is None else cat(k) for k in ("uncertain", "unresolved")}
    options |= conf
    out = {
        "schema": SCHEMA,
        "mode": mode,
        "continuations": continuations if mode == "expected" else 1,
        "horizon": horizon_key(horizon_s),
        "profiles": rows,
        "truth": truth_metrics(pred, real, greedy, first.q_names, signs_of(first), **options),
    }
    if all(h is not None for h in heights):
        h_all = np.concatenate(heights)
        out["by_altitude"] = []
        for lo, hi in altitude_bands_of(agent.spec):
            at = (h_all >= lo) & (h_all < hi)
            sub = {k: v if v is None or not isinstance(v, np.ndarray) else v[at]
                   for k, v in options.items()}
            out["by_altitude"].append({
                "h_min_m": None if np.isinf(lo) else lo,
                "h_max_m": None if np.isinf(hi) else hi,
                "truth": truth_metrics(pred[at], real[at], greedy[at], first.q_names,
                                       signs_of(first), **sub),
            })
    return out


def format_suite(s: dict, title: str) -> str:
    from xrlflight.flights.verify_report import format_truth, pct

    against = (f"expected values ({s['continuations']} continuations)"
               if s["mode"] == "expected" else "realised values")
    lines = [title, f"  target: {against}"]
    width = max(len(r["name"]) for r in s["profiles"]) + 2
    lines.append("  " + f"{'profile':<{width}}" + "".join(f"{h:>32}" for _, h in ROW_KEYS))
    for r in s["profiles"]:
        lines.append("  " + f"{r['name']:<{width}}" + "".join(
            f"{pct(r[k]).strip():>32}" for k, _ in ROW_KEYS))
    lines.append("  all profiles pooled:")
    lines += format_truth(s["truth"], against)
    for band in s.get("by_altitude", []):
        lo, hi = band["h_min_m"], band["h_max_m"]
        where = f"h < {hi:g} m" if lo is None else (
            f"h >= {lo:g} m" if hi is None else f"{lo:g} <= h < {hi:g} m")
        lines.append(f"  decisions at {where}:")
        lines += format_truth(band["truth"], against)
    return "\n".join(lines)
