"""nMAE, control activity and smoothness (xrlflight.flights.control_metrics) against brute-force
definitions, and the steps of references that are not piecewise constant."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_control_metrics import DT, make_flight

from xrlflight.flights import control_metrics as cm

finite = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)


def brute_nmae(theta, ref):
    """mean |ref - theta| over steps 1..n over the range of ref there (1 deg for none)."""
    errors = [abs(r - t) for t, r in zip(theta[1:], ref[1:], strict=True)]
    span = max(ref[1:]) - min(ref[1:])
    return sum(errors) / len(errors) / (span if span >= 1e-9 else 1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=2, max_size=40))
def test_nmae_is_the_brute_force_definition(pairs):
    theta, ref = (list(x) for x in zip(*pairs, strict=True))
    m = cm.control_metrics(make_flight(theta, ref))
    assert m["theta_nmae"] == pytest.approx(brute_nmae(theta, ref), rel=1e-9, abs=1e-12)


def test_nmae_wrong_unit_sign_and_off_by_one():
    ref = [0.0, 0.0, 4.0, 4.0, 4.0]
    theta = [0.0, 1.0, 3.0, 5.0, 4.0]  # errors over steps 1..4: 1, 1, 1, 0 -> 0.75 / 4
    m = cm.control_metrics(make_flight(theta, ref))
    assert m["theta_nmae"] == pytest.approx(0.75 / 4.0)
    # off by one: state 0 (here a 10 deg error) is not counted, the last state is
    m0 = cm.control_metrics(make_flight([10.0, *theta[1:]], ref))
    assert m0["theta_nmae"] == m["theta_nmae"]
    m_last = cm.control_metrics(make_flight([*theta[:-1], 8.0], ref))
    assert m_last["theta_nmae"] == pytest.approx((1 + 1 + 1 + 4) / 4 / 4.0)
    # sign: an error above the reference counts as one below it
    mirrored = [2 * r - t for t, r in zip(theta, ref, strict=True)]
    assert cm.control_metrics(make_flight(mirrored, ref))["theta_nmae"] == pytest.approx(
        m["theta_nmae"])
    # unit: deg over deg; the same flight in rad has the same nMAE where the reference has a
    # range, but the fallback of a hold is 1 deg, not 1 rad
    rad = cm.nmae(np.deg2rad(theta[1:]), np.deg2rad(ref[1:]))[0]
    assert rad == pytest.approx(m["theta_nmae"])
    hold = cm.control_metrics(make_flight([0.0, 3.5, 4.5, 4.0], [4.0] * 4))
    assert hold["theta_nmae"] == pytest.approx((0.5 + 0.5 + 0.0) / 3)  # deg, over 1 deg
    assert hold["theta_nmae_basis"] == "fallback 1 deg"


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0, 1, 2]), min_size=1, max_size=60))
def test_activity_and_second_difference_are_the_brute_force_definitions(actions):
    n = len(actions)
    m = cm.control_metrics(make_flight([0.0] * (n + 1), [0.0] * (n + 1), actions=actions))
    u = [0.0]
    for a in actions:
        u.append(u[-1] + (-0.1, 0.0, 0.1)[a])
    rate = [abs(u[k + 1] - u[k]) / DT for k in range(n)]
    assert m["control_activity_deg_s"] == pytest.approx(sum(rate) / n, abs=1e-12)
    second = [abs(u[k + 1] - 2 * u[k] + u[k - 1]) / DT**2 for k in range(1, n)]
    expected = sum(second) / len(second) if second else 0.0
    assert m["control_second_difference_deg_s2"] == pytest.approx(expected, abs=1e-9)


def test_second_difference_of_held_steady_and_reversing_elevators():
    assert cm.second_difference(np.zeros(10), 0.05) == 0.0
    assert cm.second_difference(np.arange(10) * 0.1, 0.05) == pytest.approx(0.0, abs=1e-9)
    reversing = np.array([0.0, 0.1] * 10)
    assert cm.second_difference(reversing, 0.05) == pytest.approx(0.2 / 0.05**2)  # 80 deg/s^2
    assert cm.second_difference(np.array([0.0, 1.0]), 0.05) == 0.0


def test_a_ramp_or_a_sinusoid_has_no_steps_a_doublet_has_three():
    t = np.arange(41) * DT
    ramp = np.clip(t - 1.0, 0.0, 2.0)
    assert cm.control_metrics(make_flight(ramp, ramp))["steps"] == []
    sine = np.sin(2 * math.pi * t / 2.0)
    assert cm.control_metrics(make_flight(sine, sine))["steps"] == []
    doublet = np.where((t >= 1.0) & (t < 2.0), 2.0, np.where((t >= 2.0) & (t < 3.0), -2.0, 0.0))
    steps = cm.control_metrics(make_flight(doublet, doublet))["steps"]
    assert [(s["from_deg"], s["to_deg"]) for s in steps] == [(0, 2), (2, -2), (-2, 0)]
    # a step right after state 0 and one at the last state still count
    edge = [0.0, 1.0, 1.0, 1.0, 3.0]
    assert [s["to_deg"] for s in cm.control_metrics(make_flight(edge, edge))["steps"]] == [1, 3]
