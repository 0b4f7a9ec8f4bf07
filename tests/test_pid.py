"""The PID baseline (xrlflight.controllers.pid), its tuning and its commands."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.cli import main
from xrlflight.common.config_io import ConfigError
from xrlflight.controllers import pid, pid_tuning
from xrlflight.envs.citation import CitationConfig, make_citation_env
from xrlflight.envs.references import ReferenceProfile
from xrlflight.flights.evaluate import flight_metrics
from xrlflight.flights.flight import fly_controller

GAINS = pid.PIDGains(
    kp_deg_per_deg=2.0, ki_deg_per_deg_s=0.5, kq_deg_per_deg_s=1.0, q_max_deg_s=2.0,
    kn_deg_per_g=5.0, n_low_g=0.75, n_high_g=1.25, kh_deg_per_m=0.1, h_guard_m=1900.0,
    integral_limit_deg_s=3.0, deadband_deg=0.05,
)
INCREMENTS = (-0.1, 0.0, 0.1)
# Level flight at trim, 2000 m: nothing to correct.
TRIM = {"theta_error_deg": 0.0, "q_deg_s": 0.0, "theta_deg": 3.222, "alpha_deg": 3.222,
        "h_m": 2000.0, "n_g": 0.995, "delta_e_deg": -1.632}


def _act(gains, **sensed):
    """(action index, command deg, parts) of the law at `sensed` (TRIM elsewhere), engaged at
    trim with no integral."""
    s = {k: jnp.asarray(v) for k, v in {**TRIM, **sensed}.items()}
    memory = pid.engage({"delta_e_deg": jnp.asarray(TRIM["delta_e_deg"])})
    parts = pid.law(gains, s, memory)
    action = pid.quantise(parts["command_deg"], s["delta_e_deg"], INCREMENTS, gains.deadband_deg)
    return int(action), float(parts["command_deg"]), parts


# ---- the law's signs (positive elevator pitches the nose down) ----------------------------


def test_a_positive_pitch_error_pitches_up_with_a_negative_increment():
    action, command, _ = _act(GAINS, theta_error_deg=2.0)
    assert command < TRIM["delta_e_deg"] and INCREMENTS[action] < 0
    action, command, _ = _act(GAINS, theta_error_deg=-2.0)
    assert command > TRIM["delta_e_deg"] and INCREMENTS[action] > 0
    assert _act(GAINS)[0] == INCREMENTS.index(0.0)  # at trim: hold


def test_pitch_rate_is_damped_and_the_limiter_pushes_back_into_the_band():
    assert INCREMENTS[_act(GAINS, q_deg_s=1.0)[0]] > 0  # nose rising: push
    high, _, parts = _act(GAINS.replace(kp_deg_per_deg=0.0), n_g=1.35)
    assert float(parts["excess_g"]) == pytest.approx(0.1) and INCREMENTS[high] > 0
    low, _, parts = _act(GAINS.replace(kp_deg_per_deg=0.0), n_g=0.65)
    assert float(parts["excess_g"]) == pytest.approx(-0.1) and INCREMENTS[low] < 0
    assert float(_act(GAINS, n_g=1.2)[2]["excess_g"]) == 0.0  # inside the band: no say


def test_the_proportional_demand_is_capped_at_the_rate_limit():
    _, small, _ = _act(GAINS, theta_error_deg=0.5)
    _, big, _ = _act(GAINS, theta_error_deg=10.0)
    _, bigger, _ = _act(GAINS, theta_error_deg=14.0)
    cap = GAINS.kq_deg_per_deg_s * GAINS.q_max_deg_s
    assert TRIM["delta_e_deg"] - small == pytest.approx(GAINS.kp_deg_per_deg * 0.5)
    assert TRIM["delta_e_deg"] - big == pytest.approx(cap) and bigger == pytest.approx(big)


def test_the_altitude_guard_replaces_a_descent_below_its_floor():
    # Descending (gamma -3 deg) 10 m above the guard: the floor allows -1 deg, so the error
    # becomes the guard's 2 deg nose up although the reference asks for nothing.
    _, _, parts = _act(GAINS, theta_deg=0.222, h_m=1910.0)
    assert float(parts["error_deg"]) == pytest.approx(2.0, abs=1e-4)
    _, _, parts = _act(GAINS, theta_deg=0.222, h_m=1990.0)  # high above: the reference rules
    assert float(parts["error_deg"]) == 0.0


# ---- the quantiser -------------------------------------------------------------------------


def test_the_quantiser_picks_the_nearest_valid_increment_or_holds_in_the_dead_band():
    rng = np.random.default_rng(0)
    gap = rng.uniform(-1.0, 1.0, 2000)
    de = rng.uniform(-10.0, 10.0, 2000)
    actions = np.asarray(pid.quantise(de + gap, de, INCREMENTS, 0.05))
    assert actions.dtype == np.int32 and set(np.unique(actions)) <= {0, 1, 2}
    inc = np.asarray(INCREMENTS)
    nearest = np.abs(gap[:, None] - inc).argmin(-1)
    outside = np.abs(gap) > 0.05 + 1e-6
    np.testing.assert_array_equal(actions[outside], nearest[outside])
    assert (actions[np.abs(gap) < 0.05 - 1e-6] == 1).all()
    wide = np.asarray(pid.quantise(de + gap, de, INCREMENTS, 0.3))
    assert (wide[np.abs(gap) < 0.3 - 1e-6] == 1).all() and (wide[gap > 0.31] == 2).all()


# ---- the integrator --------------------------------------------------------------------------


def _integrate(gains, error, gap, excess=0.0, integral=0.0, capped=False):
    memory = pid.PIDMemory(integral_deg_s=jnp.asarray(integral), delta_e0_deg=jnp.asarray(-1.6))
    parts = {"error_deg": jnp.asarray(error), "excess_g": jnp.asarray(excess),
             "capped": jnp.asarray(capped), "command_deg": jnp.asarray(-1.0 + gap)}
    return float(pid.integrate(gains, memory, parts, jnp.asarray(-1.0), 0.1, 0.05).integral_deg_s)


def test_the_integrator_grows_while_the_actuator_follows_and_holds_when_it_cannot():
    assert _integrate(GAINS, 2.0, gap=-0.05) == pytest.approx(0.1)  # follows: e * dt
    assert _integrate(GAINS, 2.0, gap=-0.5, integral=1.0) == 1.0  # nose-up, lagging: held
    assert _integrate(GAINS, -2.0, gap=-0.5, integral=1.0) == pytest.approx(0.9)  # unwinds
    assert _integrate(GAINS, -2.0, gap=0.5, integral=-1.0) == -1.0  # nose-down, lagging
    assert _integrate(GAINS, 2.0, gap=0.0, excess=0.1, integral=1.0) == 1.0  # limiter: held
    assert _integrate(GAINS, -2.0, gap=0.0, excess=0.1, integral=1.0) == pytest.approx(0.9)
    assert _integrate(GAINS, 2.0, gap=0.0, capped=True, integral=1.0) == 1.0  # cap: held
    assert _integrate(GAINS, 2.0, gap=0.0, integral=2.99) == GAINS.integral_limit_deg_s


def test_a_large_step_does_not_wind_the_integrator_up():
    """A 10 deg step: while the elevator runs and the cap holds the pitch rate, I is held; it
    ends far below the error's plain integral and within its clamp."""
    env = make_citation_env(reference=ReferenceProfile("up", (0.0, 30.0), (10.0, 10.0)))
    fly = jax.jit(lambda gains: pid.fly_one(gains, jax.random.PRNGKey(0), env))
    traj = fly(GAINS)
    integral = np.asarray(traj.memory.integral_deg_s)
    error = np.abs(np.asarray(env.sensed(traj.obs, env.params)["theta_error_deg"]))
    plain = np.cumsum(error) * env.spec.dt_s
    assert integral.shape == (env.max_steps + 1,)
    assert np.abs(integral).max() <= GAINS.integral_limit_deg_s
    assert np.abs(integral[:100]).max() < 0.1 * plain[99]  # the first 5 s: the rate-limited climb
    free = GAINS.replace(integral_limit_deg_s=1e9)
    free_integral = np.asarray(fly(free).memory.integral_deg_s)
    assert np.abs(free_integral).max() < 0.1 * plain[-1]


# ---- flights -----------------------------------------------------------------------------


def test_the_shipped_pid_tracks_scenario_1_within_the_band_on_both_observations():
    gains = pid.shipped_gains()
    flights = [
        fly_controller(pid.PID(gains),
                       make_citation_env(CitationConfig(observation=o), "scenario-1"),
                       "scenario-1")
        for o in ("thesis", "tracking")
    ]
    m = flight_metrics(flights[0])
    assert m["theta_error_mean_deg"] < 1.0 and m["load_factor_outside_share"] <= 0.02
    assert m["t_below_1900_s"] is None
    f = flights[0]
    assert f.q is None and f.n_steps == 600 and set(np.unique(f.action)) <= {0, 1, 2}
    np.testing.assert_array_equal(f.action, flights[1].action)  # it reads the same sensors


def test_the_pid_refuses_an_environment_without_sensed_readings():
    from xrlflight.envs.cliffworld import make_cliffworld

    with pytest.raises(ValueError, match="no sensed readings"):
        fly_controller(pid.PID(GAINS), make_cliffworld(), "cliffworld")
    assert not pid.can_fly(make_cliffworld())


# ---- the gains file ----------------------------------------------------------------------------


def test_the_gains_file_round_trips(tmp_path):
    path = pid.save_gains(tmp_path / "g.toml", GAINS, ["made by a test"])
    text = path.read_text()
    assert text.startswith(pid.GAINS_HEADER + "\n# made by a test\n")
    assert pid.load_gains(path) == GAINS


def test_the_shipped_gains_say_what_produced_them():
    text = pid.shipped_gains_path().read_text()
    assert "produced by: xrlflight tune-pid" in text and "never on an evaluation suite" in text
    assert pid.check_gains(pid.shipped_gains()) == pid.shipped_gains()


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda t: t.replace("kp_deg_per_deg = 2.0\n", ""), "missing gain 'kp_deg_per_deg'"),
        (lambda t: t + "colour = 1\n", "unknown setting 'colour'"),
        (lambda t: t.replace("kq_deg_per_deg_s = 1.0", 'kq_deg_per_deg_s = "x"'),
         "kq_deg_per_deg_s: expected a number"),
        (lambda t: t.replace("ki_deg_per_deg_s = 0.5", "ki_deg_per_deg_s = -0.5"),
         "ki_deg_per_deg_s must be >= 0"),
        (lambda t: t.replace("n_low_g = 0.75", "n_low_g = 1.5"), "n_low_g .* below n_high_g"),
        (lambda t: t.replace("kn_deg_per_g = 5.0", "kn_deg_per_g = nan"),
         "kn_deg_per_g must be a finite number"),
        (lambda t: t + "[x\n", "not valid TOML"),
    ],
)
def test_a_malformed_gains_file_names_the_file_and_the_key(tmp_path, edit, match):
    path = tmp_path / "bad.toml"
    path.write_text(edit(pid.gains_toml(GAINS)))
    with pytest.raises(ConfigError, match=match) as err:
        pid.load_gains(path)
    assert str(path) in str(err.value)


# ---- tuning --------------------------------------------------------------------------------


def test_compass_tries_step_each_field_both_ways_and_stay_valid():
    point = GAINS.replace(ki_deg_per_deg_s=0.0)
    tries = pid_tuning.compass_tries(point, 1.0)
    moved = [[n for n in pid_tuning.SEARCH if getattr(t, n) != getattr(point, n)] for t in tries]
    assert all(len(m) == 1 for m in moved)
    # every field twice, but ki once: the step below 0 is left out
    assert len(tries) == 2 * len(pid_tuning.SEARCH) - 1
    assert [t.ki_deg_per_deg_s for t in tries if moved[tries.index(t)] == ["ki_deg_per_deg_s"]
            ] == [0.05]
    kp = sorted(t.kp_deg_per_deg for t in tries if t.kp_deg_per_deg != point.kp_deg_per_deg)
    assert kp == pytest.approx([2.0 / 1.5, 3.0], rel=1e-3)


def test_tuning_scores_a_better_gain_set_lower():
    from xrlflight.runs.config import preset

    cfg = preset("autopilot")
    envs, names = pid_tuning.training_envs(cfg.env, cfg.env_config, 1)
    assert names == ["random-0"]
    score = pid_tuning.make_scorer(envs, chunk=4)
    s = score([pid.shipped_gains(), GAINS.replace(kp_deg_per_deg=0.05, kq_deg_per_deg_s=0.05)])
    assert s.cost[0] < s.cost[1]
    w = pid_tuning.TuningCost().activity_weight_deg_per_deg_s
    assert s.cost[0] == pytest.approx(s.theta_error_mean_deg[0] + s.n_outside_pct[0]
                                      + s.below_floor_pct[0] + w * s.control_activity_deg_s[0])
    assert 0 < s.control_activity_deg_s[0] <= 2.0  # at most one 0.1 deg increment per 0.05 s
    with pytest.raises(ValueError, match="--profiles must be between 1 and 4096"):
        pid_tuning.training_envs(cfg.env, cfg.env_config, 0)


# ---- the commands ------------------------------------------------------------------------------


def test_tune_pid_writes_a_gains_file_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "pid.toml"
    assert main(["tune-pid", "--profiles", "1", "--out", str(out), "--top", "2",
                 "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "grid (150 gain sets), best 2:" in printed and "gains written to" in printed
    gains = pid.load_gains(out)
    assert "--profiles 1" in out.read_text() and "random-0 .. random-0" in out.read_text()
    assert f"kp_deg_per_deg         {gains.kp_deg_per_deg:g}" in printed
    before = out.read_text()
    assert main(["tune-pid", "--profiles", "1", "--out", str(out)]) == 2
    assert "exists; give --overwrite" in capsys.readouterr().err and out.read_text() == before


def test_evaluate_flies_the_pid_in_the_agents_environment(capsys):
    assert main(["evaluate", "--controller", "pid", "--json"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert main(["evaluate", "--controller", "both", "--json"]) == 0
    both = json.loads(capsys.readouterr().out)
    # the aircraft flown named once, beside the two flights' metrics
    assert set(both) == {"agent", "pid", "aircraft"} and both["aircraft"] == alone.pop("aircraft")
    assert both["pid"] == alone
    assert list(alone) == list(both["agent"])  # the same metrics, keyed the same
    assert main(["evaluate", "--controller", "pid"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("aircraft: Cessna Citation 500")
    assert printed.splitlines()[1].startswith("PID baseline (shipped gains)")
    assert main(["evaluate", "--gains", str(pid.shipped_gains_path())]) == 2
    assert "--controller pid or both" in capsys.readouterr().err


def test_a_suite_shows_the_agent_beside_the_pid(tmp_path, capsys):
    suite = tmp_path / "two.toml"
    suite.write_text('name = "two"\nprofiles = ["scenario-1", "scenario-2"]\n')
    assert main(["evaluate", "--suite", str(suite)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "beside the PID baseline (shipped gains)" in lines[0]
    assert lines[2].split()[:3] == ["profile", "agent", "pid"]
    from xrlflight.flights.suites import SUITE_COLUMNS  # a column per figure and controller
    assert lines[3].startswith("scenario-1 ")
    assert len(lines[3].split()) == 1 + 2 * len(SUITE_COLUMNS) + 1
    assert lines[-1] == "outside the envelope: agent 0, pid 0 of 2 profiles"
    assert main(["evaluate", "--suite", str(suite), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["controller"] == "both" and len(data["profiles"]) == 2
    assert data["pid"]["gains"] == pid.shipped_gains().to_dict()
    assert [r["name"] for r in data["pid"]["profiles"]] == ["scenario-1", "scenario-2"]
    assert main(["evaluate", "--suite", str(suite), "--controller", "agent", "--json"]) == 0
    agent_only = json.loads(capsys.readouterr().out)
    assert "pid" not in agent_only and agent_only["profiles"] == data["profiles"]


def test_tuning_sits_about_each_aircrafts_own_limits():
    from xrlflight.envs import registry

    cost, start = pid_tuning.for_spec(registry.env_spec("citation"))
    assert cost == pid_tuning.TuningCost() and start == pid_tuning.START  # the Citation's own
    cost, start = pid_tuning.for_spec(registry.env_spec("c172p-linear"))
    assert cost.h_floor_m == 1400.0 and start.h_guard_m == 1410.0  # the 172's floor, not 1900 m
    assert (start.n_low_g, start.n_high_g) == (0.75, 1.25)
    with pytest.raises(ValueError, match="no n_min_g, n_max_g, h_limit_m limit"):
        pid_tuning.for_spec(registry.env_spec("cliffworld"))
