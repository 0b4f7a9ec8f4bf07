"""A FunctionalEnv is a pytree: its parameters are the data, its spec and functions static."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.envs import registry
from xrlflight.envs.citation import CitationConfig
from xrlflight.envs.pitch_task import ObservationBounds


@pytest.fixture(scope="module")
def env():
    return registry.make_env("citation", CitationConfig(reference="scenario-1"))


def test_the_parameters_are_the_leaves_and_the_rest_is_static(env):
    leaves, tree = jax.tree_util.tree_flatten(env)
    assert len(leaves) == len(jax.tree_util.tree_leaves(env.params))
    back = jax.tree_util.tree_unflatten(tree, leaves)
    assert (back.spec, back.reset, back.step, back.physical, back.sensed) == \
        (env.spec, env.reset, env.step, env.physical, env.sensed)
    assert back.config is None  # the configuration stays on the host
    # one structure for two configurations with one spec: one compilation serves both
    other = registry.make_env("citation", CitationConfig(reference="scenario-1"))
    assert jax.tree_util.tree_structure(other) == tree
    changed = registry.make_env("citation", CitationConfig(reference="scenario-1",
                                                           episode_s=10.0))
    assert jax.tree_util.tree_structure(changed) != tree  # another spec (its length)


def test_an_environment_is_an_argument_of_a_compiled_function(env):
    traces = []

    @jax.jit
    def first_step(e, key):
        traces.append(1)
        state, _ = e.reset(key, e.params)
        _, obs, reward, _, _ = e.step(key, state, jnp.int32(0), e.params)
        return obs, reward

    key = jax.random.PRNGKey(0)
    obs, reward = first_step(env, key)
    state, _ = env.reset(key, env.params)
    _, obs2, reward2, _, _ = env.step(key, state, jnp.int32(0), env.params)
    np.testing.assert_array_equal(obs, obs2)
    np.testing.assert_array_equal(reward, reward2)
    first_step(registry.make_env("citation", CitationConfig(reference="scenario-1")), key)
    assert len(traces) == 1  # the same structure: no second trace


def test_environments_of_one_structure_stack_and_vmap(env):
    # another observation scale: other parameters, the same spec and shapes
    bounds = ObservationBounds(theta_error_deg=(-10.0, 10.0), q_deg_s=(-5.0, 5.0))
    other = registry.make_env("citation", CitationConfig(reference="scenario-1",
                                                         obs_bounds=bounds))
    assert jax.tree_util.tree_structure(other) == jax.tree_util.tree_structure(env)
    stacked = jax.tree_util.tree_map(lambda *x: np.stack(x), env, other)
    assert stacked.spec == env.spec

    def after_a_pull(e):
        key = jax.random.PRNGKey(0)
        state, _ = e.reset(key, e.params)
        for _ in range(5):
            state, obs, _, _, _ = e.step(key, state, jnp.int32(0), e.params)
        return obs

    both = jax.vmap(after_a_pull)(stacked)
    np.testing.assert_allclose(both[0], after_a_pull(env), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(both[1], after_a_pull(other), rtol=1e-6, atol=1e-7)
    assert not np.allclose(both[0], both[1])
