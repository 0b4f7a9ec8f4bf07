"""The expected verification mode on the JSBSim tasks: the pitch task's continuations of the
reference, drawn on the linearised and on the nonlinear T-37 (both the pitch task's
parameters, `pitch_task.PitchParams`), checked against explicit rollouts; and batched
rollouts split to the environment's `max_batch` without changing a value."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest
from tiny_configs import tracking_agent

from xrlflight.envs import jsbsim_pitch, pitch_task, registry
from xrlflight.envs.references import ReferenceFamily, random_profile
from xrlflight.flights.flight import fly
from xrlflight.flights.jsbsim_transfer import moved_agent
from xrlflight.flights.verify import realised_q, verify_flight

EPISODE_S = 1.5  # 30 decisions: the nonlinear rollouts re-simulate their prefixes
OBSERVE = {"jsbsim-linear": pitch_task.observe, "jsbsim": pitch_task.observe}


@pytest.fixture(scope="module")
def citation_agent(tmp_path_factory):
    """A tracking agent of a 1.5 s family (0.5 s, 2-change preview), trained on the Citation."""
    family = ReferenceFamily(n_profiles=32, n_segments=(2, 4), min_segment_s=0.25,
                             duration_s=EPISODE_S)
    return tracking_agent(tmp_path_factory.mktemp("jsbsim-expected") / "run", EPISODE_S, 2,
                          0.5, family)


def _profile():
    return random_profile(100_007, duration_s=EPISODE_S, n_segments=(3, 4), min_segment_s=0.25)


@pytest.mark.parametrize("target", ["jsbsim-linear", "jsbsim"])
def test_expected_values_on_the_t37_are_the_mean_of_explicit_rollouts(citation_agent, target):
    agent = moved_agent(citation_agent, target)
    flight = fly(agent, _profile())
    n, n_act, k = flight.n_steps, flight.env.num_actions, 3
    states = jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], flight.states)
    cont = registry.entry(target).continuations(agent.config.env_config)(
        flight.env, states, k, seed=2)
    # every continuation starts where the agent saw what it saw in flight
    observe = jax.vmap(jax.vmap(OBSERVE[target], in_axes=(0, None)), in_axes=(0, None))
    obs = np.asarray(observe(cont.states, cont.params))
    np.testing.assert_allclose(obs, np.repeat(flight.obs[:n, None], k, axis=1), atol=1e-6)
    # the expected values: each (decision, draw, action) rolled out, averaged over the draws
    v = verify_flight(agent, flight, mode="expected", continuations=k, seed=2)
    env_k = dataclasses.replace(flight.env, params=cont.params)
    steps = np.repeat(np.arange(n), k * n_act)
    draws = np.tile(np.repeat(np.arange(k), n_act), n)
    actions = np.tile(np.arange(n_act), n * k)
    starts = jax.tree_util.tree_map(lambda a: np.asarray(a)[steps, draws], cont.states)
    every = realised_q(env_k, agent.params, starts, actions, agent.config.agent.gamma,
                       flight.env.max_steps)
    np.testing.assert_allclose(v.realised, every.reshape(n, k, n_act, -1).mean(1),
                               rtol=2e-4, atol=2e-4)
    assert v.mode == "expected" and not np.allclose(v.realised, verify_flight(agent, flight)
                                                    .realised)


def test_rollouts_split_to_the_environments_max_batch(citation_agent):
    agent = moved_agent(citation_agent, "jsbsim-linear")
    flight = fly(agent, _profile())
    n = flight.n_steps
    starts = jax.tree_util.tree_map(lambda a: np.asarray(a)[np.arange(n).repeat(3)],
                                    flight.states)
    actions = np.tile(np.arange(3), n)
    whole = realised_q(flight.env, agent.params, starts, actions, 0.99, flight.env.max_steps)
    small = dataclasses.replace(flight.env, spec=dataclasses.replace(flight.env.spec,
                                                                     max_batch=7))
    for group_by in (None, flight.env.max_steps - np.arange(n).repeat(3)):
        split = realised_q(small, agent.params, starts, actions, 0.99, flight.env.max_steps,
                           group_by=group_by)
        np.testing.assert_allclose(split, whole, rtol=1e-5, atol=1e-6)


def test_the_nonlinear_spec_bounds_its_batch_by_the_live_simulators():
    from xrlflight.envs import jsbsim_sim

    spec = jsbsim_pitch.make_spec(jsbsim_pitch.JSBSimPitchConfig(workers=3))
    assert spec.max_batch == 3 * jsbsim_sim.CACHE_CAPACITY
    assert registry.env_spec("citation").max_batch is None
    with pytest.raises(ValueError, match="max_batch"):
        dataclasses.replace(spec, max_batch=0)
