"""How far a flight's explanations hold: predicted against verified Q-values, as numbers.

Inputs are arrays of one or many flights' decisions (concatenate flights to judge a suite):
predicted and verified (realised or expected) Q [n, A, C], the greedy action [n], and each
reward type's sign bound (-1: never positive, +1: never negative, 0: either; from the
environment spec). Comparisons are the greedy action a* against every alternative a, as in DRX
and `xrlflight verify`. The metrics judge what an explanation claims:

- contradicted_share: comparisons whose explanation the verified values contradict
  (`xrlflight.flights.verify_report.contradiction`: the preference is wrong without an
  equal-reward alarm, or a type in MSX+ does not support it);
- named_rdx_sign_agreement: per type, among the comparisons whose predicted MSX+ or MSX-
  names that type, the share where the predicted RDX of the type has the sign of the verified
  one (a named type is a stated reason: its sign is the claim);
- calibration: per type, the least-squares line verified = intercept + slope * predicted
  over every (decision, action), and its R^2 (1, 0, 1 for values that match);
- impossible_sign_share: per type with a sign bound, the share of predicted Q-values of the
  forbidden sign (a penalty type predicted positive);
- greedy_best_share and greedy_best_share_no_alarm: the share of decisions where the greedy
  action has the largest verified total, over all decisions and over the decisions none of
  whose comparisons raises the equal-reward alarm;
- the stated metrics (explanations of manoeuvres, flights/manoeuvre_values.py): a comparison
  is stated when it raises neither the alarm nor the agent's uncertainty, a decision when all
  its comparisons are; stated_decision_share, contradicted_share_stated (among stated
  comparisons), named_rdx_sign_agreement_stated (per type, among stated comparisons naming
  it) and greedy_best_share_stated (among stated decisions).
"""

from __future__ import annotations

import numpy as np

from xrlflight.explain import THESIS, MSXOptions, comparison_scale, stated_masks

SIGN_DECIMALS = 9  # signs of values within 1e-9 of zero count as zero (as in the verify summary)


def comparisons(q: np.ndarray, greedy: np.ndarray):
    """(steps, alternatives, delta [K, C], scale [K]) for greedy vs every other action."""
    n, n_act, _ = q.shape
    steps = np.repeat(np.arange(n), n_act - 1)
    alts = np.array([[a for a in range(n_act) if a != g] for g in greedy]).reshape(-1)
    chosen = greedy[steps]
    delta = q[steps, chosen] - q[steps, alts]
    scale = comparison_scale(q[steps], chosen, alts)
    return steps, alts, delta, scale


def contradiction(
    rdx_predicted, rdx_realised, msx_plus_predicted, alarm_predicted: bool, names,
    uncertain: bool = False,
) -> str | None:
    """Why verified values contradict one comparison's explanation, or None (module doc).

    The preference is wrong when the predicted total favours the chosen action and the
    realised one does not, or (a manoeuvre the agent believes beats its own plan) the reverse.
    An uncertain comparison (within the agent's uncertainty) claims nothing to contradict.
    """
    if uncertain:
        return None
    why = []
    pred_total, real_total = float(np.sum(rdx_predicted)), float(np.sum(rdx_realised))
    if not alarm_predicted and pred_total >= 0 and real_total <= 0:
        why.append("the realised values prefer the alternative")
    elif not alarm_predicted and pred_total < 0 and real_total >= 0:
        why.append("the agent prefers the alternative, the realised values its choice")
    bad = [names[int(c)] for c in msx_plus_predicted if rdx_realised[int(c)] <= 0]
    if bad:
        why.append(f"MSX+ names {', '.join(bad)}, which realised values do not support")
    return "; ".join(why) or None


def _sign(x):
    return np.sign(np.round(x, SIGN_DECIMALS))


def calibration(predicted: np.ndarray, verified: np.ndarray) -> dict:
    """verified = intercept + slope * predicted by least squares, and R^2 of that line."""
    p, v = np.asarray(predicted, float).ravel(), np.asarray(verified, float).ravel()
    var_p = float(np.var(p))
    if p.size < 2 or var_p == 0.0:
        return {"slope": None, "intercept": None, "r2": None, "n": int(p.size)}
    slope = float(np.mean((p - p.mean()) * (v - v.mean())) / var_p)
    intercept = float(v.mean() - slope * p.mean())
    resid = v - (intercept + slope * p)
    ss_tot = float(np.sum((v - v.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / ss_tot if ss_tot > 0 else None
    return {"slope": slope, "intercept": intercept, "r2": r2, "n": int(p.size)}


def truth_metrics(
    predicted: np.ndarray,
    verified: np.ndarray,
    greedy: np.ndarray,
    names,
    signs,
    *,
    options: MSXOptions = THESIS,
    uncertain=None,
    unresolved=None,
) -> dict:
    """The metrics of the module doc for decisions [n] (any subset of a flight or a suite),
    with MSX chosen under `options` (default: both thesis modifications on).

    uncertain [n, A] and unresolved [n, A, C] (flights/manoeuvre_values.py): comparisons and
    types within the agent's uncertainty; MSX never names an unresolved type, and the
    "stated" metrics count only comparisons without the alarm and without uncertainty.
    """
    names = list(names)
    n = int(predicted.shape[0])
    out: dict = {"decisions": n, "comparisons": 0}
    if n == 0:
        return out
    steps, alts, d_pred, s_pred = comparisons(predicted, greedy)
    _, _, d_real, _ = comparisons(verified, greedy)
    m_pred = stated_masks(
        d_pred, scale=s_pred, options=options,
        uncertain=None if uncertain is None else np.asarray(uncertain)[steps, alts],
        unresolved=None if unresolved is None else np.asarray(unresolved)[steps, alts],
    )
    wrong = np.array([
        contradiction(d_pred[k], d_real[k], np.flatnonzero(m_pred.plus[k]),
                      bool(m_pred.alarm[k]), names, bool(m_pred.uncertain[k])) is not None
        for k in range(steps.size)
    ])
    agree = _sign(d_pred) == _sign(d_real)  # [K, C]
    named = m_pred.plus | m_pred.minus
    stated = m_pred.stated
    named_stated = named & stated[:, None]
    per_type = {}
    for c, name in enumerate(names):
        sign = float(signs[c])
        forbidden = (predicted[..., c] > 0) if sign < 0 else (predicted[..., c] < 0)
        per_type[name] = {
            "named_comparisons": int(named[:, c].sum()),
            "named_rdx_sign_agreement": (
                float(agree[named[:, c], c].mean()) if named[:, c].any() else None
            ),
            "named_stated_comparisons": int(named_stated[:, c].sum()),
            "named_rdx_sign_agreement_stated": (
                float(agree[named_stated[:, c], c].mean()) if named_stated[:, c].any() else None
            ),
            "rdx_sign_agreement": float(agree[:, c].mean()),
            "calibration": calibration(predicted[..., c], verified[..., c]),
            "impossible_sign_share": float(forbidden.mean()) if sign != 0 else None,
            "q_predicted_mean": float(predicted[..., c].mean()),
            "q_verified_mean": float(verified[..., c].mean()),
        }
    alarmed = np.zeros(n, bool)
    np.logical_or.at(alarmed, steps, m_pred.alarm)
    unstated = np.zeros(n, bool)
    np.logical_or.at(unstated, steps, ~stated)
    best = verified.sum(-1).argmax(-1) == greedy
    bounded = [t["impossible_sign_share"] for t in per_type.values()
               if t["impossible_sign_share"] is not None]
    named_shares = [t["named_rdx_sign_agreement"] for t in per_type.values()
                    if t["named_rdx_sign_agreement"] is not None]
    named_stated_shares = [t["named_rdx_sign_agreement_stated"] for t in per_type.values()
                           if t["named_rdx_sign_agreement_stated"] is not None]
    share = lambda mask, of: float(mask[of].mean()) if of.any() else None  # noqa: E731
    out.update({
        "stated_comparisons": int(stated.sum()),
        "uncertain_comparisons": int(m_pred.uncertain.sum()),
        "stated_decisions": int((~unstated).sum()),
        "stated_decision_share": float((~unstated).mean()),
        "contradicted_share_stated": share(wrong, stated),
        "named_rdx_sign_agreement_stated_min": (
            min(named_stated_shares) if named_stated_shares else None
        ),
        "greedy_best_share_stated": share(best, ~unstated),
        "comparisons": int(steps.size),
        "contradicted_share": float(wrong.mean()),
        "per_type": per_type,
        "named_rdx_sign_agreement_min": min(named_shares) if named_shares else None,
        "impossible_sign_share": float(np.mean(bounded)) if bounded else 0.0,
        "greedy_best_share": float(best.mean()),
        "no_alarm_decisions": int((~alarmed).sum()),
        "greedy_best_share_no_alarm": float(best[~alarmed].mean()) if (~alarmed).any() else None,
    })
    return out
