"""Flight metrics of a greedy flight (the `xrlflight evaluate` report).

Besides the nine flight metrics, the report says whether the flight left the environment's
envelope (`EnvSpec.envelope`: the bounds on readout keys where its model is trusted), when it
first did and which bounds: read from the flight's readout and the spec alone. After those
come the flight-control figures of `xrlflight.flights.control_metrics` (nMAE, control
activity and smoothness, step responses, time outside the spec's limits).
"""

from __future__ import annotations

import numpy as np

from xrlflight.flights.control_metrics import control_metrics
from xrlflight.flights.flight import Flight

# The Citation's limits (its RewardConfig's defaults) and so its metric keys; other limits
# name other altitude keys (`altitude_keys`).
CITATION_LIMITS = {"n_min_g": 0.7, "n_max_g": 1.3, "h_break_m": 1915.0, "h_limit_m": 1900.0}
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
ENVELOPE_KEYS = (
    "outside_envelope",
    "t_outside_envelope_s",
    "envelope_violations_first",
    "envelope_violations_any",
)


def envelope_summary(flight: Flight) -> dict:
    """Whether the flight left its environment's envelope, over every recorded state.

    outside_envelope: True if some state is outside a bound (a value outside [low, high] or not
    finite), False if none is, None if the environment declares no envelope;
    t_outside_envelope_s: the time of the first such state (None if none);
    envelope_violations_first: the bound keys that state is outside (spec order);
    envelope_violations_any: every bound key some state is outside (spec order).
    """
    bounds = flight.env.spec.envelope
    if not bounds:
        return dict(zip(ENVELOPE_KEYS, (None, None, [], []), strict=True))
    missing = [b.key for b in bounds if b.key not in flight.physical]
    if missing:
        raise ValueError(
            f"{flight.env.spec.name}: envelope bounds on {', '.join(missing)}, which the "
            f"readout does not have (it has {', '.join(flight.physical)})"
        )
    outside = np.stack(
        [~((flight.physical[b.key] >= b.low) & (flight.physical[b.key] <= b.high)) for b in bounds],
        axis=-1,
    )  # [n + 1, bounds]
    steps = np.flatnonzero(outside.any(-1))
    if not steps.size:
        return dict(zip(ENVELOPE_KEYS, (False, None, [], []), strict=True))
    first = int(steps[0])
    return {
        "outside_envelope": True,
        "t_outside_envelope_s": float(round(flight.t_s[first], 4)),
        "envelope_violations_first": [
            b.key for b, o in zip(bounds, outside[first], strict=True) if o
        ],
        "envelope_violations_any": [
            b.key for b, o in zip(bounds, outside.any(0), strict=True) if o
        ],
    }


def format_envelope(e: dict) -> str:
    """One line for people: inside the envelope, or where and when the flight left it."""
    if e["outside_envelope"] is None:
        return "  envelope: none declared by the environment"
    if not e["outside_envelope"]:
        return "  envelope: inside the model's envelope throughout"
    also = [k for k in e["envelope_violations_any"] if k not in e["envelope_violations_first"]]
    return (
        f"  envelope: LEFT the model's envelope at {e['t_outside_envelope_s']:.2f} s "
        f"({', '.join(e['envelope_violations_first'])})"
        + (f", later also {', '.join(also)}" if also else "")
        + "; the model is not trusted there"
    )


def altitude_keys(limits: dict) -> tuple[str, str]:
    """The keys of the first times below the rewards' altitude break and floor (the spec's
    `h_break_m`, `h_limit_m`): "t_below_1915_s", "t_below_1900_s" for the Citation."""
    return (f"t_below_{limits['h_break_m']:g}_s", f"t_below_{limits['h_limit_m']:g}_s")


PITCH_LIMITS = ("n_min_g", "n_max_g", "h_break_m", "h_limit_m")


def flight_metrics(flight: Flight) -> dict:
    """Metrics over the states reached after each decision (steps 1..n, as the rewards are);
    the load-factor band and the altitude levels are the spec's limits (`EnvSpec.limits`)."""
    needed = ("theta_error_deg", "n_g", "h_m")  # the pitch-tracking readout these are defined on
    missing = [k for k in needed if k not in flight.physical]
    limits = flight.env.spec.limit_values()
    if missing or any(k not in limits for k in PITCH_LIMITS):
        raise ValueError(
            f"the flight metrics are defined on a pitch-tracking readout ({', '.join(needed)}) "
            f"and its limits ({', '.join(PITCH_LIMITS)}); the {flight.env.spec.name} readout "
            f"has {', '.join(flight.physical)}, its limits {', '.join(limits) or 'none'}"
        )
    p = {k: v[1:] for k, v in flight.physical.items()}
    err = np.abs(p["theta_error_deg"])
    n = p["n_g"]
    h = p["h_m"]
    t = flight.t_s[1:]

    def first_below(level):
        idx = np.flatnonzero(h < level)
        return float(round(t[idx[0]], 4)) if idx.size else None

    below_break, below_floor = altitude_keys(limits)
    return {
        "theta_error_mean_deg": float(err.mean()),
        "theta_error_max_deg": float(err.max()),
        "theta_error_below_1deg_share": float(np.mean(err < 1.0)),
        "load_factor_min_g": float(n.min()),
        "load_factor_max_g": float(n.max()),
        "load_factor_outside_share": float(
            np.mean((n < limits["n_min_g"]) | (n > limits["n_max_g"]))),
        "altitude_min_m": float(h.min()),
        below_break: first_below(limits["h_break_m"]),
        below_floor: first_below(limits["h_limit_m"]),
        **envelope_summary(flight),
        **control_metrics(flight),
    }


def format_metrics(m: dict, title: str = "", limits: dict | None = None) -> str:
    """The metrics for people; limits: the spec's (`EnvSpec.limit_values`), which name the
    load-factor band and the altitude levels (default: the Citation's)."""
    def fmt_t(v):
        return "never" if v is None else f"{v:.2f} s"

    limits = limits or CITATION_LIMITS
    below_break, below_floor = altitude_keys(limits)
    lines = [title] if title else []
    lines += [
        f"  |theta error|: mean {m['theta_error_mean_deg']:.3f} deg, "
        f"max {m['theta_error_max_deg']:.3f} deg, "
        f"< 1 deg on {100 * m['theta_error_below_1deg_share']:.1f}% of steps",
        f"  load factor: {m['load_factor_min_g']:.3f} .. {m['load_factor_max_g']:.3f} g, outside "
        f"[{limits['n_min_g']:g}, {limits['n_max_g']:g}] g on "
        f"{100 * m['load_factor_outside_share']:.1f}% of steps",
        f"  altitude: min {m['altitude_min_m']:.1f} m; below {limits['h_break_m']:g} m: "
        f"{fmt_t(m[below_break])}; below {limits['h_limit_m']:g} m: {fmt_t(m[below_floor])}",
    ]
    if "outside_envelope" in m:
        lines.append(format_envelope(m))
    return "\n".join(lines)
