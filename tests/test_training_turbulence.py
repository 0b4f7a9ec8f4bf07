"""Training in turbulence: a family of Dryden intensities drawn per episode, flown by the
training loop only (envs/citation_disturbances.py, envs/citation.py `training_config`)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xrlflight.common import config_io
from xrlflight.envs import citation as c
from xrlflight.envs import citation_disturbances as d
from xrlflight.envs import registry
from xrlflight.runs import config as cfg_mod

P = d.Perturbations
SIGMA = 7.15


def disturbance(**perturbations) -> d.DisturbanceParams:
    prm = c.make_params(c.CitationConfig(perturbations=P(**perturbations)), "scenario-1")
    return prm.aircraft.disturbance


FIXED = disturbance(gust="dryden", turbulence_sigma_m_s=SIGMA)
DRAWN = disturbance(gust="dryden", turbulence_sigma_m_s=SIGMA, turbulence_sigma_drawn=True)


@jax.jit
def gusts(key, prm):
    """The gust (m/s) at every step of a 30 s episode from reset key `key`, and the episode's
    intensity share."""
    ds = d.initial_state(key, prm)

    def body(ds, k):
        _, ds2 = d.advance(jnp.zeros(6), ds, k, 0.05, prm)
        return ds2, d.gust_m_s(ds, k, 0.05, prm)

    return jax.lax.scan(body, ds, jnp.arange(600))[1], d.intensity_share(ds, prm)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_a_drawn_intensity_scales_the_same_air(seed):
    # The filter is linear in sigma: the drawn episode is the fixed-sigma episode of the same
    # key times its share, at every step, and the share stays in [0, 1).
    key = jax.random.PRNGKey(seed)
    w_fixed, one = gusts(key, FIXED)
    w_drawn, share = gusts(key, DRAWN)
    assert float(one) == 1.0
    assert 0.0 <= float(share) < 1.0
    np.testing.assert_allclose(np.asarray(w_drawn), float(share) * np.asarray(w_fixed),
                               rtol=1e-5, atol=1e-6)


def test_drawn_intensities_cover_calm_to_severe_uniformly():
    keys = jax.random.split(jax.random.PRNGKey(1), 400)
    w, share = jax.vmap(gusts, in_axes=(0, None))(keys, DRAWN)
    share = np.asarray(share)
    # uniform on [0, 1): mean 1/2, a quarter below 1/4 and above 3/4 (400 draws: +-0.05)
    assert share.mean() == pytest.approx(0.5, abs=0.05)
    assert np.mean(share < 0.25) == pytest.approx(0.25, abs=0.06)
    assert np.mean(share > 0.75) == pytest.approx(0.25, abs=0.06)
    # each episode's own sigma: its gusts' spread grows with its share (about share * SIGMA)
    spread = np.asarray(w).std(axis=1)
    assert np.corrcoef(share, spread)[0, 1] > 0.9
    assert np.median(spread / (share * SIGMA)) == pytest.approx(1.0, rel=0.2)


def test_the_draw_needs_dryden_and_a_truth_value():
    with pytest.raises(ValueError, match="turbulence_sigma_drawn.*dryden"):
        P(turbulence_sigma_drawn=True)
    with pytest.raises(ValueError, match="turbulence_sigma_drawn must be true or false"):
        P(gust="dryden", turbulence_sigma_drawn=1)
    with pytest.raises(config_io.ConfigError, match="turbulence_sigma_drawn"):
        config_io.from_dict(c.CitationConfig, {"perturbations": {"turbulence_sigma_drawn": 1}})


def test_training_flies_the_turbulence_and_every_flight_the_calm_aircraft():
    config = c.CitationConfig(training_turbulence_sigma_m_s=SIGMA)
    trained = registry.make_training_env("citation", config).params.aircraft.disturbance
    flown = registry.make_env("citation", config).params.aircraft.disturbance
    assert (trained.gust, trained.sigma_drawn) == ("dryden", True)
    assert (flown.gust, flown.sigma_drawn) == ("none", False)
    # the training aircraft is the configuration's own but for the air
    t = c.training_config(config)
    assert t.perturbations == P(gust="dryden", turbulence_sigma_m_s=SIGMA,
                                turbulence_sigma_drawn=True)
    assert dataclasses.replace(t, perturbations=P()) == dataclasses.replace(
        config, training_turbulence_sigma_m_s=0.0)
    # without it, training flies the configuration itself (perturbations included)
    still = c.CitationConfig(perturbations=P(elevator_effectiveness=0.8))
    assert c.training_config(still) is still


@pytest.mark.parametrize("value", [-0.5, float("nan"), 10.5, True, "7"])
def test_a_bad_training_intensity_is_refused_naming_it(value):
    with pytest.raises(ValueError, match="training_turbulence_sigma_m_s"):
        c.CitationConfig(training_turbulence_sigma_m_s=value)


def test_a_flight_in_other_air_keeps_the_training_air_apart():
    # a robustness case flies its own gust under an agent trained in turbulence: the
    # flight flies the case's air, the training loop its drawn Dryden family in its place
    case = P(gust="1-cosine", gust_amplitude_m_s=3.0, elevator_effectiveness=0.8)
    config = c.CitationConfig(training_turbulence_sigma_m_s=2.0, perturbations=case)
    assert registry.make_env("citation", config).params.aircraft.disturbance.gust == "1-cosine"
    trained = c.training_config(config).perturbations
    assert trained == dataclasses.replace(case, gust="dryden", turbulence_sigma_m_s=2.0,
                                          turbulence_sigma_drawn=True)


def test_the_turbulence_preset_trains_in_it_and_round_trips(tmp_path):
    cfg = cfg_mod.preset("autopilot-sacd-turbulence-finetune")
    assert cfg.env_config.training_turbulence_sigma_m_s == pytest.approx(SIGMA)
    assert cfg_mod.make_env(cfg).params.aircraft.disturbance.sigma_drawn
    path = config_io.save(cfg, tmp_path / "config.toml")
    assert config_io.load(cfg_mod.TrainConfig, path).env_config == cfg.env_config
    assert "autopilot-sacd-turbulence-finetune" in cfg_mod.PRESETS_NEEDING_INIT


QUARTER = disturbance(gust="dryden", turbulence_sigma_m_s=SIGMA, turbulence_sigma_drawn=True,
                      turbulent_episode_share=0.25)


def test_a_share_of_turbulent_episodes_leaves_the_others_calm():
    keys = jax.random.split(jax.random.PRNGKey(2), 800)
    w_all, share_all = jax.vmap(gusts, in_axes=(0, None))(keys, DRAWN)
    w, share = jax.vmap(gusts, in_axes=(0, None))(keys, QUARTER)
    share, share_all = np.asarray(share), np.asarray(share_all)
    turbulent = share > 0
    # a quarter of the episodes (800 draws: +-0.05), each with the intensity it would have
    # had with every episode turbulent (the same key, the same air), the rest calm throughout
    assert turbulent.mean() == pytest.approx(0.25, abs=0.05)
    np.testing.assert_array_equal(share[turbulent], share_all[turbulent])
    np.testing.assert_allclose(np.asarray(w)[turbulent], np.asarray(w_all)[turbulent])
    assert np.all(np.asarray(w)[~turbulent] == 0.0)


@pytest.mark.parametrize("value", [0.0, -0.1, 1.5, float("nan"), True])
def test_a_bad_share_of_turbulent_episodes_is_refused_naming_it(value):
    with pytest.raises(ValueError, match="turbulent_episode_share"):
        P(gust="dryden", turbulence_sigma_m_s=SIGMA, turbulence_sigma_drawn=True,
          turbulent_episode_share=value)
    with pytest.raises(ValueError, match="training_turbulent_episode_share"):
        c.CitationConfig(training_turbulence_sigma_m_s=SIGMA,
                         training_turbulent_episode_share=value)


def test_a_share_needs_drawn_turbulence_to_apply_to():
    with pytest.raises(ValueError, match="turbulent_episode_share.*turbulence_sigma_drawn"):
        P(gust="dryden", turbulence_sigma_m_s=SIGMA, turbulent_episode_share=0.5)
    with pytest.raises(ValueError, match="needs training_turbulence_sigma_m_s above 0"):
        c.CitationConfig(training_turbulent_episode_share=0.5)


def test_the_quarter_preset_trains_a_quarter_of_its_episodes_in_turbulence(tmp_path):
    name = "autopilot-sacd-turbulence-quarter-finetune"
    cfg = cfg_mod.preset(name)
    severe = cfg_mod.preset("autopilot-sacd-turbulence-finetune")
    assert cfg.env_config == dataclasses.replace(severe.env_config,
                                                 training_turbulent_episode_share=0.25)
    trained = cfg_mod.make_env(cfg).params.aircraft.disturbance
    assert trained.sigma_drawn and trained.turbulent_share == 0.25
    flown = registry.make_env(cfg.env, cfg.env_config).params.aircraft.disturbance
    assert (flown.gust, flown.turbulent_share) == ("none", 1.0)
    path = config_io.save(cfg, tmp_path / "config.toml")
    assert config_io.load(cfg_mod.TrainConfig, path).env_config == cfg.env_config
    assert name in cfg_mod.PRESETS_NEEDING_INIT


def test_the_held_temperature_preset_is_the_severe_one_with_its_temperature_held(tmp_path):
    name = "autopilot-sacd-turbulence-held-temperature-finetune"
    cfg = cfg_mod.preset(name)
    severe = cfg_mod.preset("autopilot-sacd-turbulence-finetune")
    assert cfg.env_config == severe.env_config and not cfg.agent.sacd.learn_alpha
    assert cfg.agent == dataclasses.replace(
        severe.agent, sacd=dataclasses.replace(severe.agent.sacd, learn_alpha=False))
    path = config_io.save(cfg, tmp_path / "config.toml")
    assert config_io.load(cfg_mod.TrainConfig, path) == cfg
    assert name in cfg_mod.PRESETS_NEEDING_INIT
