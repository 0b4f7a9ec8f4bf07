"""CliffWorld: the functional core against a hand-written model, and its Gymnasium face."""

from __future__ import annotations

import warnings

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from xrlflight.envs import cliffworld as cw
from xrlflight.envs import gym as xg

NAMES = ("cliff", "coin", "gold", "monster", "time", "treasure")
# The layout as SPEC section 6 writes it: cell -> {type: reward}.
GREY = {
    (0, 4): {"coin": 4},
    (1, 4): {"monster": -20},
    (2, 1): {"cliff": -10},
    (2, 2): {"cliff": -10, "gold": 10},
    (2, 3): {"cliff": -10},
    (2, 4): {"treasure": 15},
}
MOVES = {0: (-1, 0), 1: (1, 0), 2: (0, -1), 3: (0, 1)}


def reference_step(cell, action):
    """Independent model: (next cell, reward dict, terminated)."""
    dr, dc = MOVES[action]
    nxt = (min(max(cell[0] + dr, 0), 3), min(max(cell[1] + dc, 0), 4))
    if nxt in GREY:
        return nxt, GREY[nxt], True
    return nxt, {"time": -2}, False


def as_vector(rewards: dict) -> np.ndarray:
    return np.array([rewards.get(n, 0) for n in NAMES], np.float32)


def state_at(cell, t=0):
    return cw.CliffWorldState(row=jnp.int32(cell[0]), col=jnp.int32(cell[1]), t=jnp.int32(t))


KEY = jax.random.key(0)
PARAMS = cw.make_params()
STEP = jax.jit(cw.step)


def test_constants_and_helpers():
    assert cw.REWARD_NAMES == NAMES
    assert cw.ACTION_NAMES == ("Up", "Down", "Left", "Right")
    assert len(cw.WHITE_CELLS) == 14 and not set(cw.WHITE_CELLS) & set(GREY)
    for index in range(20):
        assert cw.cell_to_index(*cw.index_to_cell(index)) == index
    assert cw.cell_to_index(2, 3) == 13 and cw.index_to_cell(19) == (3, 4)
    with pytest.raises(ValueError):
        cw.cell_to_index(4, 0)
    with pytest.raises(ValueError):
        cw.index_to_cell(20)
    with pytest.raises(ValueError):
        cw.make_params(max_steps=0)


def test_make_cliffworld_bundle():
    env = cw.make_cliffworld()
    assert (env.name, env.obs_dim, env.num_actions, env.max_steps) == ("cliffworld", 20, 4, 50)
    assert env.reward_names == NAMES and env.num_rewards == 6
    assert env.params.cell_rewards.shape == (4, 5, 6)
    assert env.params.cell_rewards.dtype == jnp.float32


def test_every_transition_matches_the_reference():
    for cell in cw.WHITE_CELLS:
        for action in range(4):
            state, obs, reward, terminated, truncated = STEP(KEY, state_at(cell), action, PARAMS)
            nxt, rewards, term = reference_step(cell, action)
            assert (int(state.row), int(state.col)) == nxt
            assert int(state.t) == 1
            np.testing.assert_array_equal(np.asarray(reward), as_vector(rewards))
            assert reward.dtype == jnp.float32 and reward.shape == (6,)
            assert bool(terminated) is term and not bool(truncated)
            assert obs.dtype == jnp.float32
            np.testing.assert_array_equal(np.flatnonzero(np.asarray(obs)), [nxt[0] * 5 + nxt[1]])


def test_reset_starts_in_white_cells_uniformly():
    keys = jax.random.split(jax.random.key(1), 2800)
    states, obs = jax.jit(cw.batched_reset)(keys, PARAMS)
    cells = list(zip(np.asarray(states.row).tolist(), np.asarray(states.col).tolist(), strict=True))
    assert set(cells) == set(cw.WHITE_CELLS)
    counts = np.array([cells.count(c) for c in cw.WHITE_CELLS])
    assert counts.min() > 140 and counts.max() < 260  # ~200 each
    assert np.all(np.asarray(states.t) == 0)
    np.testing.assert_array_equal(np.asarray(obs).sum(axis=1), 1.0)
    same, _ = jax.jit(cw.reset)(jax.random.key(7), PARAMS)
    again, _ = jax.jit(cw.reset)(jax.random.key(7), PARAMS)
    assert (int(same.row), int(same.col)) == (int(again.row), int(again.col))


def test_time_limit_truncates_at_50_steps():
    state = state_at((0, 0))
    for t in range(1, 51):
        state, _, reward, terminated, truncated = STEP(KEY, state, 0, PARAMS)  # bump Up
        assert float(reward[4]) == -2.0 and not bool(terminated)
        assert bool(truncated) is (t == 50)
    # A short limit can be set; reaching a grey cell on the last step terminates instead.
    short = cw.make_params(max_steps=1)
    _, _, _, terminated, truncated = STEP(KEY, state_at((0, 3)), 3, short)
    assert bool(terminated) and not bool(truncated)


def test_worked_path_from_00_down_is_plus_one():
    state, total = state_at((0, 0)), np.zeros(6)
    for action in (1, 1, 1, 3, 3, 3, 3, 0):  # Down x3, Right x4, Up into the treasure
        state, _, reward, terminated, _ = STEP(KEY, state, action, PARAMS)
        total += np.asarray(reward)
    assert bool(terminated)
    np.testing.assert_array_equal(total, as_vector({"treasure": 15, "time": -14}))


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(cw.WHITE_CELLS), st.lists(st.integers(0, 3), min_size=1, max_size=60))
def test_random_walks_match_the_reference(start, actions):
    state, cell = state_at(start), start
    for t, action in enumerate(actions, start=1):
        state, _, reward, terminated, truncated = STEP(KEY, state, action, PARAMS)
        cell, rewards, term = reference_step(cell, action)
        assert (int(state.row), int(state.col)) == cell
        np.testing.assert_array_equal(np.asarray(reward), as_vector(rewards))
        assert bool(terminated) is term
        assert bool(truncated) is (t >= 50 and not term)
        if term or t >= 50:
            break


def test_vmap_agrees_with_single_calls():
    cells = cw.WHITE_CELLS
    states = cw.CliffWorldState(
        row=jnp.array([c[0] for c in cells], jnp.int32),
        col=jnp.array([c[1] for c in cells], jnp.int32),
        t=jnp.zeros(len(cells), jnp.int32),
    )
    actions = jnp.arange(len(cells), dtype=jnp.int32) % 4
    keys = jax.random.split(KEY, len(cells))
    batched = jax.jit(cw.batched_step)(keys, states, actions, PARAMS)
    for i, cell in enumerate(cells):
        single = STEP(keys[i], state_at(cell), actions[i], PARAMS)
        for b, s in zip(jax.tree_util.tree_leaves(batched), jax.tree_util.tree_leaves(single),
                        strict=True):
            np.testing.assert_array_equal(np.asarray(b)[i], np.asarray(s))


# ---- Gymnasium face ---------------------------------------------------------------------


def gym_env(**kwargs):
    """CliffWorld through the one Gymnasium wrapper (what xrlflight/CliffWorld-v0 makes)."""
    return xg.make("cliffworld", **kwargs)


def test_check_env_passes():
    env = gym_env(render_mode="ansi")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    for w in caught:  # a vector reward (MO-Gymnasium) and no registered spec are expected
        message = str(w.message)
        assert "reward returned by `step()` must be a float" in message or "spec" in message, (
            message
        )


def test_spaces_and_mo_conventions():
    env = gym_env()
    assert env.observation_space == gymnasium.spaces.Box(0.0, 1.0, (20,), np.float32)
    assert env.action_space == gymnasium.spaces.Discrete(4)
    assert env.reward_dim == 6 and env.reward_names == NAMES
    np.testing.assert_array_equal(env.reward_space.low, [-10, 0, 0, -20, -2, 0])
    np.testing.assert_array_equal(env.reward_space.high, [0, 4, 10, 0, 0, 15])
    obs, info = env.reset(seed=3)
    assert obs in env.observation_space and info["cell"] in cw.WHITE_CELLS
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, np.ndarray) and reward.dtype == np.float32 and reward.shape == (6,)
    assert reward in env.reward_space
    assert isinstance(terminated, bool) and isinstance(truncated, bool)
    assert info["reward_sum"] == pytest.approx(float(reward.sum()))
    assert obs[cw.cell_to_index(*info["cell"])] == 1.0


def test_seeding_is_deterministic_and_varies():
    env = gym_env()
    starts = {env.reset(seed=s)[1]["cell"] for s in range(40)}
    assert len(starts) > 5
    assert env.reset(seed=11)[1]["cell"] == env.reset(seed=11)[1]["cell"]


def test_gym_env_follows_the_core():
    env = gym_env()
    rng = np.random.default_rng(0)
    for episode in range(5):
        _, info = env.reset(seed=episode)
        cell, done = info["cell"], False
        while not done:
            action = int(rng.integers(4))
            _, reward, terminated, truncated, info = env.step(action)
            cell, rewards, term = reference_step(cell, action)
            assert info["cell"] == cell and terminated is term
            np.testing.assert_array_equal(reward, as_vector(rewards))
            done = terminated or truncated
        with pytest.raises(RuntimeError):
            env.step(0)


@pytest.mark.parametrize("action", [4, -1, 1.5, "Up", None, True, np.array([1])])
def test_invalid_action_raises_value_error(action):
    env = gym_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be an integer"):
        env.step(action)


def test_numpy_integer_actions_are_accepted():
    env = gym_env()
    env.reset(seed=0)
    env.step(np.int64(2))  # left twice: never into a grey cell, whatever the start
    env.step(np.array(2))


def test_render_ansi():
    env = gym_env(render_mode="ansi")
    _, info = env.reset(seed=0)
    text = env.render()
    lines = text.splitlines()
    assert len(lines) == 5 and text.count("A") == 1
    row, col = info["cell"]
    assert lines[1 + row].split()[1 + col] == "A"
    assert "T" in text and "M" in text and "c" in text
    assert gym_env().render() is None
    with pytest.raises(ValueError):
        gym_env(render_mode="human")
    assert gym_env(render_mode="ansi").render() == cw.render_ansi(-1, -1)  # before reset


def test_time_limit_from_the_config():
    env = gymnasium.make("xrlflight/CliffWorld-v0", config={"max_steps": 3}).unwrapped
    env.reset(seed=0)
    truncated, steps = False, 0
    while not truncated:
        _, _, terminated, truncated, _ = env.step(2)  # left never enters a grey cell
        steps += 1
        assert not terminated
    assert steps == 3
