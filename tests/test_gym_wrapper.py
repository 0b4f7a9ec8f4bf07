"""The one Gymnasium wrapper: every id through check_env, both reward modes, the reward in
info, MO-Gymnasium's conventions, the envelope from the spec, actions, close."""

import warnings

import gymnasium as gym
import jax
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

from xrlflight.envs import citation, registry
from xrlflight.envs import gym as xg
from xrlflight.envs.registration import GYM_IDS

KWARGS = {"xrlflight/CitationPitch-v0": {"reference": "scenario-1"},
          "xrlflight/JSBSimPitch-v0": {"reference": "scenario-1"}}


def make(gym_id, **kw):
    return gym.make(gym_id, **KWARGS.get(gym_id, {}), **kw).unwrapped


@pytest.mark.parametrize("gym_id", list(GYM_IDS))
def test_check_env_on_every_id_with_the_summed_reward(gym_id):
    env = make(gym_id, reward="sum")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert not [str(w.message) for w in caught]  # a plain Gymnasium environment: no warning
    assert env.env_spec.name == GYM_IDS[gym_id] and type(env) is xg.FunctionalGymEnv


@pytest.mark.parametrize("gym_id", list(GYM_IDS))
def test_check_env_on_every_id_with_the_vector_reward(gym_id):
    env = make(gym_id, render_mode="ansi")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    for w in caught:  # only the vector reward (MO-Gymnasium) is reported
        assert "reward returned by `step()` must be a float" in str(w.message), str(w.message)


@pytest.mark.parametrize("gym_id", list(GYM_IDS))
def test_reward_vector_components_and_sum(gym_id):
    vec, tot = make(gym_id), make(gym_id, reward="sum")
    names = vec.env_spec.reward_names
    for env in (vec, tot):
        _, info = env.reset(seed=3)
        assert info["reward_sum"] == 0.0 and list(info["reward_components"]) == list(names)
    for action in (2, 2, 2, 2):  # CliffWorld: left never ends an episode
        _, r, *_, info = vec.step(action)
        _, r_sum, *_, info_sum = tot.step(action)
        assert isinstance(r, np.ndarray) and r.dtype == np.float32 and r.shape == (len(names),)
        assert vec.reward_space.contains(r)
        np.testing.assert_array_equal(info["reward_vector"], r)
        assert info["reward_components"] == {n: float(v) for n, v in zip(names, r, strict=True)}
        assert type(r_sum) is float and r_sum == info["reward_sum"] == float(np.sum(r))
        np.testing.assert_array_equal(info_sum["reward_vector"], r)


def test_reward_space_is_the_specs_bounds():
    for name in ("citation", "cliffworld"):
        env = xg.make(name)
        low, high = registry.env_spec(name).reward_bounds()
        assert env.reward_space == spaces.Box(low, high, dtype=np.float32)
        assert env.reward_dim == len(low)


def test_mo_gymnasium_scalarises_it():
    mo_gym = pytest.importorskip("mo_gymnasium")
    env = gym.make("xrlflight/CitationPitch-v0", reference="scenario-1")
    weights = np.array([1.0, 0.5, 0.25], np.float32)
    linear = mo_gym.wrappers.LinearReward(env, weight=weights)
    linear.reset(seed=0)
    _, r, _, _, info = linear.step(2)
    assert r == pytest.approx(float(weights @ info["vector_reward"]))
    np.testing.assert_array_equal(info["vector_reward"], info["reward_vector"])


def test_bad_modes_are_named_before_a_simulator_is_built():
    with pytest.raises(ValueError, match="reward must be 'vector'.*or 'sum'.*got 'total'"):
        gym.make("xrlflight/JSBSimPitch-v0", reward="total")
    with pytest.raises(ValueError, match="render_mode must be None or 'ansi', got 'human'"):
        xg.make("citation", render_mode="human")
    with pytest.raises(ValueError, match="unknown environment 'nosuch'"):
        xg.make("nosuch")
    with pytest.raises(ValueError, match="flies no reference profiles"):
        xg.make("cliffworld", reference="scenario-1")


def test_envelope_info_matches_the_compiled_check():
    """info's envelope flags (from the spec's bounds and the readout) equal the core's own."""
    env = xg.make("citation", reference="scenario-1")
    env.reset(seed=0)
    violations = jax.jit(citation.envelope_violations)
    seen = set()
    for _ in range(80):  # full nose-down elevator: leaves the envelope at 2.45 s
        *_, info = env.step(0)
        core = np.asarray(violations(env.state, env.params))
        assert info["envelope_violations"] == [
            k for k, o in zip(citation.ENVELOPE_KEYS, core, strict=True) if o]
        seen.update(info["envelope_violations"])
    assert "alpha_deg" in seen


def test_every_environment_stays_closed():
    env = xg.make("cliffworld")
    env.reset(seed=0)
    env.close()
    for call in (lambda: env.step(2), lambda: env.reset(seed=0), lambda: env.set_state(None)):
        with pytest.raises(RuntimeError, match="the environment is closed; make a new one"):
            call()


def test_step_before_reset_and_two_options():
    env = xg.make("citation", reference="training")
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(1)
    with pytest.raises(ValueError, match="unknown option 'seed'.*known: 'profile'"):
        env.reset(options={"profile": 0, "seed": 1})


def test_the_action_space_comes_from_the_spec():
    spec = registry.env_spec("cliffworld")
    assert xg.action_space(spec) == spaces.Discrete(4)
    with pytest.raises(ValueError, match=r"invalid action 7: an action must be an integer in "
                                         r"\[0, 4\) \(0: Up, 1: Down, 2: Left, 3: Right\)"):
        xg.checked_action(7, xg.action_space(spec), spec.action_names)


def test_box_actions_are_checked():
    box = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    out = xg.checked_action([0.5, -1.0], box)
    assert out.dtype == np.float32 and out.tolist() == [0.5, -1.0]
    assert xg.checked_action(np.array([0, 1]), box).tolist() == [0.0, 1.0]
    for bad in ([2.0, 0.0], [0.0], [np.nan, 0.0], "up", None, [True, False], 0.5):
        with pytest.raises(ValueError, match=r"invalid action .*finite number array of shape "
                                             r"\(2,\)"):
            xg.checked_action(bad, box)
    with pytest.raises(TypeError, match="no action handling for a MultiBinary"):
        xg.checked_action(1, spaces.MultiBinary(2))


def test_a_continuous_environment_gets_a_box():
    """A spec with continuous actions only: a Box of its bounds, actions checked against it."""
    import jax.numpy as jnp

    from xrlflight.envs.core import FunctionalEnv
    from xrlflight.envs.spec import ContinuousAction, EnvSpec, RewardType

    spec = EnvSpec(
        name="push", title="push a mass to x = 0", action_names=(), obs_names=("x",),
        reward_types=(RewardType("position", "#0072B2", -10.0, 0.0),), max_steps=5,
        fixed_length=True, dt_s=0.1, obs_range=(-10.0, 10.0),
        continuous_action=ContinuousAction(("force",), (-1.0,), (1.0,), "N"),
    )

    def reset(key, params):
        x = jax.random.uniform(key, (1,), minval=-1.0, maxval=1.0)
        return (x, jnp.int32(0)), x

    def step(key, state, action, params):
        x, t = state
        x = x + 0.1 * action
        return (x, t + 1), x, -jnp.abs(x), jnp.zeros((), bool), t + 1 >= 5

    env = xg.FunctionalGymEnv(FunctionalEnv(spec, reset, step, lambda s, p: {"x_m": s[0][0]},
                                            params=None))
    assert env.action_space == spaces.Box(-1.0, 1.0, (1,), np.float32)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*must be a float")
        check_env(env, skip_render_check=True)
    env.reset(seed=0)
    _, r, *_ = env.step(np.array([0.5], np.float32))
    assert r.shape == (1,)
    with pytest.raises(ValueError, match=r"invalid action \[2.0\]"):
        env.step([2.0])
