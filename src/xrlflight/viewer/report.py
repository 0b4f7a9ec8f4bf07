"""The flight report: one self-contained HTML page that explains every decision of a flight.

:func:`write_report` flies an agent through a reference (or takes a recorded flight), explains
all of its decisions with :func:`xrlflight.reports.explain_report.explain_flight` (so every
number and sentence is exactly what ``xrlflight explain --json`` gives for that step), adds the
realised values of :func:`xrlflight.flights.verify.verify_flight` unless told not to, and
writes one HTML file: the data as JSON, the page's own script and style, and the plotly.js
bundle of the ``plotly`` Python package, all inline. The page's script only displays; the one
thing it computes is the DRX of a segment the reader selects, from the per-step MSX+ sets, by
the rule of :func:`xrlflight.explain.drx_detail` (checked against the preset segments on load).
All of this at every horizon the agent has (its learned manoeuvre horizons and the one-step
comparison, :mod:`xrlflight.viewer.horizons`), each explained and verified once; the page
opens on one and a selector switches them.

docs/viewer.md is the manual.
"""

from __future__ import annotations

import base64
import functools
import gzip
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from xrlflight.common.files import write_bytes_atomic
from xrlflight.common.plotting import TOTAL_COLOUR
from xrlflight.flights.evaluate import envelope_summary
from xrlflight.flights.flight import Flight, fly
from xrlflight.flights.manoeuvre_values import default_horizon, horizon_key
from xrlflight.reports.explain_figures import (
    INSTANT_COLOUR,
    LIMIT_COLOUR,
    REFERENCE_COLOUR,
    SIGNAL_COLOUR,
    limit_legend,
    time_history_panels,
)
from xrlflight.reports.explain_report import (
    THESIS_INSTANTS_S,
    ExplainOptions,
    at_instants,
    explain_flight,
)
from xrlflight.viewer.horizons import (
    checked_horizons,
    horizon_record,
    pack,
    selector_entry,
    verifications_by_horizon,
)

SCHEMA = "xrlflight-report/1"

# Every report must stay under this size (bytes) for a 30 s flight.
MAX_REPORT_BYTES = 5_000_000

# Preset DRX segments of the built-in scenarios (thesis figures 11 and 17; the thesis gives no
# boundaries, these are ours). Scenario 1: the pitch-down at n = 0.7 g, tracking at -3.5 deg,
# the step up to +2 deg, the step back to 0 deg (negative pitch rate). Scenario 2: the same two
# first segments, the descent before the pitch-up at about 20.6 s, the pitch-up to gamma = 0,
# holding gamma just above 0.
PRESET_SEGMENTS_S: dict[str, tuple[tuple[float, float], ...]] = {
    "scenario-1": ((0.0, 4.0), (4.0, 15.0), (15.0, 23.0), (23.0, 30.0)),
    "scenario-2": ((0.0, 4.0), (4.0, 15.0), (15.0, 20.5), (20.5, 25.0), (25.0, 30.0)),
}

# What each explanation means, in plain words (shown on the page; docs/viewer.md repeats them).
LEGEND = (
    (
        "Q-value bars",
        "For each elevator input, the reward the autopilot expects to collect from now on, split "
        "by concern: pitch tracking, passenger comfort (load factor) and altitude safety. All "
        "rewards are penalties, so closer to zero is better. The black tick is the total; the "
        "autopilot takes the input with the highest total.",
    ),
    (
        "RDX (reward difference)",
        "How much better the chosen input is than one alternative, concern by concern. A bar "
        "above zero is a reason for the choice, a bar below zero a reason for the alternative.",
    ),
    (
        "MSX+ (reasons for)",
        "The fewest reasons for the choice that together outweigh all the reasons against it: "
        'the short answer to "why this input?".',
    ),
    (
        "MSX− (reasons against)",
        "The fewest reasons against the choice that matter most: on their own they would "
        "outweigh the reasons for it (MSX+) if the weakest of those were missing.",
    ),
    (
        "Equal-reward alarm",
        "The two inputs are worth about the same (their totals differ by less than 1 % of the "
        "size of their values), so the choice is a near-tie rather than a reasoned preference and "
        "no concern is said to decide it.",
    ),
    (
        "DRX (dominant reward)",
        "Over a stretch of flight: in how many comparisons of the chosen input with each "
        "alternative a concern was among the deciding reasons (MSX+). Near-ties flagged by the "
        "alarm add nothing; shares are out of all comparisons and can add up to more than 100 %.",
    ),
    (
        "Realised values",
        "What the flight really earns: the simulator flies on from the same state once per "
        "input, the agent steering greedily afterwards, and adds up each concern's rewards. A "
        "warning means these realised values contradict the explanation: in reality the "
        "alternative is worth at least as much (unless the alarm already called it a near-tie), "
        "or a reason named in MSX+ turns out to favour the alternative.",
    ),
)

# Shown too where the page carries manoeuvre horizons (docs/viewer.md repeats it).
HORIZON_LEGEND = (
    "Horizon and uncertainty",
    "At a manoeuvre horizon h the chosen input is the start of the autopilot's plan, compared "
    "with holding each other input for h and then following the plan. Where a difference lies "
    "within the autopilot's own uncertainty the comparison is greyed and no reason is stated; "
    "a concern whose difference does is marked unresolved and never named as a reason.",
)


@dataclass(frozen=True)
class ReportResult:
    """What :func:`write_report` wrote and computed."""

    path: Path
    n_bytes: int
    flight: Flight
    explain: dict  # the explain report (schema xrlflight-explain/1) of the marked instants
    data: dict  # the data embedded in the page
    verified: bool
    n_contradicted: int


def preset_segments(reference_name: str) -> tuple[tuple[float, float], ...]:
    """The preset DRX segments of a built-in scenario; () for other references."""
    return PRESET_SEGMENTS_S.get(reference_name, ())


def marked_instants(reference_name: str) -> tuple[float, ...]:
    """The instants the thesis explains for a built-in scenario; () for other references."""
    return tuple(THESIS_INSTANTS_S.get(reference_name, ()))


# ---- plotly.js -----------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def plotly_bundle() -> tuple[str, str]:
    """(version, base64 of the gzip-compressed plotly.min.js) from the plotly package.

    The bundle is 4.8 MB as text, too much for a 5 MB page with its data; gzip brings it to
    about 1.4 MB and the page unpacks it with the browser's DecompressionStream.
    """
    try:
        import plotly
        from plotly.offline import get_plotlyjs
    except ImportError:  # pragma: no cover - plotly is a dependency
        # A ValueError, so that the command line prints it as an error message.
        raise ValueError("the flight report needs the plotly package: pip install plotly") from None
    js = get_plotlyjs()
    packed = gzip.compress(js.encode("utf-8"), compresslevel=9, mtime=0)
    version = _plotlyjs_version(js) or f"bundled with plotly.py {plotly.__version__}"
    return version, base64.b64encode(packed).decode("ascii")


def _plotlyjs_version(js: str) -> str | None:
    head = js[:400]
    marker = "plotly.js v"
    i = head.find(marker)
    if i < 0:
        return None
    j = i + len(marker)
    k = j
    while k < len(head) and (head[k].isalnum() or head[k] in ".-"):
        k += 1
    return head[j:k] or None


# ---- the data ------------------------------------------------------------------------------


def _sig(x: float, digits: int = 6) -> float:
    """A float rounded to `digits` significant digits (plotted series only)."""
    x = float(x)
    return float(f"{x:.{digits}g}") if math.isfinite(x) else 0.0


def _colours(agent) -> dict:
    """The page's colours: one per Q component (the reward types' spec colours), and the marks.

    The time history's lines carry their own colours (see :func:`_time_history`).
    """
    spec = agent.spec
    q_types = (
        [spec.colour_of(name, TOTAL_COLOUR) for name in agent.q_names]
        if agent.decomposed
        else [TOTAL_COLOUR] * len(agent.q_names)
    )
    return {
        "types": q_types,
        "total": TOTAL_COLOUR,
        "instant": INSTANT_COLOUR,
        "cursor": "#000000",
        "selection": "#F0E442",
        "contradiction": "#D55E00",
        "alarm": "#999999",
        "uncertain": "#56B4E9",  # comparisons within the agent's uncertainty (flags strip)
    }


def _time_history(spec, flight: Flight, limits: dict) -> tuple[list, list, list]:
    """(series_meta, limits_meta, panels) of the page's time history, from the spec.

    Every series the flight records, in spec order, with its panel and its colour: a series
    watched by a reward type takes that type's colour (spec.colour_of), else black for a
    signal and green for a reference; each limit goes on the panel of its series in its reward
    type's colour (else vermillion), the first label of a panel dashed, later ones dotted
    (limits in spec order; those of a series not drawn are left out). The page draws only what
    these lists say.
    """
    panels = time_history_panels(spec, flight.physical)
    series_meta, panel_meta, placed = [], [], {}
    for j, panel in enumerate(panels):
        main = panel.series
        panel_meta.append(
            {
                "key": main.key,
                "title": f"{main.label}<br>[{main.unit}]" if main.unit else main.label,
                "weight": 1.2 if panel.references else 1.0,
            }
        )
        width = 1.8 if panel.references else 1.6
        for s in (main, *panel.references):
            is_ref = s is not main
            default = REFERENCE_COLOUR if is_ref else SIGNAL_COLOUR
            series_meta.append(
                {
                    "key": s.key,
                    "label": s.label,
                    "unit": s.unit,
                    "reward_type": s.reward_type,
                    "colour": spec.colour_of(s.reward_type, default),
                    "panel": j,
                    "reference_of": main.key if is_ref else None,
                    "dash": "dash" if is_ref else "solid",
                    "width": width,
                }
            )
        for g, group in enumerate(panel.limit_groups):
            for i, lim in enumerate(group):
                placed[lim.key] = {
                    "key": lim.key,
                    "series": lim.series,
                    "value": float(limits.get(lim.key, lim.value)),
                    "label": lim.label,
                    "reward_type": lim.reward_type,
                    "colour": spec.colour_of(lim.reward_type, LIMIT_COLOUR),
                    "panel": j,
                    "dash": "dash" if g == 0 else "dot",
                    "width": 1.5 if g == 0 else 1.1,
                    # one legend entry per label: the group's values together
                    "legend": limit_legend(group, limits, main.unit) if i == 0 else None,
                }
    limits_meta = [placed[lim.key] for lim in spec.limits if lim.key in placed]
    return series_meta, limits_meta, panel_meta


def _envelope(flight: Flight) -> dict:
    """The envelope summary of the flight, with a sentence for the page's banner."""
    e = envelope_summary(flight)
    text = ""
    if e["outside_envelope"]:
        labels = {b.key: b.label for b in flight.env.spec.envelope}
        first = ", ".join(labels.get(k, k) for k in e["envelope_violations_first"])
        text = (f"The flight leaves the model's envelope at {e['t_outside_envelope_s']:g} s "
                f"({first}).")
    return e | {"text": text}


def verify_target(v) -> str:
    """What a verification compared the predictions with, in words."""
    if v.mode == "expected":
        return f"expected over {v.continuations} continuations of the reference"
    return "realised in this flight"


def build_report_data(
    agent,
    flight: Flight,
    *,
    reference: str | None = None,
    instants_s: Sequence[float] = (),
    segments: Sequence[tuple[float, float]] = (),
    options: ExplainOptions | None = None,
    verification=None,
    horizon_s: float | str | None = "default",
    horizons: Sequence[float | None] | None = None,
) -> tuple[dict, dict | None]:
    """(page data, explain report of the marked instants or None) for a recorded flight.

    Every decision is explained once per horizon (:func:`explain_flight`); the report of the
    marked instants is cut from that of the horizon the page opens on
    (:func:`xrlflight.reports.explain_report.at_instants`), so it is what ``xrlflight explain
    --at --horizon`` gives for them. The time history, its colours and its limit lines come
    from ``agent.spec`` (see :func:`_time_history`).

    horizon_s: the horizon the page opens on (seconds, None for the one-step comparison,
    "default" for the agent's own); horizons: those the page carries (default: every one the
    agent has, :func:`xrlflight.viewer.horizons.report_horizons`). The opening horizon's
    record (viewer/horizons.py) is in the data itself, the others under "other_horizons"
    (:func:`render_html` packs them).

    verification: None, the flight's FlightVerification (verify_flight) where the page
    carries one horizon, or {horizon (seconds or None): FlightVerification} of every horizon
    it carries; as in `xrlflight explain`, it adds the realised RDX, the realised MSX+ and the
    contradiction (xrlflight.flights.verify_report.contradiction) to every comparison.
    """
    options = options or ExplainOptions()
    if horizon_s == "default":
        horizon_s = default_horizon(agent)
    carried = checked_horizons(agent, horizons, horizon_s)
    verifications = verifications_by_horizon(verification, carried)
    n = flight.n_steps
    q_names = list(agent.q_names)
    # what each decision took: a continuous agent's is its own command (candidate 0)
    flown = np.zeros(n, int) if agent.continuous else flight.action
    all_times = [float(flight.t_s[k]) for k in range(n)]
    records, instants = {}, None
    for h in carried:
        full = explain_flight(
            agent,
            flight,
            all_times,
            segments=segments,
            options=options,
            reference=reference,
            verification=verifications.get(h),
            horizon_s=h,
        )
        v = verifications.get(h)
        records[horizon_key(h)] = horizon_record(
            full, flown, None if v is None else verify_target(v))
        if h == horizon_s:
            opening = full
            # The marked instants' report is cut from the full one: each time's nearest decision.
            instants = at_instants(full, flight, list(instants_s)) if instants_s else None
    full = opening
    action_names = list(full["action_names"])  # a continuous agent's: its candidates
    listed = [selector_entry(r) for r in records.values()]  # in the order carried
    record = records.pop(horizon_key(horizon_s))

    series_meta, limits_meta, panels = _time_history(agent.spec, flight, full["limits"])
    series = {"t_s": [_sig(t, 8) for t in flight.t_s]}
    for m in series_meta:
        series[m["key"]] = [_sig(v) for v in flight.physical[m["key"]]]
    marked = (
        []
        if instants is None
        else [
            {"t_requested_s": i["t_requested_s"], "t_s": i["t_s"], "step": i["step"]}
            for i in instants["instants"]
        ]
    )
    initial = marked[-1]["step"] if marked else 0
    from xrlflight import __version__

    data = {
        "schema": SCHEMA,
        "xrlflight_version": __version__,
        "agent": full["agent"],
        "reference": full["reference"],
        "reward_names": full["reward_names"],
        "q_names": q_names,
        "action_names": action_names,
        "limits": full["limits"],
        "options": full["options"],
        "dt_s": float(flight.dt_s),
        "n_decisions": n,
        "series": series,
        "series_meta": series_meta,
        "limits_meta": limits_meta,
        "panels": panels,
        "instants": marked,
        "initial_step": int(initial),
        # the opening horizon's record (viewer/horizons.py), then what the selector lists
        **record,
        "horizons": listed,
        "other_horizons": records,
        # Where the flight leaves the model's envelope (spec.envelope): the banner says so.
        "envelope": _envelope(flight),
        "colours": _colours(agent),
        "legend": [{"term": t, "text": x} for t, x in
                   (*LEGEND, *((HORIZON_LEGEND,) if carried != (None,) else ()))],
    }
    track = _track(flight, series)
    if track is not None:  # only where the environment names one (the page data is unchanged else)
        data["track"] = track
    return data, instants


def _track(flight: Flight, series: dict) -> dict | None:
    """The path the page draws in the plane (a lander's x and height), where the environment
    names one (`envs.bridge.track_of`): its two readout keys, their labels, and their values
    added to the page's series where the time history does not draw them."""
    from xrlflight.envs import bridge

    keys = bridge.track_of(flight.env)
    if keys is None:
        return None
    labels = {s.key: (s.label, s.unit) for s in flight.env.spec.series}
    for k in keys:
        series.setdefault(k, [_sig(v) for v in flight.physical[k]])
    (x_label, x_unit), (y_label, y_unit) = (labels.get(k, (k, "")) for k in keys)
    return {"x": keys[0], "y": keys[1], "x_title": f"{x_label} [{x_unit}]" if x_unit else x_label,
            "y_title": f"{y_label} [{y_unit}]" if y_unit else y_label}


# ---- the page ------------------------------------------------------------------------------


def _asset(name: str) -> str:
    return resources.files("xrlflight.viewer").joinpath(name).read_text(encoding="utf-8")


def _json_for_script(data) -> str:
    """JSON that cannot end the <script> element it sits in."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False, ensure_ascii=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _escape(text: str) -> str:
    return (
        str(text)
        .replace("&", "&amp;")
        .replace("<", "&lt;")
        .replace(">", "&gt;")
        .replace('"', "&quot;")
    )


def render_html(data: dict) -> str:
    """The complete page for `data` (from :func:`build_report_data`); its "other_horizons"
    are packed into their own script element (viewer/horizons.py)."""
    version, packed = plotly_bundle()
    data = dict(data)
    others = data.pop("other_horizons", None) or {}
    title = f"xrlflight report: {data['agent']['method']} agent on {data['reference']['name']}"
    parts = {
        "__TITLE__": _escape(title),
        "__PLOTLY_VERSION__": _escape(version),
        "__XRLFLIGHT_VERSION__": _escape(data["xrlflight_version"]),
        "__STYLE__": _asset("viewer.css"),
        "__APP__": _asset("viewer.js"),
        "__DATA__": _json_for_script(data),
        "__PLOTLY_GZ__": packed,
        "__HORIZONS_GZ__": pack(others) if others else "",
    }
    html = _asset("template.html")
    # One pass, in template order, so no inserted text is scanned for placeholders again.
    out, i = [], 0
    while True:
        hits = [(html.find(key, i), key) for key in parts]
        hits = [(pos, key) for pos, key in hits if pos >= 0]
        if not hits:
            out.append(html[i:])
            break
        pos, key = min(hits)
        out.append(html[i:pos])
        out.append(parts[key])
        i = pos + len(key)
    return "".join(out)


def write_report(
    agent,
    reference: str,
    out: str | Path,
    *,
    flight: Flight | None = None,
    instants_s: Sequence[float] | None = None,
    segments: Sequence[tuple[float, float]] | None = None,
    options: ExplainOptions | None = None,
    verify: bool = True,
    verify_mode: str = "expected",
    continuations: int | None = None,
    horizon_s: float | str | None = "default",
    horizons: Sequence[float | None] | None = None,
    log: Callable[[str], None] | None = None,
) -> ReportResult:
    """Fly (unless `flight` is given), explain every decision and write the HTML report.

    instants_s: the instants to mark (default: the thesis's for a built-in scenario).
    segments: the preset DRX segments (default: ours for a built-in scenario, see
    :data:`PRESET_SEGMENTS_S`). verify: add verified values by simulation, in `verify_mode`
    (default "expected": over `continuations` futures the agent cannot tell apart; the
    verdicts the viewer shows; see `xrlflight.flights.verify`), once per horizon carried.
    horizon_s: the horizon the page opens on ("default": the agent's own); horizons: those it
    carries (default: every one the agent has; viewer/horizons.py). `log`: progress lines.
    """
    plotly_bundle()  # fail early (before the simulation) without plotly
    if horizon_s == "default":
        horizon_s = default_horizon(agent)
    carried = checked_horizons(agent, horizons, horizon_s)  # before the simulation
    if flight is None:
        flight = fly(agent, reference)
    name = flight.reference
    instants_s = marked_instants(name) if instants_s is None else tuple(instants_s)
    segments = preset_segments(name) if segments is None else tuple(segments)
    verification = None
    if verify:
        from xrlflight.flights.verify import DEFAULT_CONTINUATIONS, verify_flight

        verification = {}
        for h in carried:  # each horizon's rollouts once (about 10-15 s a flight on one core)
            if log and len(carried) > 1:
                log(f"{name}: verifying at horizon {horizon_key(h)} ...")
            verification[h] = verify_flight(
                agent, flight, mode=verify_mode,
                continuations=DEFAULT_CONTINUATIONS if continuations is None else continuations,
                horizon_s=h,
            )
    data, instants = build_report_data(
        agent,
        flight,
        reference=reference,
        instants_s=instants_s,
        segments=segments,
        options=options,
        verification=verification,
        horizon_s=horizon_s,
        horizons=carried,
    )
    n_bytes = write_bytes_atomic(Path(out), render_html(data).encode("utf-8"))
    return ReportResult(
        path=Path(out),
        n_bytes=n_bytes,
        flight=flight,
        explain=instants,
        data=data,
        verified=verify,
        n_contradicted=data["n_contradicted"],
    )
