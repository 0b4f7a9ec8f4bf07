"""The expected verification mode: continuations consistent with what the agent observed,
the value of a decision averaged over them, and its shortcuts checked against brute force."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tiny_configs import tracking_agent

from xrlflight.envs import registry
from xrlflight.envs.citation_continuations import known_until_step, spliced
from xrlflight.envs.references import ReferenceFamily, random_profile
from xrlflight.flights.flight import fly
from xrlflight.flights.verify import realised_q, verify_flight

EPISODE_S = 4.0


@pytest.fixture(scope="module")
def short_agent(tmp_path_factory):
    """A tracking agent on 4 s episodes of a 4 s family (1 s, 2-change preview)."""
    family = ReferenceFamily(n_profiles=64, n_segments=(2, 5), min_segment_s=0.5,
                             duration_s=EPISODE_S)
    return tracking_agent(tmp_path_factory.mktemp("expected") / "run", EPISODE_S, 2, 1.0, family)


def _profile(seed=100_003):
    return random_profile(seed, duration_s=EPISODE_S, n_segments=(4, 5), min_segment_s=0.5)


class _Params:
    def __init__(self, observation, horizon_s=1.0, slots=2, max_steps=80, dt_s=0.05):
        self.observation, self.preview_horizon_s = observation, horizon_s
        self.preview_changes, self.max_steps, self.dt_s = slots, max_steps, dt_s


def test_known_until_step_follows_the_observation():
    changes = np.array([10, 14, 16, 60, 81])  # 81: padding past the end
    steps = np.array([0, 5, 12, 50, 70])
    np.testing.assert_array_equal(known_until_step(steps, changes, _Params("thesis")), steps)
    # 20-step preview, 2 slots: at 0 it sees 10 and 14 (slots full: known to 14); at 5 the
    # same; at 12 it sees 14 and 16 (full); at 50 it sees 60 only (known 70); at 70 the end.
    got = known_until_step(steps, changes, _Params("tracking"))
    np.testing.assert_array_equal(got, [14, 14, 16, 70, 80])


@settings(max_examples=100, deadline=None)
@given(
    actual=st.lists(st.sampled_from([-1.0, 0.0, 2.0]), min_size=2, max_size=30),
    draw=st.lists(st.sampled_from([-3.0, 0.0, 4.0]), min_size=2, max_size=30),
    data=st.data(),
)
def test_spliced_is_the_flown_past_then_the_draws_future(actual, draw, data):
    n = min(len(actual), len(draw))
    actual, draw = np.array(actual[:n]), np.array(draw[:n])
    known = data.draw(st.integers(0, n - 1))
    got = spliced(actual, draw, known)
    # brute force: the first step after `known` where the draw changes value
    first = next((s for s in range(known + 1, n) if draw[s] != draw[s - 1]), None)
    for s in range(n):
        if s <= known:
            want = actual[s]
        elif first is None or s < first:
            want = actual[known]
        else:
            want = draw[s]
        assert got[s] == want


def test_continuations_look_like_the_flight_to_the_agent(short_agent):
    flight = fly(short_agent, _profile())
    entry = registry.entry(short_agent.config.env)
    n = flight.n_steps
    states = jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], flight.states)
    cont = entry.continuations(short_agent.config.env_config)(flight.env, states, 8, seed=3)
    observe = jax.vmap(jax.vmap(_observe, in_axes=(0, None)),
                       in_axes=(0, None))
    obs = np.asarray(observe(cont.states, cont.params))
    np.testing.assert_allclose(obs, np.repeat(flight.obs[:n, None], 8, axis=1), atol=1e-6)
    assert cont.draw_id.shape == (n, 8)
    # after the last step the agent sees to the end, every draw is the flight's own future
    assert (np.unique(cont.draw_id[-1]).size == 1) and not cont.exact.any()


def _observe(state, params):
    from xrlflight.envs.citation import observe

    return observe(state, params)


def test_expected_values_are_the_mean_of_brute_force_rollouts(short_agent):
    flight = fly(short_agent, _profile())
    k = 4
    v = verify_flight(short_agent, flight, mode="expected", continuations=k, seed=1)
    entry = registry.entry(short_agent.config.env)
    n, n_act = flight.n_steps, flight.env.num_actions
    states = jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], flight.states)
    cont = entry.continuations(short_agent.config.env_config)(flight.env, states, k, seed=1)
    env_k = flight.env.__class__(**{**flight.env.__dict__, "params": cont.params})
    steps = np.repeat(np.arange(n), k * n_act)
    draws = np.tile(np.repeat(np.arange(k), n_act), n)
    actions = np.tile(np.arange(n_act), n * k)
    starts = jax.tree_util.tree_map(lambda a: np.asarray(a)[steps, draws], cont.states)
    every = realised_q(env_k, short_agent.params, starts, actions, 0.99, flight.env.max_steps)
    want = every.reshape(n, k, n_act, -1).mean(1)
    np.testing.assert_allclose(v.realised, want, rtol=2e-4, atol=2e-4)
    assert v.mode == "expected" and v.continuations == k


def test_expected_equals_realised_where_every_draw_is_the_flight(short_agent):
    # One continuation per decision that is the flight's own reference: a training set of
    # just the flown profile.
    import dataclasses

    profile = _profile()
    agent = dataclasses.replace(
        short_agent,
        config=dataclasses.replace(
            short_agent.config,
            env_config=dataclasses.replace(short_agent.config.env_config, reference=profile),
        ),
    )
    flight = fly(agent, profile)
    e = verify_flight(agent, flight, mode="expected", continuations=3)
    r = verify_flight(agent, flight)
    assert e.exact.all()
    np.testing.assert_allclose(e.realised, r.realised, rtol=1e-4, atol=1e-5)


def test_bad_mode_and_count_are_refused(short_agent):
    flight = fly(short_agent, _profile())
    with pytest.raises(ValueError, match="mode"):
        verify_flight(short_agent, flight, mode="imagined")
    with pytest.raises(ValueError, match="continuations"):
        verify_flight(short_agent, flight, mode="expected", continuations=0)
