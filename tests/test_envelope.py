"""The envelope: bounds where the linear model is trusted, flagged and optionally terminal."""

import dataclasses
import json

import gymnasium as gym
import jax
import numpy as np
import pytest

from xrlflight.cli import main
from xrlflight.envs import citation as c
from xrlflight.envs import registry
from xrlflight.envs.references import random_profile
from xrlflight.envs.spec import Bound
from xrlflight.flights.evaluate import (
    ENVELOPE_KEYS,
    METRIC_KEYS,
    envelope_summary,
    flight_metrics,
    format_metrics,
)
from xrlflight.flights.flight import fly
from xrlflight.flights.verify import verify_flight
from xrlflight.flights.verify_report import format_summary, summarise
from xrlflight.runs.agent_file import THESIS_AGENT, load_agent

STEP = jax.jit(c.step)
VIOLATIONS = jax.jit(c.envelope_violations)
TERMINATING = c.CitationConfig(terminate_outside_envelope=True)
FULL_DOWN, FULL_UP = 2, 0  # +0.1 deg per step (nose down) and -0.1 deg per step (nose up)


@pytest.fixture(scope="module")
def agent():
    return load_agent("thesis")


def hold(action, config=None, steps=600):
    """Hold one action from trim: [(state, terminated)] after each step."""
    params = c.make_params(config, "scenario-1")
    state, _ = c.reset_to_profile(0, params)
    out = []
    for _ in range(steps):
        state, _, _, term, _ = STEP(None, state, action, params)
        out.append((state, bool(term), params))
    return out


def first_outside(trajectory):
    for k, (state, _, params) in enumerate(trajectory):
        v = np.asarray(VIOLATIONS(state, params))
        if v.any():
            return k + 1, [key for key, o in zip(c.ENVELOPE_KEYS, v, strict=True) if o]
    return None, []


# ---- the spec ------------------------------------------------------------------------------


def test_citation_spec_declares_the_envelope_from_trim():
    spec = c.make_spec()
    assert [b.key for b in spec.envelope] == ["theta_deg", "alpha_deg", "V_m_s", "h_m", "n_g"]
    b = {x.key: x for x in spec.envelope}
    assert (b["theta_deg"].low, b["theta_deg"].high) == pytest.approx((3.222 - 15, 3.222 + 15))
    assert (b["alpha_deg"].low, b["alpha_deg"].high) == pytest.approx((3.222 - 5, 3.222 + 5))
    assert (b["V_m_s"].low, b["V_m_s"].high) == pytest.approx((72.0, 108.0))
    assert (b["h_m"].low, b["h_m"].high) == (1000.0, 3000.0)
    assert (b["n_g"].low, b["n_g"].high) == (-1.0, 2.5)
    for bound in spec.envelope:
        assert bound.unit and bound.label
    assert json.loads(json.dumps(spec.to_dict()))["envelope"][0]["key"] == "theta_deg"
    # the thesis task has no terminal state; the terminating one has, and says so
    assert spec.fixed_length is True
    assert c.make_spec(TERMINATING).fixed_length is False


@pytest.mark.parametrize(("low", "high"), [(1.0, 1.0), (2.0, 1.0), (0.0, np.inf), (np.nan, 1.0)])
def test_bound_needs_finite_ordered_range(low, high):
    with pytest.raises(ValueError, match="envelope bound 'x': need finite low < high"):
        Bound("x", low, high)


def test_option_must_be_a_bool():
    with pytest.raises(ValueError, match="terminate_outside_envelope must be true or false"):
        c.make_params(c.CitationConfig(terminate_outside_envelope="yes"))


# ---- the compiled core ---------------------------------------------------------------------


def test_trim_is_inside():
    params = c.make_params()
    state, _ = c.reset_to_profile(0, params)
    assert not np.asarray(VIOLATIONS(state, params)).any()


@pytest.mark.parametrize(
    ("action", "t_s", "first"), [(FULL_DOWN, 2.45, ["alpha_deg"]), (FULL_UP, 2.45, ["alpha_deg"])]
)
def test_full_elevator_leaves_the_envelope_and_says_which_bound(action, t_s, first):
    traj = hold(action)
    k, keys = first_outside(traj)
    assert k * 0.05 == pytest.approx(t_s) and keys == first
    # without the option nothing ends: the model flies on far outside its validity
    assert not any(term for _, term, _ in traj)
    last = c.physical(traj[-1][0], traj[-1][2])
    assert float(last["h_m"]) < 0 if action == FULL_DOWN else float(last["V_m_s"]) < 0
    ever = np.any([np.asarray(VIOLATIONS(s, p)) for s, _, p in traj], axis=0)
    assert ever.all()  # in 30 s it leaves every bound


def test_non_finite_state_is_outside():
    params = c.make_params()
    state, _ = c.reset_to_profile(0, params)
    plant = dataclasses.replace(state.plant, x=state.plant.x.at[4].set(np.nan))
    state = dataclasses.replace(state, plant=plant)
    v = dict(zip(c.ENVELOPE_KEYS, np.asarray(VIOLATIONS(state, params)), strict=True))
    assert v["h_m"]


def test_optional_termination_changes_nothing_before_it():
    free, ended = hold(FULL_DOWN), hold(FULL_DOWN, TERMINATING)
    k, _ = first_outside(free)
    terms = [term for _, term, _ in ended]
    assert terms.index(True) == k - 1 and not any(terms[: k - 1])
    for (s1, _, _), (s2, _, _) in zip(free[:k], ended[:k], strict=True):
        np.testing.assert_array_equal(np.asarray(s1.plant.x), np.asarray(s2.plant.x))
    # the rewards are those of the free flight too
    p_free, p_end = c.make_params(None, "scenario-1"), c.make_params(TERMINATING, "scenario-1")
    s, _ = c.reset_to_profile(0, p_free)
    for _ in range(k):
        _, _, r1, _, _ = STEP(None, s, FULL_DOWN, p_free)
        s2, _, r2, _, _ = STEP(None, s, FULL_DOWN, p_end)
        np.testing.assert_array_equal(np.asarray(r1), np.asarray(r2))
        s = s2


# ---- the Gymnasium face --------------------------------------------------------------------


def test_gym_info_flags_the_envelope_and_terminates_on_request():
    env = gym.make("xrlflight/CitationPitch-v0", reference="scenario-1").unwrapped
    _, info = env.reset(seed=0)
    assert info["outside_envelope"] is False and info["envelope_violations"] == []
    for _ in range(48):
        _, _, term, _, info = env.step(FULL_DOWN)
    assert info["outside_envelope"] is False
    _, _, term, _, info = env.step(FULL_DOWN)
    assert info["t_s"] == pytest.approx(2.45)
    assert info["outside_envelope"] is True and info["envelope_violations"] == ["alpha_deg"]
    assert term is False  # the thesis task: reported, not ended

    env = gym.make(
        "xrlflight/CitationPitch-v0", reference="scenario-1", config=TERMINATING
    ).unwrapped
    env.reset(seed=0)
    for _ in range(48):
        _, _, term, trunc, _ = env.step(FULL_DOWN)
        assert not term
    _, _, term, trunc, info = env.step(FULL_DOWN)
    assert term is True and trunc is False and info["envelope_violations"] == ["alpha_deg"]
    with pytest.raises(RuntimeError, match="terminated outside the model's envelope"):
        env.step(1)
    _, info = env.reset(seed=0)
    assert info["outside_envelope"] is False
    env.step(1)


# ---- flights: evaluate and verify ----------------------------------------------------------


def test_thesis_scenarios_stay_inside(agent):
    """Measured: the shipped agent flies both thesis scenarios inside the envelope."""
    for ref in ("scenario-1", "scenario-2"):
        e = envelope_summary(fly(agent, ref))
        assert e == {
            "outside_envelope": False,
            "t_outside_envelope_s": None,
            "envelope_violations_first": [],
            "envelope_violations_any": [],
        }


def test_random_profile_flown_by_the_shipped_agent_is_reported(agent):
    """Measured: on random profile 0 (first level +4.13 deg) the shipped agent pitches up past
    the envelope's 18.2 deg at 6.7 s and flies on to a negative airspeed; evaluate says so."""
    flight = fly(agent, random_profile(0))
    m = flight_metrics(flight)
    assert m["outside_envelope"] is True and m["t_outside_envelope_s"] == pytest.approx(6.7)
    assert m["envelope_violations_first"] == ["theta_deg"]
    assert m["envelope_violations_any"] == ["theta_deg", "alpha_deg", "V_m_s", "h_m"]
    assert "LEFT the model's envelope at 6.70 s (theta_deg)" in format_metrics(m)
    assert flight.physical["V_m_s"].min() < 0 and not flight.terminated


def test_terminating_flight_ends_where_it_leaves_and_verify_says_so(agent):
    env_config = dataclasses.replace(agent.config.env_config, terminate_outside_envelope=True)
    ending = dataclasses.replace(agent, config=agent.config.replace(env_config=env_config))
    flight = fly(ending, random_profile(0))
    assert flight.terminated and flight.t_s[-1] == pytest.approx(6.7)
    e = envelope_summary(flight)
    assert e["t_outside_envelope_s"] == pytest.approx(6.7) and e["envelope_violations_any"] == [
        "theta_deg"
    ]
    s = summarise(verify_flight(ending, flight), flight=flight)
    assert s["envelope"] == e
    assert "LEFT the model's envelope at 6.70 s (theta_deg)" in format_summary(s)
    assert "envelope" not in summarise(verify_flight(ending, flight))


def test_evaluate_keeps_its_nine_numbers_and_adds_the_envelope(capsys):
    assert main(["evaluate", "--agent", "thesis", "--reference", "scenario-2", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    from xrlflight.flights.control_metrics import CONTROL_KEYS

    assert list(got) == [*METRIC_KEYS, *ENVELOPE_KEYS, *CONTROL_KEYS, "aircraft"]
    assert got["aircraft"].startswith("Cessna Citation 500")
    shipped = json.loads((THESIS_AGENT.parent / "evaluation.json").read_text())["scenario-2"]
    assert {k: got[k] for k in METRIC_KEYS} == pytest.approx(shipped)
    assert got["outside_envelope"] is False


def test_evaluate_reads_the_readout_and_the_spec_only(agent):
    flight = fly(agent, "scenario-1")
    h = flight.physical["h_m"].copy()
    h[100] = np.nan
    bad = dataclasses.replace(flight, physical={**flight.physical, "h_m": h})
    e = envelope_summary(bad)
    assert e["t_outside_envelope_s"] == pytest.approx(5.0) and e["envelope_violations_first"] == [
        "h_m"
    ]
    # another environment's bounds, generically: a tighter band on the same readout
    spec = dataclasses.replace(flight.env.spec, envelope=(Bound("n_g", 0.9, 1.1, "g", "tight"),))
    tight = dataclasses.replace(flight, env=dataclasses.replace(flight.env, spec=spec))
    assert envelope_summary(tight)["envelope_violations_first"] == ["n_g"]
    unknown = (Bound("mach", 0.0, 0.5, "-", "Mach number"),)
    odd = dataclasses.replace(
        flight,
        env=dataclasses.replace(flight.env, spec=dataclasses.replace(spec, envelope=unknown)),
    )
    with pytest.raises(ValueError, match="envelope bounds on mach, which the readout does not"):
        envelope_summary(odd)
    # an environment that declares no envelope: not known, rather than "inside"
    grid = registry.make_env("cliffworld")
    assert not grid.spec.envelope
    none = envelope_summary(dataclasses.replace(flight, env=grid))
    assert none["outside_envelope"] is None
    assert "none declared" in format_metrics({**flight_metrics(flight), **none})


def test_the_trainer_ends_episodes_outside_the_envelope(tmp_path):
    """The one compiled trainer honours the termination: early episodes of an untrained agent
    end well before the 600-step limit (episodes never end early without the option)."""
    import csv

    from xrlflight.agents.drdqn import AgentConfig
    from xrlflight.runs.config import TrainConfig
    from xrlflight.runs.training import train_run

    cfg = TrainConfig(
        episodes=2,
        seed=3,
        chunk_episodes=2,
        checkpoint_every_episodes=2,
        agent=AgentConfig(hidden=(16, 16), buffer_size=2000, learning_starts=100,
                          target_update_steps=500, epsilon_decay_episodes=2),
        env_config=TERMINATING,
    )
    assert cfg.spec.fixed_length is False
    train_run(cfg, tmp_path / "run", progress=False, log=lambda s: None)
    with (tmp_path / "run" / "metrics.csv").open() as f:
        steps = [int(row["env_steps"]) for row in csv.DictReader(f)]
    assert steps[-1] < 2 * 600
