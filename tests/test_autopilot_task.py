"""The autopilot task: the reference family, the flight-plan observation, gradual rewards,
decomposed Double DQN targets and sign-bounded heads."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xrlflight.agents import drdqn, networks
from xrlflight.envs import citation as c
from xrlflight.envs.references import (
    EVALUATION_SEEDS,
    ReferenceFamily,
    ReferenceProfile,
    random_profile,
    resolve_profiles,
)
from xrlflight.runs.config import preset

DEG = np.pi / 180


# ---- the family -----------------------------------------------------------------------------


def test_family_is_the_generator_on_training_seeds():
    fam = ReferenceFamily(n_profiles=16, first_seed=7)
    profiles = fam.profiles()
    assert len(profiles) == 16
    assert profiles[3] == random_profile(10, **fam.generator_kwargs())
    assert resolve_profiles("family", fam) == profiles
    for p in profiles:
        changes = len(p.t_s) - 2  # breakpoints minus the start and the end marker
        assert 1 <= changes <= 6 and max(map(abs, p.theta_ref_deg)) <= 5.0
        assert min(np.diff(p.t_s[:-1]), default=99) >= 2.0 - 1e-9


def test_family_refuses_evaluation_seeds_and_bad_settings():
    with pytest.raises(ValueError, match="evaluation seeds"):
        ReferenceFamily(first_seed=EVALUATION_SEEDS[0] - 10, n_profiles=20)
    with pytest.raises(ValueError, match="n_profiles"):
        ReferenceFamily(n_profiles=0)
    with pytest.raises(ValueError, match="family: theta_ref_range_deg"):
        ReferenceFamily(theta_ref_range_deg=(-20.0, 5.0))


# ---- the flight plan ------------------------------------------------------------------------

PROFILE = ReferenceProfile("plan", (0.0, 2.0, 5.0, 18.0, 30.0), (1.0, -2.0, 3.0, 0.5, 0.5))


def tracking_env(**kw):
    cfg = c.CitationConfig(observation="tracking", **kw)
    return c.make_citation_env(cfg, reference=PROFILE)


def plan_at(env, k):
    state, _ = c.reset_to_profile(0, env.params)
    state = dataclasses.replace(state, step=jnp.int32(k))
    return np.asarray(c.flight_plan(state, env.params), float)


def test_flight_plan_names_and_size():
    env = tracking_env(preview_changes=2)
    assert env.spec.obs_names[8:] == (
        "time_to_go", "change1_in", "change1_size", "change2_in", "change2_size",
    )
    assert env.obs_dim == 13
    state, obs = c.reset_to_profile(0, env.params)
    assert obs.shape == (13,)
    # the thesis components are unchanged
    thesis = c.make_citation_env(reference=PROFILE)
    np.testing.assert_array_equal(obs[:8], c.reset_to_profile(0, thesis.params)[1])


def test_flight_plan_reads_the_coming_changes():
    env = tracking_env(preview_changes=3, preview_horizon_s=10.0)
    # at t = 0: changes at 2 s (-3 deg) and 5 s (+1 deg relative to 1 deg now = +2); 18 s is
    # beyond the 10 s horizon, so the third slot is empty
    plan = plan_at(env, 0)
    assert plan[0] == pytest.approx(1.0)
    np.testing.assert_allclose(plan[1:], [0.2, -0.3, 0.5, 0.2, 1.0, 0.0], atol=1e-6)
    # at t = 2 s exactly the first change has happened: the next ones are 5 s and 18 s
    plan = plan_at(env, 40)
    assert plan[0] == pytest.approx(1 - 40 / 600)
    np.testing.assert_allclose(plan[1:], [0.3, 0.5, 1.0, 0.0, 1.0, 0.0], atol=1e-6)
    plan = plan_at(env, 41)  # 0.05 s later the 18 s change is 12.95 s away: out of view
    np.testing.assert_allclose(plan[1:3], [2.95 / 10, 0.5], atol=1e-6)
    # after the last change nothing is in view; at the end time to go is 0
    plan = plan_at(env, 600)
    np.testing.assert_allclose(plan, [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0], atol=1e-6)


def test_flight_plan_size_is_clipped():
    big = ReferenceProfile("big", (0.0, 1.0, 30.0), (-12.0, 12.0, 12.0))
    env = c.make_citation_env(c.CitationConfig(observation="tracking"), reference=big)
    assert plan_at(env, 0)[2] == pytest.approx(1.0)  # +24 deg over a 10 deg scale


@given(st.integers(0, 600))
@settings(max_examples=40, deadline=None)
def test_flight_plan_matches_a_brute_force_scan(k):
    env = tracking_env(preview_changes=3, preview_horizon_s=10.0)
    ref = np.asarray(env.params.theta_ref_rad[0], float)
    want = []
    for j in range(k + 1, 601):
        if ref[j] != ref[j - 1] and (j - k) * 0.05 <= 10.0 + 1e-9:
            want.append(((j - k) * 0.05 / 10.0, np.clip((ref[j] - ref[k]) / (10 * DEG), -1, 1)))
    want = (want + [(1.0, 0.0)] * 3)[:3]
    np.testing.assert_allclose(plan_at(env, k)[1:], np.ravel(want), atol=1e-5)


def test_decode_observation_inverts_observe():
    env = c.make_citation_env(reference=PROFILE)
    state, obs = c.reset_to_profile(0, env.params)
    for _ in range(30):
        state, obs, *_ = env.step(None, state, jnp.int32(0), env.params)
    sensed = env.sensed(obs, env.params)
    phys = env.physical(state, env.params)
    for key in ("theta_error_deg", "q_deg_s", "V_m_s", "alpha_deg", "theta_deg", "h_m", "n_g",
                "delta_e_deg"):
        assert float(sensed[key]) == pytest.approx(float(phys[key]), abs=2e-3), key


def test_bad_observation_settings_are_refused():
    with pytest.raises(ValueError, match="observation must be one of"):
        c.make_params(c.CitationConfig(observation="psychic"))
    with pytest.raises(ValueError, match="preview_changes"):
        c.make_params(c.CitationConfig(observation="tracking", preview_changes=0))


# ---- gradual rewards --------------------------------------------------------------------------

GRADUAL = c.RewardParams.from_config(c.RewardConfig(shape="gradual", magnification=1.0))


def grad(n_g=1.0, h_m=2000.0):
    return np.asarray(c.reward_vector(0.0, n_g, h_m, GRADUAL), float)


@pytest.mark.parametrize(
    ("n_g", "expected"),
    [(1.0, 0.0), (1.2, 0.0), (1.25, -0.15), (1.3, -0.3), (1.4, -0.6), (0.8, 0.0),
     (0.75, -0.15), (0.7, -0.3), (0.5, -0.9), (3.0, -1.5), (-2.0, -1.5)],
)
def test_gradual_load_factor_ramp(n_g, expected):
    assert grad(n_g=n_g)[1] == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize(
    ("h_m", "expected"),
    [(2000.0, 0.0), (1925.0, 0.0), (1912.5, -0.3), (1900.0, -0.6), (1875.0, -1.2),
     (1700.0, -3.0)],
)
def test_gradual_altitude_ramp(h_m, expected):
    assert grad(h_m=h_m)[2] == pytest.approx(expected, abs=1e-5)


def test_gradual_reward_has_no_magnification_and_matches_spec_range():
    spec = c.make_spec(c.CitationConfig(reward=c.RewardConfig(shape="gradual",
                                                              magnification=1.0)))
    assert spec.reward_ranges == ((-1.0, 0.0), (-1.5, 0.0), (-3.0, 0.0))
    assert grad(n_g=1.3, h_m=1930.0)[1] == pytest.approx(-0.3, abs=1e-5)  # same above 1915


def test_step_reward_is_unchanged_by_the_new_fields():
    thesis = c.make_params().reward
    for n_g, h_m in [(1.0, 2000.0), (1.31, 2000.0), (1.0, 1899.0), (0.69, 1910.0)]:
        r = np.asarray(c.reward_vector(0.0, n_g, h_m, thesis))
        want_n = 0.0 if 0.7 <= n_g <= 1.3 else -0.3
        want_h = 0.0 if h_m >= 1900 else -0.6
        scale = 10.0 if h_m >= 1915 else 1.0
        np.testing.assert_allclose(r[1:], [want_n * scale, want_h * scale], atol=1e-6)


# ---- decomposed Double DQN and bounded heads ----------------------------------------------


def test_head_signs_follow_the_reward_ranges():
    cfg = drdqn.AgentConfig(bounded_heads=True)
    assert drdqn.head_signs(cfg, [(-1, 0), (0, 2), (-1, 1)]) == (-1.0, 1.0, 0.0)
    dqn = drdqn.AgentConfig(method="dqn", bounded_heads=True)
    assert drdqn.head_signs(dqn, [(-1, 0), (-3, 0)]) == (-1.0,)
    assert drdqn.head_signs(dqn, [(-1, 0), (0, 3)]) == (0.0,)


def test_bounded_heads_never_cross_their_sign():
    cfg = drdqn.AgentConfig(hidden=(16,), bounded_heads=True, init_std=1.0)
    params = drdqn.init_params(jax.random.PRNGKey(0), cfg, 5, 3, 3, [(-1, 0), (0, 1), (-1, 1)])
    x = jax.random.normal(jax.random.PRNGKey(1), (500, 5)) * 10
    q = np.asarray(networks.q_values(params, x))
    assert (q[..., 0] <= 0).all() and (q[..., 1] >= 0).all()
    assert (q[..., 2] > 0).any() and (q[..., 2] < 0).any()
    # the bound is softplus of the raw output: far below zero it is the raw value
    raw = np.asarray(networks.q_values(params[:-1], x))
    np.testing.assert_allclose(q[..., 0], -np.logaddexp(0.0, -raw[..., 0]), rtol=1e-4,
                               atol=1e-5)
    np.testing.assert_array_equal(q[..., 2], raw[..., 2])


def test_bounded_heads_need_ranges_and_their_signs_do_not_train():
    cfg = drdqn.AgentConfig(hidden=(8,), bounded_heads=True, batch_size=4, buffer_size=4)
    with pytest.raises(ValueError, match="ranges"):
        drdqn.init_params(jax.random.PRNGKey(0), cfg, 4, 3, 2)
    params = drdqn.init_params(jax.random.PRNGKey(0), cfg, 4, 3, 2, [(-1, 0), (-1, 0)])
    rng = np.random.default_rng(0)
    batch = {
        "obs": jnp.asarray(rng.normal(size=(4, 4)), jnp.float32),
        "action": jnp.asarray([0, 1, 2, 0]),
        "reward": jnp.asarray(rng.normal(size=(4, 2)), jnp.float32),
        "next_obs": jnp.asarray(rng.normal(size=(4, 4)), jnp.float32),
        "next_action": jnp.asarray([0, 0, 0, 0]),
        "terminated": jnp.asarray([False] * 4),
    }
    opt = drdqn.make_optimizer(cfg)
    new, _, _ = drdqn.update(params, params, opt.init(params), batch, cfg, opt)
    np.testing.assert_array_equal(new[-1], params[-1])
    assert not np.array_equal(new[0][0], params[0][0])


def test_double_q_takes_the_online_argmax_and_the_target_values():
    cfg = drdqn.AgentConfig(hidden=(8,), double_q=True, gamma=0.5)
    online = drdqn.init_params(jax.random.PRNGKey(2), cfg, 4, 3, 2)
    target = drdqn.init_params(jax.random.PRNGKey(3), cfg, 4, 3, 2)
    rng = np.random.default_rng(1)
    batch = {
        "next_obs": jnp.asarray(rng.normal(size=(6, 4)), jnp.float32),
        "reward": jnp.asarray(rng.normal(size=(6, 2)), jnp.float32),
        "terminated": jnp.asarray([False, True, False, False, False, True]),
    }
    y = np.asarray(drdqn.td_targets(target, batch, cfg, online))
    q_on = np.asarray(networks.q_values(online, batch["next_obs"]), float)
    q_t = np.asarray(networks.q_values(target, batch["next_obs"]), float)
    for i in range(6):
        a = int(np.argmax(q_on[i].sum(-1)))
        boot = 0.0 if batch["terminated"][i] else 0.5
        np.testing.assert_allclose(y[i], batch["reward"][i] + boot * q_t[i, a], rtol=1e-5)
    # without double_q the action is the target's own argmax
    plain = np.asarray(drdqn.td_targets(target, batch, dataclasses.replace(cfg, double_q=False)))
    a_t = np.argmax(q_t.sum(-1), axis=-1)
    np.testing.assert_allclose(
        plain, batch["reward"] + 0.5 * (~np.asarray(batch["terminated"]))[:, None]
        * q_t[np.arange(6), a_t], rtol=1e-5,
    )


def test_autopilot_preset_is_the_documented_task():
    cfg = preset("autopilot")
    ec = cfg.env_config
    assert (ec.reference, ec.observation, ec.reward.shape, ec.reward.magnification) == (
        "family", "tracking", "gradual", 1.0)
    assert cfg.agent.double_q and cfg.agent.bounded_heads
    assert cfg.spec.obs_dim == 15
    thesis = preset("thesis")
    assert thesis.env_config.observation == "thesis" and not thesis.agent.double_q


def test_activity_presets_are_the_autopilot_and_its_manoeuvres_plus_the_activity_type():
    base, act = preset("autopilot"), preset("autopilot-activity")
    w = act.env_config.reward.activity_per_deg_s
    assert w == 0.002 and base.env_config.reward.activity_per_deg_s == 0.0
    assert act.replace(env_config=base.env_config) == base  # nothing else changes
    assert act.spec.reward_names[-1] == "elevator activity"
    # the type's range is the fastest step's price: one 0.1 deg increment per 0.05 s
    assert act.spec.reward_types[-1].low == pytest.approx(-w * 2.0)
    heads = preset("autopilot-activity-manoeuvres")
    assert heads.env_config == act.env_config
    assert heads.agent.manoeuvres == preset("autopilot-manoeuvres").agent.manoeuvres
