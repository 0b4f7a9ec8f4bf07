"""The lookahead observation (envs/reference_preview.py): theta_ref at fixed lead times ahead,
against a brute-force reading of the sampled reference, its names, its refusals, and what the
expected verification takes as known of the reference."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xrlflight.envs import citation as c
from xrlflight.envs import citation_continuations as cc
from xrlflight.envs import reference_preview as rp
from xrlflight.envs.references import ReferenceProfile
from xrlflight.runs.config import preset

# a step, then a ramp down: offsets grow with the lead along the ramp
PROFILE = ReferenceProfile("look", (0.0, 2.0, 5.0, 30.0), (1.0, 3.0, -2.0, -2.0))
LEADS_S = (0.5, 1.0, 2.0, 4.0)


def _env(**kw):
    cfg = c.CitationConfig(observation="lookahead", **kw)
    return c.make_citation_env(cfg, reference=PROFILE)


def _at(env, k):
    state, _ = c.reset_to_profile(0, env.params)
    state = dataclasses.replace(state, step=jnp.int32(k))
    return state


@given(st.integers(0, 600))
@settings(max_examples=40, deadline=None)
def test_the_lookahead_is_theta_ref_ahead_minus_now_over_ten_degrees(k):
    env = _env()
    ref_deg = PROFILE.sample(0.05, 600)  # the sampled reference, deg, 601 points
    got = np.asarray(rp.lookahead(_at(env, k), env.params), float)
    want = [1.0 - k / 600]
    for lead_s in LEADS_S:
        j = min(k + round(lead_s / 0.05), 600)  # after the time limit: its last value
        want.append(np.clip((ref_deg[j] - ref_deg[k]) / rp.PREVIEW_STEP_SCALE_DEG, -1, 1))
    np.testing.assert_allclose(got, want, atol=2e-6)


def test_the_observation_ends_with_the_lookahead_and_names_it():
    env = _env()
    assert env.spec.obs_names[8:] == ("time_to_go", "theta_ref_in_0.5s", "theta_ref_in_1s",
                                      "theta_ref_in_2s", "theta_ref_in_4s")
    state = _at(env, 30)  # 1.5 s: the step to 3 deg is 0.5 s ahead
    obs = np.asarray(c.observe(state, env.params), float)
    assert obs.shape == (13,)
    np.testing.assert_allclose(obs[8:], np.asarray(rp.lookahead(state, env.params)))
    assert obs[9] == pytest.approx(0.2, abs=1e-6)  # +2 deg in 0.5 s, over 10 deg
    assert obs[12] < 0  # 4 s ahead the ramp down is under way


def test_a_large_offset_is_clipped():
    big = ReferenceProfile("big", (0.0, 1.0, 30.0), (-6.0, 8.0, 8.0))
    env = c.make_citation_env(c.CitationConfig(observation="lookahead"), reference=big)
    out = np.asarray(rp.lookahead(_at(env, 0), env.params), float)
    assert out[1] == pytest.approx(0.0) and out[2:].tolist() == [1.0, 1.0, 1.0]


@pytest.mark.parametrize("leads, match", [
    ((0.5, 0.5), "distinct"), ((0.0,), "positive whole"), ((0.33,), "whole number"),
    ((), "distinct"),
])
def test_bad_leads_are_refused(leads, match):
    with pytest.raises(ValueError, match=match):
        c.make_citation_env(c.CitationConfig(observation="lookahead", lookahead_s=leads))


def test_the_expected_mode_takes_the_reference_as_known_up_to_the_longest_lead():
    env = _env()
    steps = np.array([0, 100, 590])
    known = cc.known_until_step(steps, np.array([40, 100, 10**6]), env.params)
    assert known.tolist() == [80, 180, 600]


def test_the_shapes_presets_observe_the_lookahead():
    for name in ("autopilot-sacd-shapes", "autopilot-sacd-shapes-activity"):
        cfg = preset(name)
        assert cfg.env_config.observation == "lookahead"
        assert cfg.env_config.reference == "shapes"
        assert cfg.spec.obs_dim == 13 and cfg.spec.continuous_action is not None


@given(st.floats(-14.0, 14.0), st.sampled_from([0.25, 0.5, 2.0]))
@settings(max_examples=30, deadline=None)
def test_the_fine_error_is_tanh_of_the_pitch_error_over_its_scale(theta_ref_deg, fine_deg):
    # a hold at theta_ref from trim: at step 0 the error is theta_ref - 0 exactly
    hold = ReferenceProfile("hold", (0.0, 30.0), (theta_ref_deg, theta_ref_deg))
    cfg = c.CitationConfig(observation="lookahead", fine_error_deg=fine_deg)
    env = c.make_citation_env(cfg, reference=hold)
    state, obs = c.reset_to_profile(0, env.params)
    assert env.spec.obs_names[-1] == "theta_error_fine" and obs.shape == (14,)
    assert float(obs[-1]) == pytest.approx(np.tanh(theta_ref_deg / fine_deg), abs=2e-5)
    # the component is appended last: the rest is the observation without it
    plain = c.make_citation_env(c.CitationConfig(observation="lookahead"), reference=hold)
    np.testing.assert_allclose(obs[:-1], c.reset_to_profile(0, plain.params)[1], atol=1e-7)


def test_a_fine_error_needs_a_positive_scale_or_none():
    with pytest.raises(ValueError, match="fine_error_deg"):
        c.CitationConfig(fine_error_deg=-0.5)
    thesis = c.make_citation_env(c.CitationConfig(fine_error_deg=1.0), reference=PROFILE)
    assert thesis.spec.obs_names[8:] == ("theta_error_fine",)  # on any observation
