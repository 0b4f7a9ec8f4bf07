"""n-step returns: the replay's n-step batch against a brute-force reading of the trajectory,
and the n-step TD target."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xrlflight.agents import drdqn, networks, replay


def _fill(capacity, transitions):
    """A buffer holding `transitions` (list of (reward, terminated, episode_end)) in order;
    the observation of row k is k (its write number), the next observation k + 0.5."""
    buf = replay.init_replay(capacity, 1, 1)
    for k, (r, term, end) in enumerate(transitions):
        buf = replay.add(
            buf, jnp.array([float(k)]), k % 3, jnp.array([r]), jnp.array([k + 0.5]), (k + 1) % 3,
            term, episode_end=end,
        )
    return buf


def _brute_force(transitions, capacity, write_k, n, gamma):
    """The n-step transition from write number write_k: read forward in the written order
    (never past the newest write), stop after an episode end."""
    total, m = 0.0, 0
    k = write_k
    while m < n and k < len(transitions):
        r, term, end = transitions[k]
        total += gamma**m * r
        m += 1
        if end:
            break
        k += 1
    last = write_k + m - 1
    return total, m, last, transitions[last][1]


episodes = st.lists(
    st.tuples(st.integers(1, 9), st.booleans()), min_size=1, max_size=6
)  # (length, ends by termination rather than a time limit)


@settings(max_examples=60, deadline=None)
@given(
    eps=episodes,
    capacity=st.integers(3, 20),
    n=st.integers(1, 6),
    gamma=st.sampled_from([0.5, 0.9, 0.99]),
    seed=st.integers(0, 2**16),
)
def test_n_step_batch_matches_the_trajectory(eps, capacity, n, gamma, seed):
    rng = np.random.default_rng(seed)
    transitions = []
    for length, terminates in eps:
        for t in range(length):
            last = t == length - 1
            transitions.append((float(rng.integers(-5, 5)), last and terminates, last))
    buf = _fill(capacity, transitions)
    batch = replay.sample(buf, jax.random.PRNGKey(seed), 32, n_step=n, gamma=gamma)
    written = len(transitions)
    for b in range(32):
        write_k = int(batch["obs"][b, 0])
        assert written - min(written, capacity) <= write_k < written  # a valid row
        total, m, last, term = _brute_force(transitions, capacity, write_k, n, gamma)
        if n == 1:
            assert "discount" not in batch
            np.testing.assert_allclose(float(batch["reward"][b, 0]), transitions[write_k][0])
            continue
        np.testing.assert_allclose(float(batch["reward"][b, 0]), total, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(float(batch["discount"][b]), gamma**m, rtol=1e-5)
        assert float(batch["next_obs"][b, 0]) == last + 0.5
        assert int(batch["next_action"][b]) == (last + 1) % 3
        assert bool(batch["terminated"][b]) == term


def test_n_step_stops_at_the_newest_row_of_a_wrapped_buffer():
    # 7 steps of one running episode in a buffer of 4: rows hold writes 3, 4, 5, 6; the
    # newest (6) has nothing after it, so its 3-step transition is a 1-step one.
    transitions = [(1.0, False, False)] * 7
    buf = _fill(4, transitions)
    got = replay._n_step_batch(buf, jnp.arange(4), 3, 0.5)
    starts = np.asarray(got["obs"][:, 0]).astype(int)
    m = {int(s): float(d) for s, d in zip(starts, np.asarray(got["discount"]), strict=True)}
    assert m == {4: 0.125, 5: 0.25, 6: 0.5, 3: 0.125}


def test_n_step_target_bootstraps_with_gamma_to_the_m():
    cfg = drdqn.AgentConfig(hidden=(4,), n_step=3, gamma=0.9)
    params = drdqn.init_params(jax.random.PRNGKey(0), cfg, 1, 3, 2)
    next_obs = jnp.array([[0.3], [0.7]])
    batch = {
        "next_obs": next_obs,
        "next_action": jnp.array([0, 1]),
        "reward": jnp.array([[1.0, -1.0], [2.0, 0.0]]),
        "terminated": jnp.array([False, True]),
        "discount": jnp.array([0.9**3, 0.9**2]),
    }
    y = drdqn.td_targets(params, batch, cfg)
    q = np.asarray(jax.vmap(lambda o: networks.q_values(params, o))(next_obs))  # [B,A,C]
    a0 = int(q[0].sum(-1).argmax())
    np.testing.assert_allclose(np.asarray(y[0]), [1.0, -1.0] + 0.9**3 * q[0, a0], rtol=1e-5)
    np.testing.assert_allclose(np.asarray(y[1]), [2.0, 0.0], rtol=1e-6)  # terminated


def test_one_step_batches_and_targets_are_unchanged():
    cfg = drdqn.AgentConfig(hidden=(4,), gamma=0.9)
    params = drdqn.init_params(jax.random.PRNGKey(1), cfg, 1, 3, 1)
    batch = {
        "next_obs": jnp.array([[0.2]]),
        "next_action": jnp.array([0]),
        "reward": jnp.array([[1.0]]),
        "terminated": jnp.array([False]),
    }
    y1 = drdqn.td_targets(params, batch, cfg)
    y2 = drdqn.td_targets(params, {**batch, "discount": jnp.array([0.9])}, cfg)
    np.testing.assert_allclose(np.asarray(y1), np.asarray(y2), rtol=1e-6)


def test_n_step_is_validated():
    with pytest.raises(ValueError, match="n_step"):
        drdqn.AgentConfig(n_step=0)
    with pytest.raises(ValueError, match="n_step"):
        replay.sample(replay.init_replay(4, 1, 1), jax.random.PRNGKey(0), 2, n_step=0)
