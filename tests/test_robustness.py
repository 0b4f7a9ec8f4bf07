"""Robustness cases as environment options: each perturbation changes what it should and nothing
else, the defaults change nothing, bad values are refused, and the evaluation runs."""

import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import xrlflight
from xrlflight.cli import main
from xrlflight.common import config_io
from xrlflight.envs import citation as c
from xrlflight.envs import citation_disturbances as d
from xrlflight.envs import citation_model as model
from xrlflight.envs.linear_aircraft import LinearState
from xrlflight.flights import robustness as rb

# The thesis agent, named by its file (the default shipped agent may change).
AGENT = str(Path(xrlflight.__file__).parent / "data" / "agents" / "citation-drdqn" / "agent.npz")

P = d.Perturbations
DEG = np.pi / 180


def params(**perturbations):
    return c.make_params(c.CitationConfig(perturbations=P(**perturbations)), "scenario-1")


def fly_fixed(prm, actions, key=0):
    """States, observations and rewards of a fixed action sequence from reset(key)."""

    def body(state, a):
        new, obs, reward, *_ = c.step(None, state, a, prm)
        return new, (new, obs, reward)

    state0, obs0 = c.reset(jax.random.PRNGKey(key), prm)
    _, (states, obs, rewards) = jax.lax.scan(body, state0, jnp.asarray(actions, jnp.int32))
    return state0, obs0, states, obs, rewards


ACTIONS = np.random.default_rng(0).integers(0, 3, size=600)
# Near trim for the whole episode (no observation clipped): the elevator dithers.
DITHER = np.tile([2, 0, 0, 2], 150)


# ---- the defaults change nothing ------------------------------------------------------------


def test_defaults_are_the_unperturbed_model_bit_for_bit():
    prm = c.make_params(c.CitationConfig(), "scenario-1")
    phi, gam = model.discretise()
    ac = prm.aircraft
    np.testing.assert_array_equal(np.asarray(ac.phi), np.asarray(jnp.asarray(phi, ac.phi.dtype)))
    np.testing.assert_array_equal(np.asarray(prm.aircraft.gamma), np.asarray(jnp.asarray(gam[:, 0],
                                                                                prm.aircraft.phi.dtype)))
    np.testing.assert_array_equal(np.asarray(prm.aircraft.d), np.asarray(jnp.asarray(model.D[:, 0],
                                                                            prm.aircraft.d.dtype)))
    assert prm.aircraft.disturbance.gust == "none" and not prm.aircraft.disturbance.random
    # every step is the plain linear map, and the observation carries no noise
    step, plain = jax.jit(c.step), jax.jit(lambda x, de: ac.phi @ x + ac.gamma * de)
    state, obs = c.reset(jax.random.PRNGKey(0), prm)
    for a in ACTIONS[:100]:
        new, obs, *_ = step(None, state, int(a), prm)
        np.testing.assert_array_equal(np.asarray(new.plant.x), np.asarray(plain(state.plant.x,
                                                                          new.delta_e_rad)))
        np.testing.assert_array_equal(np.asarray(obs), np.asarray(jax.jit(c.observe)(new, prm)))
        np.testing.assert_array_equal(np.asarray(new.plant.disturbance.dryden), 0.0)
        np.testing.assert_array_equal(np.asarray(new.plant.disturbance.key),
                                      np.asarray(state.plant.disturbance.key))
        state = new


def test_a_state_built_without_disturbances_still_steps():
    prm = c.make_params()
    s, _ = c.reset_to_profile(0, prm)
    bare = c.CitationState(plant=LinearState(x=s.plant.x), delta_e_rad=s.delta_e_rad, step=s.step,
                          profile=s.profile)
    a = c.step(None, s, 2, prm)
    b = c.step(None, bare, 2, prm)
    np.testing.assert_array_equal(np.asarray(a[1]), np.asarray(b[1]))


# ---- each perturbation ----------------------------------------------------------------------


def test_elevator_effectiveness_halves_the_elevator_and_nothing_else():
    nominal, half = params(), params(elevator_effectiveness=0.5)
    np.testing.assert_array_equal(np.asarray(nominal.aircraft.phi), np.asarray(half.aircraft.phi))
    s0, _ = c.reset_to_profile(0, nominal)
    full_step, half_step = c.step(None, s0, 2, nominal)[0], c.step(None, s0, 2, half)[0]
    q_full, q_half = float(full_step.plant.x[model.IQ]), float(half_step.plant.x[model.IQ])
    assert q_full < 0  # a positive increment pitches the nose down at once
    assert q_half == pytest.approx(0.5 * q_full, rel=1e-6)
    n_trim = model.TRIM.n_g
    n_full = float(c.physical(full_step, nominal)["n_g"]) - n_trim
    n_half = float(c.physical(half_step, half)["n_g"]) - n_trim
    assert n_half == pytest.approx(0.5 * n_full, rel=1e-4)


@pytest.mark.parametrize("name", ["pitch_stiffness_scale", "pitch_damping_scale"])
def test_derivative_scales_change_one_entry_and_rediscretise(name):
    a, b, dd = d.perturbed_matrices(P(**{name: 1.3}))
    entry = (model.IQ, model.IALPHA) if name == "pitch_stiffness_scale" else (model.IQ, model.IQ)
    assert a[entry] == pytest.approx(1.3 * model.A[entry])
    changed = np.argwhere(a != model.A)
    assert [tuple(e) for e in changed] == [entry]
    np.testing.assert_array_equal(b, model.B)
    np.testing.assert_array_equal(dd, model.D)
    prm = params(**{name: 1.3})
    phi, _ = model.discretise(0.05, 5, a, b)
    np.testing.assert_allclose(np.asarray(prm.aircraft.phi), phi, rtol=1e-6, atol=1e-7)


def test_short_period_moves_the_expected_way():
    base = d.short_period(P())
    assert base.natural_frequency_rad_s == pytest.approx(3.278, abs=1e-3)
    assert base.damping_ratio == pytest.approx(0.526, abs=1e-3)
    stiff, soft = d.short_period(P(pitch_stiffness_scale=1.3)), d.short_period(
        P(pitch_stiffness_scale=0.7))
    assert soft.natural_frequency_rad_s < base.natural_frequency_rad_s < (
        stiff.natural_frequency_rad_s)
    damped, loose = d.short_period(P(pitch_damping_scale=1.3)), d.short_period(
        P(pitch_damping_scale=0.7))
    # more damping: a faster decay (2 zeta wn = -(M_q + Z_alpha) grows with |M_q|)
    assert -damped.eigenvalue.real > -base.eigenvalue.real > -loose.eigenvalue.real
    assert loose.damping_ratio < base.damping_ratio < damped.damping_ratio


def test_sensor_noise_has_its_sigma_and_leaves_the_truth_alone():
    quiet, noisy = params(), params(q_noise_deg_s=0.1, theta_noise_deg=0.2)
    _, obs0_q, states_q, obs_q, r_q = fly_fixed(quiet, DITHER, key=3)
    _, obs0_n, states_n, obs_n, r_n = fly_fixed(noisy, DITHER, key=3)
    assert np.abs(np.asarray(obs_q)).max() < 0.9
    np.testing.assert_array_equal(np.asarray(r_q), np.asarray(r_n))
    np.testing.assert_array_equal(np.asarray(states_q.plant.x), np.asarray(states_n.plant.x))
    dev = (np.asarray(obs_n) - np.asarray(obs_q)) / np.asarray(noisy.obs_scale) / DEG  # deg
    assert np.std(dev[:, 1]) == pytest.approx(0.1, rel=0.1)  # q, deg/s
    assert np.std(dev[:, 4]) == pytest.approx(0.2, rel=0.1)  # theta
    np.testing.assert_allclose(dev[:, 0], -dev[:, 4], atol=1e-3)  # theta_error sees it too
    np.testing.assert_allclose(dev[:, [2, 3, 5, 6, 7]], 0.0, atol=1e-9)
    assert abs(np.corrcoef(dev[1:, 1], dev[:-1, 1])[0, 1]) < 0.15  # independent per step
    assert not np.array_equal(np.asarray(obs0_q), np.asarray(obs0_n))  # reset's obs is sensed
    # reproducible from the reset key, another key another realisation
    again = fly_fixed(noisy, DITHER, key=3)[3]
    other = fly_fixed(noisy, DITHER, key=4)[3]
    np.testing.assert_array_equal(np.asarray(again), np.asarray(obs_n))
    assert not np.array_equal(np.asarray(other), np.asarray(obs_n))


def test_noise_is_a_function_of_the_state_so_continuations_agree():
    """A continuation from a recorded state (key None) sees the noise the flight saw."""
    prm = params(theta_noise_deg=0.5, gust="dryden", turbulence_sigma_m_s=2.0)
    _, _, states, obs, _ = fly_fixed(prm, ACTIONS, key=5)
    s10 = jax.tree_util.tree_map(lambda a: a[10], states)
    cont, obs11, *_ = c.step(None, s10, int(ACTIONS[11]), prm)
    np.testing.assert_array_equal(np.asarray(obs11), np.asarray(obs[11]))
    np.testing.assert_array_equal(np.asarray(cont.plant.disturbance.dryden),
                                  np.asarray(states.plant.disturbance.dryden[11]))


def test_one_minus_cosine_peaks_at_its_middle_and_is_zero_outside():
    u, start, duration = 6.0, 10.0, 2.5
    t = np.linspace(0.0, 20.0, 4001)
    w = np.asarray(d.one_minus_cosine_m_s(t, u, start, duration))
    assert w.max() == pytest.approx(u)
    assert t[np.argmax(w)] == pytest.approx(start + duration / 2, abs=0.01)
    outside = (t < start) | (t > start + duration)
    np.testing.assert_array_equal(w[outside], 0.0)
    assert np.all(w[~outside] >= 0)


def test_gust_enters_the_aerodynamic_rows_and_the_load_factor():
    col = d.gust_input_column(model.A)[:, 0]
    np.testing.assert_array_equal(col[[model.IQ, model.IV, model.IALPHA]],
                                  model.A[[model.IQ, model.IV, model.IALPHA], model.IALPHA])
    np.testing.assert_array_equal(col[[model.ITHETA, model.IH, model.IXE]], 0.0)
    prm = params(gust="1-cosine", gust_amplitude_m_s=5.0, gust_start_s=2.0)
    _, _, states, _, _ = fly_fixed(prm, np.ones(600))  # elevator held at trim
    x = np.asarray(states.plant.x)
    k_start = int(round(2.0 / 0.05))
    np.testing.assert_array_equal(x[: k_start - 1], 0.0)  # nothing before the gust
    assert np.abs(x[k_start + 5]).max() > 0
    # the load factor at a state carries the gust's lift on top of C x + D u
    k = k_start + int(round(prm.aircraft.disturbance.cosine[2] / 2 / 0.05))  # the gust's middle
    s = jax.tree_util.tree_map(lambda a: a[k - 1], states)
    n = float(c.physical(s, prm)["n_g"])
    plain = float(c.outputs(s.plant.x, s.delta_e_rad, prm)[model.YN])
    w = float(d.gust_m_s(s.plant.disturbance, s.step, 0.05, prm.aircraft.disturbance))
    assert w == pytest.approx(5.0, rel=0.01)
    assert n - plain == pytest.approx(model.C[model.YN, model.IALPHA] * w / 90.0, rel=1e-4)


def test_dryden_filter_is_stationary_with_its_sigma():
    phi, drive, start, out = d.dryden_filter(2.0, d.DRYDEN_SCALE_LENGTH_M, 90.0, 0.05)
    p_stat = start @ start.T
    assert out @ p_stat @ out == pytest.approx(4.0, rel=1e-9)
    np.testing.assert_allclose(phi @ p_stat @ phi.T + drive @ drive.T, p_stat, rtol=1e-9,
                               atol=1e-9)


def test_dryden_turbulence_has_about_its_sigma_and_is_reproducible():
    prm = params(gust="dryden", turbulence_sigma_m_s=2.0).aircraft.disturbance

    @jax.jit
    def gusts(key):
        ds = d.initial_state(key, prm)

        def body(ds, k):
            _, ds2 = d.advance(jnp.zeros(6), ds, k, 0.05, prm)
            return ds2, d.gust_m_s(ds, k, 0.05, prm)

        return jax.lax.scan(body, ds, jnp.arange(600))[1]

    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    w = np.asarray(jax.vmap(gusts)(keys))  # [64 episodes, 30 s]
    assert np.std(w) == pytest.approx(2.0, rel=0.15)
    assert abs(np.mean(w)) < 0.3
    np.testing.assert_array_equal(np.asarray(gusts(keys[3])), w[3])
    assert not np.array_equal(w[3], w[4])


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("elevator_effectiveness", 0.0), ("elevator_effectiveness", -0.5),
        ("pitch_stiffness_scale", 0.0), ("pitch_damping_scale", -1.0),
        ("q_noise_deg_s", -0.1), ("theta_noise_deg", float("nan")),
        ("gust", "gale"), ("turbulence_sigma_m_s", -1.0), ("turbulence_scale_length_m", 0.0),
        ("gust_length_m", 0.0), ("gust_start_s", -1.0), ("gust_amplitude_m_s", float("inf")),
        ("elevator_effectiveness", True),
    ],
)
def test_bad_values_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"perturbations.{field}"):
        P(**{field: value})
    with pytest.raises(config_io.ConfigError, match=field):
        config_io.from_dict(c.CitationConfig, {"perturbations": {field: value}})


def test_gym_face_draws_a_key_for_noise():
    from xrlflight.envs import gym as xg

    cfg = c.CitationConfig(perturbations=P(theta_noise_deg=0.5))
    env = xg.make("citation", reference="scenario-1", config=cfg)
    a, _ = env.reset(seed=1, options={"profile": 0})
    b, _ = env.reset(seed=2, options={"profile": 0})
    again, _ = env.reset(seed=1, options={"profile": 0})
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(a, again)


# ---- the evaluation -------------------------------------------------------------------------


def test_shipped_cases_and_their_sources():
    cases = rb.load_case_set("robustness")
    by = {case.name: case.perturbations for case in cases.cases}
    assert cases.baseline == "nominal" and by["nominal"] == P()
    assert set(by) >= {"elevator-0.5", "sensor-noise", "stiffness+30", "stiffness-30",
                       "damping+30", "damping-30", "gust-1-cosine", "dryden-light",
                       "dryden-moderate"}
    light = d.milspec_sigma_w_m_s("light", 2000.0)
    assert by["dryden-light"].turbulence_sigma_m_s == pytest.approx(light, abs=0.01)
    assert by["dryden-moderate"].turbulence_sigma_m_s == pytest.approx(
        d.milspec_sigma_w_m_s("moderate", 2000.0), abs=0.01)
    for name in ("dryden-light", "dryden-moderate"):
        assert by[name].turbulence_scale_length_m == pytest.approx(d.DRYDEN_SCALE_LENGTH_M,
                                                                   abs=0.01)
    assert by["gust-1-cosine"].gust_amplitude_m_s == pytest.approx(3 * light, abs=0.05)
    assert by["gust-1-cosine"].gust_length_m == pytest.approx(d.GUST_LENGTH_M, abs=0.01)


def test_the_turbulence_cases_are_every_milspec_intensity():
    cases = rb.load_case_set("turbulence")
    by = {case.name: case.perturbations for case in cases.cases}
    assert cases.baseline == "nominal" and by["nominal"] == P()
    shared = {c.name: c.perturbations for c in rb.load_case_set("robustness").cases}
    for severity in ("light", "moderate", "severe"):
        case = by[f"dryden-{severity}"]
        assert case.gust == "dryden"
        assert case.turbulence_sigma_m_s == pytest.approx(
            d.milspec_sigma_w_m_s(severity, 2000.0), abs=0.01)
        assert case.turbulence_scale_length_m == pytest.approx(d.DRYDEN_SCALE_LENGTH_M,
                                                               abs=0.01)
        if severity != "severe":  # the same cases as the robustness file's
            assert case == shared[f"dryden-{severity}"]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('name="x"\nsuite="s"\nbaseline="a"\n[[case]]\nname="a"\nflaps=1\n', "flaps"),
        ('name="x"\nsuite="s"\nbaseline="a"\n[[case]]\nname="a"\ngust="gale"\n', "gust"),
        ('name="x"\nsuite="s"\nbaseline="b"\n[[case]]\nname="a"\n', "baseline"),
        ('name="x"\nsuite="s"\nbaseline="a"\n[[case]]\nname="a"\n[[case]]\nname="a"\n', "twice"),
        ('name="x"\nsuite="s"\nbaseline="a"\n', "no cases"),
    ],
)
def test_bad_case_files(text, match):
    with pytest.raises(rb.CaseFileError, match=match):
        rb.parse_case_set(text, source="t.toml")


def test_loss_of_control_measure_skips_the_first_second_after_each_step():
    n = 200
    ref = np.zeros(n)
    ref[100:] = 5.0  # a step at state 100 (t = 5 s)
    err = np.zeros(n)
    err[0:19] = 30.0  # the start counts as a step: its first second is left out
    err[100:119] = 20.0  # within the first second after the step: left out
    assert rb.settled_error_max_deg(ref, err, 0.05) == 0.0
    err[120] = 11.0  # one second after it: counted
    assert rb.settled_error_max_deg(ref, err, 0.05) == 11.0
    # a level shorter than two seconds: its first half is left out, its second half counted
    assert rb.settled_error_max_deg(ref[:15], err[:15], 0.05) == 30.0
    assert rb.settled_error_max_deg(ref[:1], err[:1], 0.05) is None


def test_loss_of_control_fires_on_a_reference_that_changes_every_half_second():
    ref = np.repeat(np.arange(20) % 2 * 4.0, 10)  # a new level every 10 states (0.5 s)
    err = np.zeros_like(ref)
    err[8] = 12.0  # late in the first level: counted
    assert rb.settled_error_max_deg(ref, err, 0.05) == 12.0
    err[8], err[12] = 0.0, 12.0  # early in the second level: left out
    assert rb.settled_error_max_deg(ref, err, 0.05) == 0.0


def test_robustness_command_on_a_tiny_subset(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "r.json"
    argv = ["robustness", "--agent", AGENT, "--profiles", "1", "--only", "elevator-0.5",
            "--json", "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    assert json.loads(out.read_text()) == got
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]  # nothing else written
    assert [case["name"] for case in got["cases"]] == ["nominal", "elevator-0.5"]
    assert got["controllers"] == ["agent", "PID"]  # side by side, in the same air
    for case in got["cases"]:
        for res in case["controllers"].values():
            assert res["summary"]["profiles"] == 1 and res["summary"]["control_lost_count"] == 0
    nominal = got["cases"][0]["controllers"]["agent"]
    assert nominal["cost"]["theta_error_mean_deg"] == 0.0
    half = got["cases"][1]["controllers"]["agent"]
    assert half["cost"]["theta_error_mean_deg"] == pytest.approx(
        half["summary"]["mean"]["theta_error_mean_deg"]
        - nominal["summary"]["mean"]["theta_error_mean_deg"])
    table = rb.format_table(got)
    assert "elevator-0.5" in table and "none, under every case" in table


def test_robustness_command_prints_the_table(capsys):
    argv = ["robustness", "--agent", AGENT, "--profiles", "1", "--only", "sensor-noise",
            "--no-pid", "--no-progress"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "drdqn agent (shipped: thesis)" in out and "suite pitch-family, 1 profiles" in out
    assert out.count("\n") == 5  # the header, the heads, two cases, the verdict


def test_unknown_case_is_a_clear_error(capsys):
    assert main(["robustness", "--only", "hurricane", "--no-pid"]) == 2
    assert "unknown case 'hurricane'" in capsys.readouterr().err


def test_perturbed_refuses_an_environment_without_cases():
    from xrlflight.runs.agent_file import load_agent

    agent = load_agent(AGENT)
    other = dataclasses.replace(agent, config=agent.config.replace(env="cliffworld",
                                                                   env_config=None))
    with pytest.raises(ValueError, match="no robustness cases"):
        rb.perturbed(other, P())
