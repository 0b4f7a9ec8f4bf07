"""The pitch task's functional core: actions, saturation, observation, rewards, episode end."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl

from xrlflight.envs import citation as c
from xrlflight.envs import citation_model as m

RC = c.make_params().reward
KEY = jax.random.PRNGKey(0)
DEG = np.pi / 180


def rew(theta_error_deg=0.0, n_g=1.0, h_m=2000.0):
    return np.asarray(c.reward_vector(theta_error_deg * DEG, n_g, h_m, RC), dtype=float)


# ---- rewards: every branch at and around its boundary ------------------------------------


@pytest.mark.parametrize(
    ("err_deg", "expected"),
    [
        (0.0, 0.0),
        (3.0, -0.1),
        (-3.0, -0.1),
        (15.0, -0.5),
        (29.99, -29.99 / 30),
        (30.0, -1.0),
        (30.01, -1.0),
        (-45.0, -1.0),
    ],
)
def test_theta_reward_clipped_linear(err_deg, expected):
    # At 1900 <= h < 1915 there is no magnification: the raw reward is visible.
    assert rew(err_deg, h_m=1910.0)[0] == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize(
    ("n_g", "expected"),
    [
        (0.69999, -0.3),
        (0.7, 0.0),
        (0.70001, 0.0),
        (1.0, 0.0),
        (1.29999, 0.0),
        (1.3, 0.0),
        (1.30001, -0.3),
        (2.5, -0.3),
        (-0.2, -0.3),
    ],
)
def test_load_factor_reward_boundaries(n_g, expected):
    assert rew(n_g=np.float32(n_g), h_m=1910.0)[1] == pytest.approx(expected)


@pytest.mark.parametrize(
    ("h_m", "expected"), [(1899.9, -0.6), (1900.0, 0.0), (1900.1, 0.0), (1800.0, -0.6)]
)
def test_altitude_reward_boundaries(h_m, expected):
    assert rew(h_m=h_m)[2] == pytest.approx(expected)


@pytest.mark.parametrize(
    ("h_m", "scale"), [(1914.9, 1.0), (1915.0, 10.0), (1915.1, 10.0), (2000.0, 10.0), (1899.0, 1.0)]
)
def test_magnification_above_h_break(h_m, scale):
    r = rew(theta_error_deg=6.0, n_g=1.5, h_m=h_m)
    r_h = -0.6 if h_m < 1900 else 0.0
    np.testing.assert_allclose(r, scale * np.array([-0.2, -0.3, r_h]), rtol=1e-5)


def test_reward_vector_order_and_names():
    assert c.REWARD_NAMES == ("theta tracking", "load factor", "altitude")
    r = rew(theta_error_deg=3.0, n_g=0.5, h_m=1850.0)
    np.testing.assert_allclose(r, [-0.1, -0.3, -0.6], rtol=1e-5)


# ---- actions, saturation, observation --------------------------------------------------


def run(actions, reference="scenario-1", config=None):
    params = c.make_params(config, reference)
    state, obs = c.reset_to_profile(0, params)
    out = []
    for a in actions:
        state, obs, r, term, trunc = c.step(KEY, state, a, params)
        out.append((state, obs, r, term, trunc))
    return params, out


def test_action_indices_mean_elevator_increments():
    for a, d in enumerate((-0.1, 0.0, 0.1)):
        params, out = run([a])
        de = float(c.physical(out[-1][0], params)["delta_e_deg"])
        assert de == pytest.approx(m.TRIM.delta_e_deg + d, abs=1e-5)


def test_elevator_saturates_at_documented_default():
    cfg = c.CitationConfig()
    assert cfg.elevator_limits_deg == (-15.0, 15.0)
    params, out = run([2] * 200, config=cfg)  # +20 deg requested over 10 s
    de = [float(c.physical(o[0], params)["delta_e_deg"]) for o in out]
    assert max(de) == pytest.approx(15.0, abs=1e-4)
    assert de[-1] == pytest.approx(15.0, abs=1e-4)
    # One step back off the stop moves it at once.
    state = out[-1][0]
    state, *_ = c.step(KEY, state, 0, params)
    assert float(c.physical(state, params)["delta_e_deg"]) == pytest.approx(14.9, abs=1e-4)


def test_observation_normalised_and_clipped():
    params, out = run([0] * 300)  # elevator full up: big excursions get clipped
    obs = np.array([o[1] for o in out])
    assert obs.shape == (300, 8) and obs.dtype == np.float32
    assert obs.min() >= -1.0 and obs.max() <= 1.0
    state, obs0 = c.reset_to_profile(0, params)
    b = c.ObservationBounds()
    # At trim: theta_error = -3.5 deg maps linearly in (-15, 15); h = 2000 maps to 0.
    assert float(obs0[0]) == pytest.approx(2 * (-3.5 - b.theta_error_deg[0]) / 30 - 1, abs=1e-6)
    assert float(obs0[5]) == pytest.approx(0.0, abs=1e-6)
    assert float(obs0[6]) == pytest.approx(0.995 - 1.0, abs=1e-6)  # n in (0, 2) g


def test_episode_is_600_steps_and_ends_in_truncation():
    params, out = run([1] * 600)
    truncs = [bool(o[4]) for o in out]
    terms = [bool(o[3]) for o in out]
    assert truncs == [False] * 599 + [True]
    assert not any(terms)


def test_reward_on_state_reached_after_step():
    # Scenario 1 switches theta_ref from -3.5 to +2 deg at t = 15 s (step 300). The reward of
    # the step from t = 14.95 s to 15 s must already use the new reference.
    params, out = run([1] * 300)
    theta_err_deg = -(2.0 + 0.0)  # at trim with theta_ref = +2: error = +2 deg
    r = np.asarray(out[-1][2])
    assert r[0] == pytest.approx(10 * -abs(theta_err_deg) / 30, abs=1e-5)
    r_prev = np.asarray(out[-2][2])
    assert r_prev[0] == pytest.approx(10 * -3.5 / 30, abs=1e-5)


def test_trim_stays_trim_in_core():
    params, out = run([1] * 600)
    phys = c.physical(out[-1][0], params)
    assert float(phys["h_m"]) == pytest.approx(2000.0)
    assert float(phys["n_g"]) == pytest.approx(0.995)


def test_core_matches_independent_simulation_in_float64():
    """The jitted core (float64) against scipy's exact ZOH for an elevator step of +0.5 deg."""
    with jax.enable_x64(True):
        params = c.make_params(reference="scenario-1")
        state, _ = c.reset_to_profile(0, params)
        step = jax.jit(c.step)
        xs = [np.asarray(state.plant.x)]
        for k in range(600):
            state, *_ = step(KEY, state, 2 if k < 5 else 1, params)  # 5 x 0.1 deg, then hold
            xs.append(np.asarray(state.plant.x))
        xs = np.array(xs)
    aug = np.zeros((7, 7))
    aug[:6, :6], aug[:6, 6:] = m.A * 0.05, m.B * 0.05
    e = sl.expm(aug)
    x = np.zeros(6)
    ref = [x]
    for k in range(600):
        u = np.deg2rad(0.1 * min(k + 1, 5))
        x = e[:6, :6] @ x + e[:6, 6] * u
        ref.append(x)
    ref = np.array(ref)
    scale = np.abs(ref).max(axis=0)
    scale[scale == 0] = 1
    assert (np.abs(xs - ref).max(axis=0) / scale).max() < 1e-6


def test_batched_step_equals_single():
    params = c.make_params(reference="training")
    n = 16
    keys = jax.random.split(KEY, n)
    states, obs = c.batched_reset(keys, params)
    actions = jnp.arange(n) % 3
    bs, bo, br, _, _ = c.batched_step(keys, states, actions, params)
    for i in (0, 5, 15):
        si = jax.tree_util.tree_map(lambda a, i=i: a[i], states)
        s1, o1, r1, _, _ = c.step(keys[i], si, actions[i], params)
        np.testing.assert_allclose(bo[i], o1, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(br[i], r1, rtol=1e-6, atol=1e-7)


def test_training_reset_draws_both_tasks():
    params = c.make_params(reference="training")
    keys = jax.random.split(KEY, 64)
    states, _ = c.batched_reset(keys, params)
    assert set(np.asarray(states.profile).tolist()) == {0, 1}


def test_bad_config():
    with pytest.raises(ValueError, match="must contain trim"):
        c.make_params(c.CitationConfig(elevator_limits_deg=(0.0, 10.0)))
    bad = c.ObservationBounds(h_m=(2000.0, 1900.0))
    with pytest.raises(ValueError, match=r"obs_bounds.h_m"):
        c.make_params(c.CitationConfig(obs_bounds=bad))


def test_reward_params_read_each_setting_by_its_name():
    cfg = c.RewardConfig(theta_clip_deg=20.0, n_min_g=0.6, n_max_g=1.4, n_penalty=-0.2,
                         h_limit_m=1800.0, h_penalty=-0.5, h_break_m=1850.0, magnification=5.0)
    p = c.RewardParams.from_config(cfg)
    assert np.isclose(float(p.theta_clip_rad), np.deg2rad(20.0))
    for name in ("n_min_g", "n_max_g", "n_penalty", "h_limit_m", "h_penalty", "h_break_m",
                 "magnification"):
        assert np.isclose(float(getattr(p, name)), getattr(cfg, name), rtol=1e-6), name
