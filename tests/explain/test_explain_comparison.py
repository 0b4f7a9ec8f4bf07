"""explain_comparison: the CLI/viewer entry point with both modifications on by default."""

import dataclasses
import json

import jax.numpy as jnp
import numpy as np
import pytest
from explain_cliffworld import A, T, cliffworld_q_values

from xrlflight.explain import Comparison, explain_comparison


def test_cliffworld_1_2_down_vs_right():
    c = explain_comparison(cliffworld_q_values((1, 2)), A["Down"], A["Right"])
    assert isinstance(c, Comparison)
    assert c.alarm and c.preferred
    assert c.plus == (T["gold"], T["time"]) and c.minus == (T["cliff"], T["coin"])
    assert c.totals[0] == 0.0 and c.totals[1] == pytest.approx(-0.0596)
    assert c.boundary_added is None
    assert c.scale == pytest.approx((20 + 7.9004) / 2)


def test_cliffworld_0_2_right_vs_down_with_estimation_error():
    q = cliffworld_q_values((0, 2))
    q[A["Down"], T["cliff"]] = -9.95
    q[A["Down"], T["gold"]] = 9.86
    on = explain_comparison(q, A["Right"], A["Down"])
    assert on.plus == (T["cliff"], T["coin"]) and on.boundary_added == T["coin"]
    assert not on.alarm
    assert on.disadvantage == pytest.approx(9.86) and on.just_insufficient == 0.0
    off = explain_comparison(q, A["Right"], A["Down"], equal_reward_alarm=False,
                             boundary_rule=False)  # fmt: skip
    assert off.plus == (T["cliff"],) and off.minus == (T["gold"],)


def test_to_dict_is_json_ready_and_frozen():
    c = explain_comparison(jnp.asarray(cliffworld_q_values((0, 0))), 1, 3)
    d = c.to_dict()
    text = json.dumps(d)
    assert json.loads(text) == d
    assert set(d) == {f.name for f in dataclasses.fields(Comparison)}
    assert isinstance(d["delta"], list) and all(type(x) is float for x in d["delta"])
    assert all(type(i) is int for i in d["plus"] + d["minus"])
    assert type(d["alarm"]) is bool and type(d["a1"]) is int
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.alarm = True  # type: ignore[misc]


def test_not_preferred_and_same_action():
    q = np.array([[1.0, 0.0], [3.0, -1.0]])
    c = explain_comparison(q, 0, 1)  # 1 < 2: a1 is worse
    assert not c.preferred and c.plus == () and c.minus == () and not c.alarm
    same = explain_comparison(q, 1, 1)
    assert same.alarm and not same.preferred and same.delta == (0.0, 0.0)


def test_bad_input():
    with pytest.raises(ValueError, match="one state"):
        explain_comparison(np.zeros((2, 2, 2)), 0, 1)
    with pytest.raises(ValueError, match="out of range"):
        explain_comparison(np.zeros((2, 2)), 0, 2)
    with pytest.raises(ValueError, match="inf"):
        explain_comparison(np.array([[np.inf, 0.0], [0.0, 0.0]]), 0, 1)
