"""The third aircraft: the JSBSim Cessna 172 (`envs/c172p.py`), nonlinear and linearised, as
the pitch task on another aircraft (trim, modes, presets, flight metrics from its limits)."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from xrlflight.envs import c172p, citation, jsbsim_linear, pitch_task, registry
from xrlflight.runs.config import preset

pytest.importorskip("jsbsim")


def test_both_models_are_registered_with_their_aircraft_named():
    assert {"c172p", "c172p-linear"} <= set(registry.names())
    for name in ("c172p", "c172p-linear"):
        spec = registry.env_spec(name)
        assert spec.name == name and "c172p" in spec.aircraft and "1500 m" in spec.aircraft
        assert spec.limit_values()["h_limit_m"] == 1400.0  # about its own trim


def test_trimmed_at_its_condition_with_a_phugoid_and_a_short_period():
    table = jsbsim_linear.mode_table(c172p.SIM)
    assert table["trim"]["h_m"] == pytest.approx(1500.0, abs=0.5)
    assert table["trim"]["V_m_s"] == pytest.approx(50.0, abs=0.05)
    assert c172p.SIM.alpha_min_deg < table["trim"]["alpha_deg"] < c172p.SIM.stall_alpha_deg
    modes = {m["name"]: m for m in table["modes"]}
    assert modes["short period"]["damping_ratio"] > 0.3
    assert 15.0 < modes["phugoid"]["period_s"] < 40.0 and modes["phugoid"]["damping_ratio"] > 0


def _fly(name, actions):
    cfg = registry.default_config(name).__class__(reference="scenario-1")
    env = registry.make_env(name, cfg)
    state, _ = env.reset(jax.random.PRNGKey(0), env.params)
    step = jax.jit(env.step)
    rows = []
    for a in actions:
        state, _, reward, terminated, _ = step(None, state, int(a), env.params)
        assert not bool(terminated) and np.all(np.isfinite(np.asarray(reward)))
        p = env.physical(state, env.params)
        rows.append([float(p[k]) for k in ("theta_deg", "q_deg_s", "V_m_s", "n_g")])
    return np.array(rows)


def test_the_linear_model_follows_the_nonlinear_aircraft_after_an_elevator_pulse():
    actions = [2] * 10 + [0] * 10 + [1] * 180  # +1 deg for 0.5 s, back, then held
    nonlinear, linear = _fly("c172p", actions), _fly("c172p-linear", actions)
    assert np.abs(nonlinear[:, 0] - linear[:, 0]).max() < 0.05  # theta, deg
    assert np.abs(nonlinear[:, 3] - linear[:, 3]).max() < 0.01  # n, g
    assert np.abs(nonlinear[:, 0] - nonlinear[0, 0]).max() > 0.2  # it did move


def test_presets_fly_the_autopilot_task_about_the_172s_trim():
    auto = preset("autopilot").env_config
    for name, env in (("c172p-autopilot", "c172p"), ("c172p-linear-autopilot", "c172p-linear")):
        cfg = preset(name)
        assert cfg.env == env
        e = cfg.env_config
        assert pitch_task.task_of(e).observation == auto.observation == "tracking"
        assert e.reward.shape == auto.reward.shape and e.reference == auto.reference
        assert (e.reward.h_limit_m, e.reward.h_break_m) == (1400.0, 1415.0)
        assert e.obs_bounds == c172p.OBS_BOUNDS


def test_moving_a_task_keeps_its_settings_and_follows_the_trim_where_left_at_defaults():
    src = citation.CitationConfig(observation="tracking", dt_s=0.05, episode_s=12.0)
    moved = pitch_task.on_aircraft(src, c172p.C172PLinearConfig)
    assert moved.observation == "tracking" and moved.episode_s == 12.0
    assert moved.reward.h_limit_m == 1400.0 and moved.obs_bounds == c172p.OBS_BOUNDS
    custom = citation.CitationConfig(
        reward=citation.RewardConfig(h_limit_m=1234.0, h_break_m=1250.0))
    assert pitch_task.on_aircraft(custom, c172p.C172PConfig).reward.h_limit_m == 1234.0
    with pytest.raises(ValueError, match="pitch task"):
        pitch_task.on_aircraft(src, dict)


def test_flight_metrics_read_the_172s_limits():
    from xrlflight.controllers.pid import PID, shipped_gains
    from xrlflight.flights.evaluate import flight_metrics, format_metrics
    from xrlflight.flights.flight import fly_controller

    env = registry.make_env("c172p-linear", c172p.C172PLinearConfig(reference="scenario-1"))
    m = flight_metrics(fly_controller(PID(shipped_gains()), env, "scenario-1"))
    assert "t_below_1415_s" in m and "t_below_1400_s" in m and "t_below_1915_s" not in m
    assert m["altitude_min_m"] > 1400.0
    text = format_metrics(m, limits=env.spec.limit_values())
    assert "below 1415 m" in text and "[0.7, 1.3] g" in text
