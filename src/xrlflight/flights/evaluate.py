"""Flight metrics of a greedy flight (the `xrlflight evaluate` report)."""

from __future__ import annotations

import numpy as np

from xrlflight.flights.flight import Flight

METRIC_KEYS = (
    "theta_error_mean_deg",
    "theta_error_max_deg",
    "theta_error_below_1deg_share",
    "load_factor_min_g",
    "load_factor_max_g",
    "load_factor_outside_share",
    "altitude_min_m",
    "t_below_1915_s",
    "t_below_1900_s",
)


def flight_metrics(flight: Flight, n_limits_g=(0.7, 1.3), h_levels_m=(1915.0, 1900.0)) -> dict:
    """Metrics over the states reached after each decision (steps 1..n, as the rewards are)."""
    p = {k: v[1:] for k, v in flight.physical.items()}
    err = np.abs(p["theta_error_deg"])
    n = p["n_g"]
    h = p["h_m"]
    t = flight.t_s[1:]

    def first_below(level):
        idx = np.flatnonzero(h < level)
        return float(round(t[idx[0]], 4)) if idx.size else None

    return {
        "theta_error_mean_deg": float(err.mean()),
        "theta_error_max_deg": float(err.max()),
        "theta_error_below_1deg_share": float(np.mean(err < 1.0)),
        "load_factor_min_g": float(n.min()),
        "load_factor_max_g": float(n.max()),
        "load_factor_outside_share": float(np.mean((n < n_limits_g[0]) | (n > n_limits_g[1]))),
        "altitude_min_m": float(h.min()),
        "t_below_1915_s": first_below(h_levels_m[0]),
        "t_below_1900_s": first_below(h_levels_m[1]),
    }


def format_metrics(m: dict, title: str = "") -> str:
    def fmt_t(v):
        return "never" if v is None else f"{v:.2f} s"

    lines = [title] if title else []
    lines += [
        f"  |theta error|: mean {m['theta_error_mean_deg']:.3f} deg, "
        f"max {m['theta_error_max_deg']:.3f} deg, "
        f"< 1 deg on {100 * m['theta_error_below_1deg_share']:.1f}% of steps",
        f"  load factor: {m['load_factor_min_g']:.3f} .. {m['load_factor_max_g']:.3f} g, outside "
        f"[0.7, 1.3] g on {100 * m['load_factor_outside_share']:.1f}% of steps",
        f"  altitude: min {m['altitude_min_m']:.1f} m; below 1915 m: {fmt_t(m['t_below_1915_s'])}; "
        f"below 1900 m: {fmt_t(m['t_below_1900_s'])}",
    ]
    return "\n".join(lines)
