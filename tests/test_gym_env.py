"""The Gymnasium face: id, spaces, check_env, vector reward, info, bad input."""

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import xrlflight.envs.gym as xg
from xrlflight.envs.references import ProfileError, random_profile


def make(reference="scenario-1", **kw):
    return gym.make("xrlflight/CitationPitch-v0", reference=reference, **kw)


def with_x(state, i, value):
    """The state with component i of the aircraft's state x set to value."""
    plant = dataclasses.replace(state.plant, x=state.plant.x.at[i].set(value))
    return dataclasses.replace(state, plant=plant)


def test_check_env_passes():
    env = make("training").unwrapped
    with warnings.catch_warnings():
        # The vector reward (MO-Gymnasium convention) is reported as a warning, not an error.
        warnings.filterwarnings(
            "ignore", message=".*reward returned by `step\\(\\)` must be a float"
        )
        check_env(env, skip_render_check=True)


def test_public_interface():
    env = make().unwrapped
    assert env.reward_names == ("theta tracking", "load factor", "altitude")
    assert env.reward_dim == 3 and env.reward_space.shape == (3,)
    assert env.action_space.n == 3 and env.observation_space.shape == (8,)
    obs, info = env.reset(seed=1)
    obs, r, term, trunc, info = env.step(2)
    assert r.shape == (3,) and r.dtype == np.float32
    assert info["reward_sum"] == pytest.approx(float(r.sum()))
    for key in (
        "theta_deg",
        "theta_ref_deg",
        "q_deg_s",
        "V_m_s",
        "alpha_deg",
        "h_m",
        "n_g",
        "gamma_deg",
        "delta_e_deg",
        "t_s",
    ):
        assert key in info
    assert info["delta_e_deg"] == pytest.approx(-1.632 + 0.1, abs=1e-5)
    assert info["t_s"] == pytest.approx(0.05)
    assert env.reward_space.contains(r)


def test_full_episode_truncates_at_30s():
    env = make()
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(1)
        n += 1
        assert not term
        if trunc:
            break
    assert n == 600 and info["t_s"] == pytest.approx(30.0)
    with pytest.raises(RuntimeError, match="episode has ended"):
        env.unwrapped.step(1)


@pytest.mark.parametrize("action", [3, -1, 1.5, "up", None])
def test_invalid_action(action):
    env = make().unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action"):
        env.step(action)


def test_numpy_integer_action_ok():
    env = make().unwrapped
    env.reset(seed=0)
    env.step(np.int64(2))
    env.step(np.array(0))


def test_nan_state_is_a_clear_error():
    env = make().unwrapped
    env.reset(seed=0)
    env._state = with_x(env.state, 4, np.nan)
    with pytest.raises(xg.StateError, match="non-finite aircraft state in h:"):
        env.step(1)


def test_unknown_and_short_profiles(tmp_path):
    with pytest.raises(ProfileError, match="unknown reference"):
        make("scenario-9")
    short = tmp_path / "short.csv"
    short.write_text("t_s,theta_ref_deg\n0,1\n10,1\n")
    with pytest.raises(ProfileError, match="shorter than the episode"):
        make(str(short))


def test_profile_file_and_option(tmp_path):
    path = random_profile(5).save(tmp_path / "r.csv")
    env = make(str(path)).unwrapped
    _, info = env.reset(seed=0)
    assert info["theta_ref_deg"] == pytest.approx(
        3.222 + random_profile(5).theta_ref_deg[0], abs=1e-4
    )
    env2 = make("training").unwrapped
    _, info = env2.reset(options={"profile": 1})
    assert env2.state.profile == 1
    with pytest.raises(ValueError, match="out of range"):
        env2.reset(options={"profile": 2})


def test_same_functions_as_core():
    """The Gymnasium env and the functional core give the same trajectory."""
    import jax

    from xrlflight.envs import citation as c

    env = make().unwrapped
    env.reset(seed=0)
    params = c.make_params(reference="scenario-1")
    state, _ = c.reset_to_profile(0, params)
    step = jax.jit(c.step)
    rng = np.random.default_rng(0)
    for a in rng.integers(0, 3, size=50):
        o1, r1, *_ = env.step(int(a))
        state, o2, r2, *_ = step(jax.random.PRNGKey(0), state, int(a), params)
        np.testing.assert_array_equal(o1, np.asarray(o2))
        np.testing.assert_array_equal(r1, np.asarray(r2))


def test_set_state_rejects_nan():
    env = make().unwrapped
    env.reset(seed=0)
    with pytest.raises(xg.StateError, match="in q:"):
        env.set_state(with_x(env.state, 0, np.inf))


@pytest.mark.parametrize("bad", [1.7, 1.0, True, False, "1", None, np.float64(1.0), [1]])
def test_profile_option_must_be_an_integer(bad):
    env = make("training").unwrapped
    with pytest.raises(ValueError, match=r"options\['profile'\] must be an integer profile index"):
        env.reset(options={"profile": bad})


@pytest.mark.parametrize("good", [1, np.int64(1), np.int32(1), np.array(1)])
def test_profile_option_integers(good):
    env = make("training").unwrapped
    env.reset(options={"profile": good})
    assert int(env.state.profile) == 1
