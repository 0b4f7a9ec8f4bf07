"""Tabular drQ and drSARSA: update semantics on tiny worlds, convergence on CliffWorld."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.agents.tabular import (
    TabularConfig,
    epsilon_at,
    epsilon_greedy,
    greedy_actions,
    train_drq,
    train_drsarsa,
    train_tabular,
)
from xrlflight.envs import cliffworld as cw
from xrlflight.envs.cliffworld_exact import exact_policy, exact_q
from xrlflight.envs.core import FunctionalEnv
from xrlflight.envs.spec import EnvSpec, RewardType

WHITE = np.array([cw.cell_to_index(*c) for c in cw.WHITE_CELLS])


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class _Tick:
    t: jax.Array


def _one_state_reset(key, params):
    return _Tick(t=jnp.int32(0)), jnp.ones(1, jnp.float32)


def _one_state_step(key, state, action, params):
    """Action 0 pays [1, 2], action 1 pays [0, 0]; every step ends the episode.

    params: True -> the end is a termination, False -> a time-limit truncation.
    """
    reward = jnp.where(action == 0, jnp.array([1.0, 2.0]), jnp.zeros(2))
    return _Tick(t=state.t + 1), jnp.ones(1, jnp.float32), reward, params, ~params


def one_state_env(terminal: bool) -> FunctionalEnv:
    spec = EnvSpec(
        name="one-state", title="one state, two actions", action_names=("a0", "a1"),
        obs_names=("s",), reward_types=(RewardType("a", "#000000", 0, 4),
                                        RewardType("b", "#000000", 0, 4)),
        max_steps=1, fixed_length=not terminal,
    )
    return FunctionalEnv(
        spec=spec, reset=_one_state_reset, step=_one_state_step,
        physical=lambda state, params: {}, params=jnp.bool_(terminal),
    )


UNIFORM = dict(epsilon_start=1.0, epsilon_end=1.0, epsilon_decay_episodes=0)
TINY_STEPS = 40_000  # one length for every tiny run, so they share one compiled loop


@pytest.mark.parametrize("algorithm", ["drq", "drsarsa"])
def test_termination_does_not_bootstrap(algorithm):
    cfg = TabularConfig(algorithm, num_steps=TINY_STEPS, gamma=0.5, learning_rate=1.0, **UNIFORM)
    result = train_tabular(one_state_env(terminal=True), cfg)
    np.testing.assert_allclose(result.q[:, 0, 0], [1.0, 2.0], atol=1e-6)
    np.testing.assert_allclose(result.q[:, 0, 1], [0.0, 0.0], atol=1e-6)
    assert result.num_episodes == TINY_STEPS
    np.testing.assert_allclose(result.episode_returns(), result.step_rewards)


def test_truncation_bootstraps_drq():
    # q0 = r0 + 0.5 * q0 -> [2, 4]; q1 = 0 + 0.5 * q0 -> [1, 2].
    cfg = TabularConfig("drq", num_steps=TINY_STEPS, gamma=0.5, learning_rate=1.0, **UNIFORM)
    result = train_tabular(one_state_env(terminal=False), cfg)
    np.testing.assert_allclose(result.q[:, 0], [[2.0, 1.0], [4.0, 2.0]], atol=1e-5)


def test_truncation_bootstraps_drsarsa_on_the_behaviour_action():
    # Uniform behaviour: q_a = r_a + 0.5 * mean(q) -> q0 = [1.5, 3], q1 = [0.5, 1].
    cfg = TabularConfig("drsarsa", num_steps=TINY_STEPS, gamma=0.5, learning_rate=1.0,
                        lr_decay_power=0.7, **UNIFORM)
    result = train_tabular(one_state_env(terminal=False), cfg)
    np.testing.assert_allclose(result.q[:, 0], [[1.5, 0.5], [3.0, 1.0]], atol=0.05)


def test_config_validation():
    for bad in (dict(algorithm="dqn"), dict(num_steps=0), dict(gamma=1.5),
                dict(learning_rate=0.0), dict(lr_decay_power=-1.0), dict(epsilon_end=2.0),
                dict(epsilon_decay_episodes=-1)):
        with pytest.raises(ValueError):
            TabularConfig(**bad)


def test_epsilon_schedule():
    cfg = TabularConfig(epsilon_start=0.9, epsilon_end=0.1, epsilon_decay_episodes=1250)
    np.testing.assert_allclose([float(epsilon_at(e, cfg)) for e in (0, 625, 1250, 5000)],
                               [0.9, 0.5, 0.1, 0.1], atol=1e-6)
    assert float(epsilon_at(3, TabularConfig(epsilon_decay_episodes=0))) == pytest.approx(0.1)


def test_greedy_and_epsilon_greedy():
    q = jnp.zeros((2, 3, 4)).at[0, 1, 2].set(1.0).at[1, 1, 3].set(0.5)
    np.testing.assert_array_equal(greedy_actions(q), [0, 2, 0])  # ties -> lowest index
    keys = jax.random.split(jax.random.key(0), 64)
    choose = jax.jit(jax.vmap(epsilon_greedy, in_axes=(0, None, None, None)))
    assert np.all(np.asarray(choose(keys, q, 1, 0.0)) == 2)
    uniform = choose(keys, q, 1, 1.0)
    assert set(np.asarray(uniform).tolist()) == {0, 1, 2, 3}


# ---- CliffWorld -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def env():
    return cw.make_cliffworld()


@pytest.fixture(scope="module")
def exact():
    """Exact Q_c at gamma 0.99 as [C, S, A], and the optimal action per white cell."""
    q = exact_q(0.99).reshape(20, 4, 6).transpose(2, 0, 1)
    return q, exact_policy(0.99).reshape(-1)[WHITE]


def test_drq_converges_to_the_exact_decomposed_values(env, exact):
    # Off-policy: a uniform behaviour policy with alpha = 1 on a deterministic world.
    result = train_drq(env, seed=0, learning_rate=1.0, **UNIFORM)  # 50k steps
    q_exact, _ = exact
    assert np.abs(result.q[:, WHITE] - q_exact[:, WHITE]).max() < 1e-3


def test_drq_default_epsilon_greedy_learns_the_optimal_policy(env, exact):
    result = train_drq(env, seed=1)  # defaults: eps 0.9 -> 0.1 over 1250 episodes, lr 0.1
    np.testing.assert_array_equal(result.greedy_policy()[WHITE], exact[1])
    assert result.episode_returns()[-200:].mean() > 0.0


def test_training_is_deterministic_for_a_seed(env):
    a, b, c = train_drq(env, seed=3), train_drq(env, seed=3), train_drq(env, seed=4)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.step_rewards, b.step_rewards)
    assert not np.array_equal(a.step_rewards, c.step_rewards)


def test_drsarsa_with_decaying_epsilon(env, exact):
    # GLIE: epsilon 0.1 -> 0 over 70k of the ~80k episodes. The greedy actions' values become
    # exact; the others keep values learnt under exploration (on-policy), here within 2.5 in
    # total (per type within 5).
    result = train_drsarsa(env, seed=0, num_steps=300_000, learning_rate=0.1,
                           epsilon_start=0.1, epsilon_end=0.0, epsilon_decay_episodes=70_000)
    q_exact, policy = exact
    np.testing.assert_array_equal(result.greedy_policy()[WHITE], policy)
    on_policy = result.q[:, WHITE, policy] - q_exact[:, WHITE, policy]
    assert np.abs(on_policy).max() < 1e-3
    totals = result.q[:, WHITE].sum(0) - q_exact[:, WHITE].sum(0)
    assert np.abs(totals).max() < 2.5
    assert np.abs(result.q[:, WHITE] - q_exact[:, WHITE]).max() < 5.0
