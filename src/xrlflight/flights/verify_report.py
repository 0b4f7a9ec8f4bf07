"""Numbers, lists and figures of a verified flight (`xrlflight verify`).

Comparisons are the greedy action a* against each alternative a at every decision, as in DRX.
An explanation counts as contradicted by the verified values (realised, or expected: see
`xrlflight.flights.verify`; "realised" below stands for either) when either
- the preference itself is wrong: the realised total RDX(a*, a) <= 0, and the predicted
  comparison did not raise the equal-reward alarm (which already says "about the same"); or
- a stated reason is wrong: some type in the predicted MSX+ has a realised RDX <= 0.

Given the flight, the summary also says whether it left the environment's envelope (key
"envelope", `xrlflight.flights.evaluate.envelope_summary`): explanations of decisions after
that point rest on a model outside the range where it is trusted.
"""

from __future__ import annotations

import numpy as np

from xrlflight.explain import THESIS, MSXOptions, comparison_scale, msx_masks, stated_masks
from xrlflight.flights.evaluate import envelope_summary, format_envelope
from xrlflight.flights.manoeuvre_values import horizon_key
from xrlflight.flights.truth_metrics import comparisons, contradiction, truth_metrics
from xrlflight.flights.verify import FlightVerification

__all__ = ["altitude_bands", "altitude_bands_of", "comparisons", "contradiction",
           "format_summary", "summarise", "write_figures"]

SCHEMA = "xrlflight-verify/2"


BAND_ABOVE_M = 35.0  # the width of the band just above the spec's highest altitude limit


def altitude_bands_of(spec) -> tuple[tuple[float, float], ...]:
    """Below the highest altitude limit of the spec (the Citation's 1915 m, where the thesis's
    magnification starts), the 35 m above it, and higher; one band where it has none."""
    tops = [lim.value for lim in spec.limits if lim.series == "h_m"]
    if not tops:
        return ((-np.inf, np.inf),)
    top = float(max(tops))
    return ((-np.inf, top), (top, top + BAND_ABOVE_M), (top + BAND_ABOVE_M, np.inf))


def altitude_bands(v: FlightVerification, h_m: np.ndarray, bands) -> list[dict]:
    """Predicted vs realised Q and RDX per type, by the altitude of the decision (h_m [n]), in
    `bands` ((low, high) pairs in m: `altitude_bands_of(spec)`)."""
    steps, _, d_pred, _ = comparisons(v.predicted, v.greedy)
    _, _, d_real, _ = comparisons(v.realised, v.greedy)
    out = []
    for lo, hi in bands:
        at = (h_m >= lo) & (h_m < hi)
        cmp_at = at[steps]
        item = {
            "h_min_m": None if np.isinf(lo) else lo,
            "h_max_m": None if np.isinf(hi) else hi,
            "decisions": int(at.sum()),
            "per_type": {},
        }
        if at.any():
            for c, name in enumerate(v.q_names):
                p, r = v.predicted[at][..., c], v.realised[at][..., c]
                dp, dr = d_pred[cmp_at, c], d_real[cmp_at, c]
                item["per_type"][name] = {
                    "q_predicted_mean": float(p.mean()),
                    "q_realised_mean": float(r.mean()),
                    "q_predicted_positive_share": float((p > 0).mean()),
                    "rdx_predicted_abs_mean": float(np.abs(dp).mean()),
                    "rdx_realised_abs_mean": float(np.abs(dr).mean()),
                    "rdx_sign_agreement_share": float(
                        (np.sign(np.round(dp, 9)) == np.sign(np.round(dr, 9))).mean()
                    ),
                }
            item["truth"] = _truth(v, at)
        out.append(item)
    return out


def signs_of(v: FlightVerification):
    return v.signs if v.signs is not None else (0.0,) * len(v.q_names)


def _truth(v: FlightVerification, at=None, **options) -> dict:
    """truth_metrics of the decisions `at` (a [n] mask; None: all)."""
    at = np.ones(v.greedy.size, bool) if at is None else at
    return truth_metrics(v.predicted[at], v.realised[at], v.greedy[at], v.q_names,
                         signs_of(v), **options, **confidence_of(v, at))


def confidence_of(v: FlightVerification, at=None) -> dict:
    """The uncertainty masks of `v` (decisions `at`) as truth_metrics' keyword arguments."""
    at = slice(None) if at is None else at
    return {
        "uncertain": None if v.uncertain is None else v.uncertain[at],
        "unresolved": None if v.unresolved is None else v.unresolved[at],
    }


def summarise(
    v: FlightVerification,
    *,
    options: MSXOptions = THESIS,
    max_listed: int = 50,
    flight=None,
) -> dict:
    """The verification summary, MSX chosen under `options` (default: both thesis
    modifications on); with `flight` (the verified Flight) also its "envelope"."""
    pred, real, greedy = v.predicted, v.realised, v.greedy
    names = list(v.q_names)
    steps, alts, d_pred, s_pred = comparisons(pred, greedy)
    _, _, d_real, _ = comparisons(real, greedy)
    s_real = comparison_scale(real[steps], greedy[steps], alts)
    conf = {k: None if m is None else m[steps, alts] for k, m in confidence_of(v).items()}
    m_pred = stated_masks(d_pred, scale=s_pred, options=options, **conf)
    m_real = msx_masks(d_real, scale=s_real, options=options)

    q_err = np.abs(pred - real)  # [n, A, C]
    rdx_err = np.abs(d_pred - d_real)  # [K, C]
    sign_agree = np.sign(np.round(d_pred, 9)) == np.sign(np.round(d_real, 9))
    best_real = real.sum(-1).argmax(-1)
    reasons = [
        contradiction(
            d_pred[k], d_real[k], np.flatnonzero(m_pred.plus[k]), bool(m_pred.alarm[k]), names,
            bool(m_pred.uncertain[k]),
        )
        for k in range(steps.size)
    ]
    wrong = np.array([r is not None for r in reasons])
    listed = []
    for k in np.flatnonzero(wrong)[:max_listed]:
        listed.append(
            {
                "t_s": float(v.t_s[steps[k]]),
                "step": int(steps[k]),
                "action": int(greedy[steps[k]]),
                "vs_action": int(alts[k]),
                "rdx_predicted": d_pred[k].tolist(),
                "rdx_realised": d_real[k].tolist(),
                "msx_plus_predicted": [names[c] for c in np.flatnonzero(m_pred.plus[k])],
                "msx_plus_realised": [names[c] for c in np.flatnonzero(m_real.plus[k])],
                "why": reasons[k],
            }
        )
    per_type = {
        name: {
            "q_abs_error_mean": float(q_err[..., c].mean()),
            "q_abs_error_max": float(q_err[..., c].max()),
            "q_predicted_mean": float(pred[..., c].mean()),
            "q_realised_mean": float(real[..., c].mean()),
            "q_predicted_positive_share": float((pred[..., c] > 0).mean()),
            "rdx_abs_error_mean": float(rdx_err[:, c].mean()),
            "rdx_abs_error_max": float(rdx_err[:, c].max()),
            "rdx_sign_agreement_share": float(sign_agree[:, c].mean()),
        }
        for c, name in enumerate(names)
    }
    out = {
        "schema": SCHEMA,
        "q_names": names,
        "n_decisions": int(pred.shape[0]),
        "n_comparisons": int(steps.size),
        "options": {"equal_reward_alarm": options.equal_reward_alarm,
                    "boundary_rule": options.boundary_rule},
        "per_type": per_type,
        "greedy_is_best_realised_share": float(np.mean(best_real == greedy)),
        "msx_plus_agreement_share": float(np.mean((m_pred.plus == m_real.plus).all(-1))),
        "contradicted_share": float(wrong.mean()),
        "n_contradicted": int(wrong.sum()),
        "contradicted": listed,
        "mode": v.mode,
        "continuations": v.continuations,
        "horizon": horizon_key(v.horizon_s),
        "truth": _truth(v, options=options),
    }
    if v.exact is not None:
        out["continuations_exact_share"] = float(np.mean(v.exact))
    if flight is not None:
        out["envelope"] = envelope_summary(flight)
    return out


def pct(x) -> str:
    return "   -" if x is None else f"{100 * x:5.1f}%"


def _num(x, fmt="+.3f") -> str:
    return "-" if x is None else format(x, fmt)


def format_truth(t: dict, against: str = "realised") -> list[str]:
    """The lines of truth_metrics `t` (a flight, a band or a suite)."""
    if not t.get("comparisons"):
        return [f"  no decisions to judge against {against} values"]
    lines = [
        f"  what the explanations claim, against {against} values ({t['decisions']} "
        f"decisions, {t['comparisons']} comparisons):",
        f"    {'reward type':<16}{'named':>7}{'named sign agrees':>19}{'calibration: slope':>20}"
        f"{'intercept':>11}{'R^2':>7}{'impossible sign':>17}",
    ]
    for name, m in t["per_type"].items():
        cal = m["calibration"]
        lines.append(
            f"    {name:<16}{m['named_comparisons']:>7}{pct(m['named_rdx_sign_agreement']):>19}"
            f"{_num(cal['slope']):>20}{_num(cal['intercept']):>11}"
            f"{_num(cal['r2'], '.2f'):>7}{pct(m['impossible_sign_share']):>17}"
        )
    lines.append(
        f"    greedy action best at {pct(t['greedy_best_share']).strip()} of decisions, at "
        f"{pct(t['greedy_best_share_no_alarm']).strip()} of the {t['no_alarm_decisions']} "
        f"without an equal-reward alarm; explanations contradicted: "
        f"{pct(t['contradicted_share']).strip()}"
    )
    if "stated_decision_share" in t:
        lines.append(
            f"    stated explanations (no alarm, not uncertain): {t['stated_comparisons']} of "
            f"{t['comparisons']} comparisons ({t['uncertain_comparisons']} uncertain), "
            f"{pct(t['stated_decision_share']).strip()} of decisions; among them contradicted "
            f"{pct(t['contradicted_share_stated']).strip()}, greedy best "
            f"{pct(t['greedy_best_share_stated']).strip()}, named sign agrees (worst type) "
            f"{pct(t['named_rdx_sign_agreement_stated_min']).strip()}"
        )
    return lines


def format_summary(s: dict, title: str = "") -> str:
    lines = [title] if title else []
    mode = s.get("mode", "realised")
    if mode == "expected":
        lines.append(
            f"  target: expected values over {s['continuations']} continuations of the "
            "reference the agent could not tell apart "
            f"({100 * s.get('continuations_exact_share', 0):.0f}% of decisions from consistent "
            "training profiles, the rest spliced)"
        )
    else:
        lines.append("  target: realised values of this flight")
    lines.append(
        f"  {s['n_decisions']} decisions, {s['n_comparisons']} comparisons "
        "(greedy action vs each alternative)"
    )
    head = f"  {'reward type':<16}{'|Q err| mean':>13}{'max':>10}{'|RDX err| mean':>16}{'max':>10}"
    lines += [head + f"{'RDX sign agrees':>17}"]
    for name, t in s["per_type"].items():
        lines.append(
            f"  {name:<16}{t['q_abs_error_mean']:>13.4g}{t['q_abs_error_max']:>10.4g}"
            f"{t['rdx_abs_error_mean']:>16.4g}{t['rdx_abs_error_max']:>10.4g}"
            f"{100 * t['rdx_sign_agreement_share']:>16.1f}%"
        )
    word = "expected" if mode == "expected" else "realised"
    lines.append(
        f"  greedy action is the best {word} action at "
        f"{100 * s['greedy_is_best_realised_share']:.1f}% of decisions"
    )
    lines.append(
        f"  MSX+ from predicted values equals MSX+ from {word} values in "
        f"{100 * s['msx_plus_agreement_share']:.1f}% of comparisons"
    )
    lines.append(
        f"  explanations contradicted by {word} values: {s['n_contradicted']} "
        f"({100 * s['contradicted_share']:.1f}%)"
    )
    for item in s["contradicted"][:10]:
        lines.append(f"    t = {item['t_s']:6.2f} s, vs action {item['vs_action']}: {item['why']}")
    if s["n_contradicted"] > 10:
        lines.append(f"    ... {s['n_contradicted'] - 10} more (see --json)")
    if "truth" in s:
        lines += format_truth(s["truth"], mode)
    envelope = s.get("envelope")
    if envelope and envelope["outside_envelope"]:
        lines.append(
            format_envelope(envelope)
            + f"; explanations from {envelope['t_outside_envelope_s']:.2f} s on rest on it"
        )
    for band in s.get("by_altitude", []):
        lo, hi = band["h_min_m"], band["h_max_m"]
        where = (
            f"h < {hi:g} m"
            if lo is None
            else f"h >= {lo:g} m"
            if hi is None
            else f"{lo:g} <= h < {hi:g} m"
        )
        lines.append(f"  decisions at {where}: {band['decisions']}")
        for name, t in band["per_type"].items():
            lines.append(
                f"    {name:<16} Q predicted {t['q_predicted_mean']:+.3g} vs {word} "
                f"{t['q_realised_mean']:+.3g} (predicted > 0 in "
                f"{100 * t['q_predicted_positive_share']:.0f}%); |RDX| predicted "
                f"{t['rdx_predicted_abs_mean']:.3g} vs {word} {t['rdx_realised_abs_mean']:.3g}, "
                f"same sign {100 * t['rdx_sign_agreement_share']:.0f}%"
            )
    return "\n".join(lines)


def write_figures(v: FlightVerification, flight, out_dir) -> list[str]:
    """Predicted vs realised scatter per type; the error over time above the series that the
    environment's limits apply to (from its spec: the Citation's altitude and load factor)."""
    from xrlflight.common.plotting import TOTAL_COLOUR, pyplot, save_figure

    plt = pyplot()
    spec = flight.env.spec
    colours = [spec.colour_of(name, TOTAL_COLOUR) for name in v.q_names]
    paths = []
    c_count = v.predicted.shape[-1]
    fig, axes = plt.subplots(1, c_count, figsize=(4.2 * c_count, 4), squeeze=False)
    for c, ax in enumerate(axes[0]):
        p, r = v.predicted[..., c].ravel(), v.realised[..., c].ravel()
        ax.scatter(r, p, s=4, alpha=0.5, color=colours[c])
        lo, hi = float(min(p.min(), r.min())), float(max(p.max(), r.max()))
        ax.plot([lo, hi], [lo, hi], color="#555555", lw=0.8, ls="--",
                label=f"predicted = {v.mode}")
        ax.set_xlabel(f"{v.mode} Q, {v.q_names[c]} [-]")
        ax.set_ylabel(f"predicted Q, {v.q_names[c]} [-]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    fig.suptitle(f"Predicted vs {v.mode} Q-values, every decision and action ({flight.reference})")
    paths.append(str(save_figure(fig, f"{out_dir}/verify_scatter.png")))

    series = {s.key: s for s in spec.series}
    limited = [k for k in dict.fromkeys(lim.series for lim in spec.limits) if k in series
               and k in flight.physical]
    fig, axes = plt.subplots(1 + len(limited), 1, figsize=(10, 2.7 * (1 + len(limited))),
                             sharex=True, squeeze=False)
    axes = list(axes[:, 0])
    g = v.greedy
    n = np.arange(g.size)
    err = v.predicted[n, g] - v.realised[n, g]  # [n, C] at the chosen action
    for c in range(c_count):
        axes[0].plot(v.t_s, err[:, c], color=colours[c], label=v.q_names[c], lw=1.2)
    axes[0].axhline(0, color="#555555", lw=0.6)
    axes[0].set_ylabel(f"predicted - {v.mode} Q\nat the chosen action [-]")
    axes[0].legend(fontsize=8, ncol=c_count)
    styles = ("--", ":", "-.")
    for ax, key in zip(axes[1:], limited, strict=True):
        s = series[key]
        ax.plot(flight.t_s, flight.physical[key], color="#000000", lw=1.2, label=s.label)
        for i, lim in enumerate(lim for lim in spec.limits if lim.series == key):
            ax.axhline(lim.value, color=spec.colour_of(lim.reward_type, "#D55E00"),
                       ls=styles[i % len(styles)], lw=1, label=f"{lim.label} ({lim.value:g})")
        ax.set_ylabel(f"{s.label} [{s.unit}]")
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("t [s]" if spec.dt_s is not None else "step")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"Q-value error over the flight ({flight.reference})")
    paths.append(str(save_figure(fig, f"{out_dir}/verify_error_over_time.png")))
    return paths
