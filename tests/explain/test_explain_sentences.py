"""Plain-language sentences from RDX, MSX and the alarm."""

import pytest
from explain_cliffworld import ACTIONS, TYPES, A, cliffworld_q_values

from xrlflight.explain import comparison_sentence, explain_comparison, format_signed, msx, sentence
from xrlflight.explain.sentences import format_plain, format_time

NAMES = ["theta tracking", "load factor", "altitude"]


def _say(delta, t=20.6, **kw):
    plus, minus = msx(delta)
    return sentence(t, "-0.1 deg", "0 deg", NAMES, delta, plus, minus, **kw)


def test_one_reason_for_one_against():
    assert _say([-0.4, 0.0, 2.1]) == (
        "At 20.6 s the autopilot chose -0.1 deg over 0 deg because of altitude (+2.1), "
        "which outweighs theta tracking (-0.4)."
    )


def test_two_reasons_for():
    assert _say([-2.3, 0.3, 2.1]) == (
        "At 20.6 s the autopilot chose -0.1 deg over 0 deg because of altitude (+2.1) and "
        "load factor (+0.3), which outweigh theta tracking (-2.3)."
    )


def test_three_reasons_and_two_against():
    names = ["a", "b", "c", "d", "e"]
    delta = [3.0, 2.0, 1.5, -3.0, -2.0]
    plus, minus = msx(delta)
    assert plus == (0, 1, 2) and minus == (3, 4)
    assert sentence(1, "x", "y", names, delta, plus, minus) == (
        "At 1 s the autopilot chose x over y because of a (+3.0), b (+2.0) and c (+1.5), "
        "which outweigh d (-3.0) and e (-2.0)."
    )


def test_no_reason_against():
    assert _say([0.5, 0.0, 2.1]) == (
        "At 20.6 s the autopilot chose -0.1 deg over 0 deg because of altitude (+2.1), "
        "with no reason against it."
    )


def test_not_preferred():
    assert _say([-1.0, 0.0, 0.5], totals=(-1.5, -1.0)) == (
        "At 20.6 s the autopilot would not choose -0.1 deg over 0 deg: 0 deg is worth at least "
        "as much (totals -1.50 and -1.00)."
    )
    assert _say([0.0, 0.0, 0.0]).endswith("0 deg is worth at least as much.")


def test_alarm():
    assert _say([-0.4, 0.0, 0.41], alarm=True, totals=(-12.31, -12.32)) == (
        "At 20.6 s the autopilot chose -0.1 deg over 0 deg, but the two actions are worth "
        "about the same (totals -12.31 and -12.32)."
    )
    assert _say([-0.41, 0.0, 0.4], alarm=True) == (
        "At 20.6 s the autopilot would not choose -0.1 deg over 0 deg, but the two actions are "
        "worth about the same."
    )


def test_without_time_and_other_agent():
    plus, minus = msx([-0.4, 0.0, 2.1])
    text = sentence(None, "up", "down", NAMES, [-0.4, 0.0, 2.1], plus, minus, agent="the agent")
    assert text.startswith("The agent chose up over down because of altitude (+2.1)")


def test_cliffworld_comparison_sentence():
    c = explain_comparison(cliffworld_q_values((1, 2)), A["Down"], A["Right"])
    assert comparison_sentence(c, None, ACTIONS, TYPES, agent="the agent") == (
        "The agent chose Down over Right, but the two actions are worth about the same "
        "(totals 0 and -0.06)."
    )
    c = explain_comparison(cliffworld_q_values((0, 0)), A["Down"], A["Right"])
    assert comparison_sentence(c, 3, ACTIONS, TYPES, agent="the agent") == (
        "At 3 s the agent chose Down over Right because of treasure (+14.0), which outweighs "
        "time (-7.6)."
    )


@pytest.mark.parametrize(
    ("x", "text"),
    [
        (2.1, "+2.1"), (-0.4, "-0.4"), (12.34, "+12.3"), (150.4, "+150"), (-0.0596, "-0.06"),
        (0.123, "+0.12"), (5e-4, "+5.0e-04"), (0.0, "0"), (-0.0, "0"), (1.0, "+1.0"),
    ],
)  # fmt: skip
def test_format_signed(x, text):
    assert format_signed(x) == text


def test_format_plain_and_time():
    assert [format_plain(x) for x in (-12.314, 0.0, -0.0596, 250.04)] == [
        "-12.31", "0", "-0.06", "250.0"
    ]  # fmt: skip
    assert [format_time(t) for t in (20.6, 20.0, 20.634, 0.0)] == ["20.6", "20", "20.63", "0"]


def test_bad_sentence_input():
    with pytest.raises(ValueError, match="type names"):
        sentence(1, "a", "b", ["x"], [1.0, 2.0], (1,), ())
    with pytest.raises(ValueError, match="out of range"):
        sentence(1, "a", "b", ["x", "y"], [1.0, 2.0], (2,), ())
    with pytest.raises(ValueError, match="NaN"):
        sentence(1, "a", "b", ["x", "y"], [1.0, float("nan")], (0,), ())


def test_the_sentences_name_an_autopilot_only_where_an_aircraft_flies():
    import numpy as np

    from xrlflight.envs import registry
    from xrlflight.reports.explain_report import agent_noun, explain_instant

    assert agent_noun(registry.env_spec("citation")) == "the autopilot"
    assert agent_noun(registry.env_spec("cliffworld")) == "the agent"
    q = np.array([[-1.0, -0.5], [-3.0, -0.5]])  # action 0 better on the first type
    report = explain_instant(q, 1.0, 1.0, 20, {}, ("a", "b"), ("left", "right"),
                             decider="the agent")
    sentence = report["comparisons"][0]["sentence"]
    assert sentence.startswith("At 1") and " the agent chose left over right" in sentence
