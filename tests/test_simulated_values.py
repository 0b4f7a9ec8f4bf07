"""flights.verify.simulated_values: the simulated values at any hold, without learned heads."""

import numpy as np
import pytest
from tiny_configs import tracking_agent

from xrlflight.envs.references import ReferenceFamily
from xrlflight.flights.flight import fly
from xrlflight.flights.verify import simulated_values, verify_flight


@pytest.fixture(scope="module")
def flight_of(tmp_path_factory):
    family = ReferenceFamily(n_profiles=4, duration_s=3.0, min_segment_s=1.0, n_segments=(1, 2))
    agent = tracking_agent(tmp_path_factory.mktemp("sim") / "run", 3.0, 2, 3.0, family)
    return agent, fly(agent, "scenario-1")


def test_a_hold_of_one_step_is_the_one_step_verification(flight_of):
    agent, flight = flight_of
    for mode in ("realised", "expected"):
        one = verify_flight(agent, flight, mode=mode, continuations=3, seed=1)
        sim = simulated_values(agent, flight, mode=mode, continuations=3, seed=1)
        np.testing.assert_array_equal(sim.realised, one.realised)
        np.testing.assert_array_equal(sim.greedy, one.greedy)


def test_the_plan_does_not_depend_on_the_hold_and_the_alternatives_do(flight_of):
    agent, flight = flight_of
    one = simulated_values(agent, flight, mode="realised", hold_steps=1)
    held = simulated_values(agent, flight, mode="realised", hold_steps=10)
    rows = np.arange(flight.n_steps)
    np.testing.assert_array_equal(held.realised[rows, held.greedy], one.realised[rows, one.greedy])
    others = np.ones(one.realised.shape[:2], bool)
    others[rows, one.greedy] = False
    assert not np.allclose(held.realised[others], one.realised[others])


@pytest.mark.parametrize("kwargs, words", [
    ({"hold_steps": 0}, "hold_steps"),
    ({"hold_steps": 10_000}, "hold_steps"),
    ({"continuations": 0}, "continuations"),
    ({"mode": "both"}, "mode"),
])
def test_bad_requests_are_refused(flight_of, kwargs, words):
    agent, flight = flight_of
    with pytest.raises(ValueError, match=words):
        simulated_values(agent, flight, **kwargs)
