"""Plain-language sentences from RDX, MSX and the equal-reward alarm."""

from __future__ import annotations

from collections.abc import Sequence

from ._validate import as_delta_vector
from .comparison import Comparison


def format_signed(x: float) -> str:
    """A reason's value with its sign: +2.1, -0.4, +12.3, +150, +0.06, +5.0e-04, 0."""
    x = float(x)
    if x == 0:
        return "0"
    a = abs(x)
    if a >= 100:
        return f"{x:+.0f}"
    if a >= 1:
        return f"{x:+.1f}"
    if a >= 1e-3:
        return f"{x:+.2g}"
    return f"{x:+.1e}"


def format_plain(x: float) -> str:
    """A total Q-value, one digit finer than :func:`format_signed`: -12.31, 0, -0.06."""
    x = float(x)
    if x == 0:
        return "0"
    a = abs(x)
    if a >= 100:
        return f"{x:.1f}"
    if a >= 1:
        return f"{x:.2f}"
    if a >= 1e-3:
        return f"{x:.2g}"
    return f"{x:.1e}"


def format_time(t: float) -> str:
    """Seconds with at most two decimals, trailing zeros dropped: 20.6, 20, 20.63."""
    text = f"{float(t):.2f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


def _join(items: Sequence[str]) -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _reasons(idx: Sequence[int], names: Sequence[str], delta) -> str:
    return _join([f"{names[i]} ({format_signed(delta[i])})" for i in idx])


def sentence(
    time_s: float | None,
    chosen: str,
    alternative: str,
    type_names: Sequence[str],
    delta,
    plus: Sequence[int],
    minus: Sequence[int],
    *,
    alarm: bool = False,
    totals: tuple[float, float] | None = None,
    agent: str = "the autopilot",
    uncertain: bool = False,
    uncertainty: float | None = None,
) -> str:
    """One sentence explaining ``chosen`` (a1) over ``alternative`` (a2).

    delta: [C] RDX of a1 over a2; plus/minus: MSX+ / MSX- type indices (as from :func:`msx`);
    totals: optional (Q(s, a1), Q(s, a2)) shown with the alarm and when a1 is not preferred.
    An empty ``plus`` means a1 is not preferred. time_s None drops the "At ... s" opening.
    """
    values = [float(v) for v in as_delta_vector(delta)]
    names = list(type_names)
    if len(names) != len(values):
        raise ValueError(f"{len(names)} type names for {len(values)} reward types")
    for i in (*plus, *minus):
        if not 0 <= int(i) < len(values):
            raise ValueError(f"type index {i} out of range for {len(values)} reward types")
    tot = "" if totals is None else f" (totals {format_plain(totals[0])} and "
    tot += "" if totals is None else f"{format_plain(totals[1])})"

    if alarm:
        verb = "chose" if plus else "would not choose"
        body = (
            f"{agent} {verb} {chosen} over {alternative}, "
            f"but the two actions are worth about the same{tot}"
        )
    elif uncertain:
        within = "" if uncertainty is None else f" (+-{format_plain(uncertainty)})"
        body = (
            f"{agent} {'chose' if sum(values) > 0 else 'would not choose'} {chosen} over "
            f"{alternative}, but the difference ({format_signed(sum(values))}) lies within "
            f"its uncertainty{within}: no reason is stated"
        )
    elif not plus:
        body = (
            f"{agent} would not choose {chosen} over {alternative}: "
            f"{alternative} is worth at least as much{tot}"
        )
    else:
        body = f"{agent} chose {chosen} over {alternative} because of "
        body += _reasons(plus, names, values)
        if minus:
            verb = "outweighs" if len(plus) == 1 else "outweigh"
            body += f", which {verb} {_reasons(minus, names, values)}"
        else:
            body += ", with no reason against it"
    if time_s is None:
        return body[0].upper() + body[1:] + "."
    return f"At {format_time(time_s)} s {body}."


def comparison_sentence(
    c: Comparison,
    time_s: float | None,
    action_names: Sequence[str],
    type_names: Sequence[str],
    *,
    agent: str = "the autopilot",
    horizon: str | None = None,
) -> str:
    """:func:`sentence` for a :class:`Comparison`; action_names is indexed by action.
    horizon: the manoeuvre compared ('1 s'): a1 is then the agent's plan starting with it,
    a2 the manoeuvre of holding a2 for that long."""
    chosen, alternative = action_names[c.a1], action_names[c.a2]
    if horizon is not None:
        chosen = f"its plan (starting with {chosen})"
        alternative = f"holding {alternative} for {horizon}"
    return sentence(
        time_s,
        chosen,
        alternative,
        type_names,
        c.delta,
        c.plus,
        c.minus,
        alarm=c.alarm,
        totals=c.totals,
        agent=agent,
        uncertain=c.uncertain,
        uncertainty=c.uncertainty,
    )
