"""The horizons a flight report carries, and how the page holds them.

An explanation compares, at every decision, the agent's plan with holding each other action
for a horizon h, then the plan (xrlflight.flights.manoeuvre_values); 'step' is the thesis's
one-step comparison. The page carries every horizon the agent has, the one-step comparison
first and then its learned horizons from the shortest, and a selector switches all panels
between them. Each horizon is one *record* of the page data: its per-decision explanations
(`steps`), its preset segments' DRX, its verification tally and notes, and its `horizon`
(the explain report's record). The record of the horizon the page opens on sits in the page
data itself (so the page shows it in any browser); the others are packed, gzip-compressed
JSON in base64 (about a quarter of their size), and unpacked by the browser on opening, as the
chart library is.
"""

from __future__ import annotations

import base64
import gzip
import json
from collections.abc import Iterable

import numpy as np

from xrlflight.flights import manoeuvre_values
from xrlflight.flights.manoeuvre_values import horizon_key

# The fields of the page data that belong to one horizon (viewer.js switches them together).
RECORD_KEYS = ("horizon", "steps", "segments", "verified", "verify_target", "n_contradicted",
               "n_comparisons", "notes")
PACKED_ID = "horizons-gz"  # the id of the script element that holds the packed records


def report_horizons(agent) -> tuple[float | None, ...]:
    """The horizons a report of `agent` carries: the one-step comparison (None), then its
    learned horizons from the shortest. Just (None,) for an agent without manoeuvre heads."""
    return (None, *sorted(agent.horizons_s))


def checked_horizons(agent, horizons: Iterable[float | None] | None,
                     opening: float | None) -> tuple[float | None, ...]:
    """`horizons` (default: report_horizons) checked against the agent, each once, in the
    order report_horizons gives; `opening` must be among them."""
    manoeuvre_values.check_horizon(agent, opening)
    if horizons is None:
        chosen = report_horizons(agent)
    else:
        given = tuple(horizons)
        for h in given:
            manoeuvre_values.check_horizon(agent, h)
        chosen = tuple(h for h in report_horizons(agent) if h in given)
    if opening not in chosen:
        raise ValueError(
            f"the page opens on horizon {manoeuvre_values.horizon_key(opening)}, which it does "
            f"not carry (it carries {', '.join(map(manoeuvre_values.horizon_key, chosen))})"
        )
    return chosen


def selector_entry(record: dict) -> dict:
    """What the horizon selector lists of one record: its key, name and seconds."""
    h = record["horizon"]
    return {"key": h["key"], "name": h["name"], "seconds": h["seconds"]}


def pack(records: dict[str, dict]) -> str:
    """{horizon key: record} as base64 of gzip-compressed JSON (strict: no NaN)."""
    text = json.dumps(records, separators=(",", ":"), allow_nan=False, ensure_ascii=False)
    return base64.b64encode(gzip.compress(text.encode("utf-8"), compresslevel=9, mtime=0)
                            ).decode("ascii")


def unpack(text: str) -> dict[str, dict]:
    """The records `pack` packed ({} for an empty text)."""
    text = text.strip()
    if not text:
        return {}
    return json.loads(gzip.decompress(base64.b64decode(text)).decode("utf-8"))


def verifications_by_horizon(verification, carried) -> dict:
    """{horizon: FlightVerification} of every carried horizon ({} without verification)."""
    if verification is None:
        return {}
    if not isinstance(verification, dict):
        verification = {verification.horizon_s: verification}
    if set(verification) != set(carried) or any(
            v.horizon_s != h for h, v in verification.items()):
        raise ValueError(
            "the verification is of horizons "
            f"{', '.join(horizon_key(v.horizon_s) for v in verification.values())}; the page "
            f"carries {', '.join(map(horizon_key, carried))}: verify each of them once"
        )
    return verification


_SEGMENT_KEYS = ("label", "t_start_s", "t_end_s", "first_step", "end_step", "steps", "counts",
                 "n_comparisons", "n_alarms", "n_empty")


def comparison_data(cmp: dict, index: dict, verified: bool) -> dict:
    """One comparison of the page data (docs/viewer.md names the keys); u, ur and pf only
    where a manoeuvre explanation sets them (so a one-step page is as it was)."""
    c = {
        "vs": int(cmp["vs_action"]),
        "rdx": cmp["rdx"],
        "sum": cmp["rdx_sum"],
        "p": cmp["msx_plus_idx"],
        "m": cmp["msx_minus_idx"],
        "al": int(cmp["alarm"]),
        "pref": int(cmp["preferred"]),
        "tot": cmp["totals"],
        "ba": cmp["boundary_added_idx"],
        "s": cmp["sentence"],
    }
    if cmp.get("uncertain"):
        c["u"] = 1  # within the agent's uncertainty: no reason stated, no DRX count
    if cmp.get("unresolved"):
        c["ur"] = [index[name] for name in cmp["unresolved"]]  # types never named
        # DRX's preference is that of the full difference (MSX's of the resolved types)
        full = int(float(np.sum(np.asarray(cmp["rdx"], np.float64))) > 0)
        if full != c["pref"]:
            c["pf"] = full
    if verified:
        c["r"] = cmp["rdx_realised"]
        c["rp"] = [index[name] for name in cmp["msx_plus_realised"]]
        c["x"] = cmp["contradiction"] if cmp["contradicted"] else ""
    return c


def horizon_record(full: dict, flown, target: str | None) -> dict:
    """One horizon's record of the page data from its explain report of every decision
    (`full`), the actions flown [n] and what its verification compared with, in words (None:
    not verified)."""
    index = {name: i for i, name in enumerate(full["q_names"])}
    verified = target is not None
    steps, n_contradicted = [], 0
    for k, inst in enumerate(full["instants"]):
        comps = [comparison_data(cmp, index, verified) for cmp in inst["comparisons"]]
        n_contradicted += sum(bool(cmp.get("contradicted")) for cmp in inst["comparisons"])
        steps.append({"t": inst["t_s"], "g": int(inst["greedy_action"]),
                      "f": int(flown[k]), "q": inst["q"], "qt": inst["q_total"],
                      "c": comps})
    record = {
        "horizon": full["horizon"],
        "steps": steps,
        "segments": [{k: s[k] for k in _SEGMENT_KEYS} for s in full["segments"]],
        "verified": verified,
        "verify_target": target,
        "n_contradicted": int(n_contradicted),
        "n_comparisons": int(sum(len(s["c"]) for s in steps)),
        "notes": full["notes"],
    }
    assert tuple(record) == RECORD_KEYS
    return record
