"""The linearised JSBSim aircraft (against the nonlinear one), its linear task, and training on
the nonlinear task through the compiled trainer: checkpoints and exact resume."""

from __future__ import annotations

import csv
import dataclasses

import jax
import numpy as np
import pytest
from tiny_configs import tiny_agent

from xrlflight.envs import citation_model as model
from xrlflight.envs import jsbsim_linear as jl
from xrlflight.envs import jsbsim_pitch as jp
from xrlflight.envs import jsbsim_sim as sim
from xrlflight.flights.flight import fly
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.config import TrainConfig
from xrlflight.runs.training import train_run

QUIET = {"progress": False, "log": lambda s: None}


def test_linear_model_follows_the_nonlinear_aircraft():
    """A +0.5 deg elevator step for 10 s: the linearisation and JSBSim agree closely."""
    lm = jl.linearise()
    s = sim.Simulator(sim.SimConfig())
    trim = s.readout()
    nl = np.array([s.step(trim[sim.R_DE] + 0.5)[0] for _ in range(200)]) - trim
    phi, gam = model.discretise(0.05, 5, lm.a, lm.b)
    x, lin = np.zeros(6), []
    u = np.deg2rad(0.5)
    for _ in range(200):
        x = phi @ x + gam[:, 0] * u
        lin.append(lm.c @ x + lm.d[:, 0] * u)
    lin = np.array(lin)
    theta_nl, theta_lin = nl[:, sim.R_THETA], np.rad2deg(lin[:, model.YTHETA])
    q_nl, q_lin = nl[:, sim.R_Q], np.rad2deg(lin[:, model.YQ])
    assert np.max(np.abs(theta_nl - theta_lin)) < 0.03 * np.max(np.abs(theta_nl)) + 0.02
    assert np.max(np.abs(q_nl - q_lin)) < 0.05 * np.max(np.abs(q_nl))
    n_nl, n_lin = nl[:, sim.R_N], lin[:, model.YN]
    assert np.max(np.abs(n_nl[10:] - n_lin[10:])) < 0.1 * np.max(np.abs(n_nl))
    assert np.max(np.abs(nl[:, sim.R_V] - lin[:, model.YV])) < 0.1
    modes = {m.name: m for m in lm.modes()}
    assert modes["short period"].eigenvalue.real < 0 and modes["phugoid"].eigenvalue.real < 0
    assert modes["phugoid"].period_s > 20.0


def test_linear_task_observes_like_the_nonlinear_one():
    lin = jl.make_env(jl.JSBSimLinearConfig(reference="scenario-1"))
    nl = jp.make_jsbsim_env(jl.nonlinear_config(jl.JSBSimLinearConfig(reference="scenario-1")))
    _, o_lin = lin.reset(jax.random.PRNGKey(0), lin.params)
    _, o_nl = nl.reset(jax.random.PRNGKey(0), nl.params)
    np.testing.assert_allclose(np.asarray(o_lin), np.asarray(o_nl), atol=1e-6)
    assert lin.spec.name == "jsbsim-linear" and lin.spec.envelope[0].key == "theta_deg"


def tiny(env, env_config, **kw):
    base = dict(episodes=4, seed=3, chunk_episodes=2, checkpoint_every_episodes=2,
                agent=tiny_agent(epsilon_decay_episodes=3, learning_starts=50, batch_size=16))
    return TrainConfig(env=env, env_config=env_config, **(base | kw))


SHORT = jp.JSBSimPitchConfig(episode_s=2.0)


def rows(path):
    with open(path) as f:
        out = list(csv.DictReader(f))
    for r in out:
        r.pop("wall_time_s")
    return out


def test_training_on_jsbsim_resumes_exactly(tmp_path):
    full = tmp_path / "full"
    train_run(tiny("jsbsim", SHORT), full, **QUIET)
    broken = tmp_path / "broken"
    with pytest.raises(KeyboardInterrupt):
        train_run(tiny("jsbsim", SHORT), broken, stop_after_episodes=2, **QUIET)
    # a new process would hold no simulators: the resumed run re-simulates what it needs
    jp.host_cache.cache_clear()
    train_run(None, broken, resume=True, **QUIET)
    assert rows(full / "metrics.csv") == rows(broken / "metrics.csv")
    a, b = load_agent(full / "agent.npz"), load_agent(broken / "agent.npz")
    for x, y in zip(jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(b.params),
                    strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    flight = fly(a, "scenario-1")
    assert flight.n_steps == 40 and flight.env.spec.name == "jsbsim"
    assert np.all(np.isfinite(flight.physical["alpha_deg"]))


def test_training_on_the_linear_task(tmp_path):
    cfg = tiny("jsbsim-linear", jl.JSBSimLinearConfig(), episodes=2, chunk_episodes=1,
               checkpoint_every_episodes=1)
    result = train_run(cfg, tmp_path / "lin", **QUIET)
    assert result.episodes == 2
    agent = load_agent(tmp_path / "lin" / "agent.npz")
    # the same agent flies the nonlinear aircraft (same observation, actions, rewards)
    nl = dataclasses.replace(agent, config=agent.config.replace(
        env="jsbsim", env_config=jl.nonlinear_config(agent.config.env_config)))
    flight = fly(nl, "scenario-1")
    assert flight.n_steps == 600 or flight.terminated


def test_verification_on_jsbsim_resimulates(tmp_path):
    """verify_flight on the nonlinear task: the rollouts from recorded states re-simulate their
    history from the trim (no state copy), and give the same values from an empty host."""
    from xrlflight.flights.verify import verify_flight

    out = tmp_path / "run"
    train_run(tiny("jsbsim", SHORT, episodes=2, chunk_episodes=1, checkpoint_every_episodes=1),
              out, **QUIET)
    agent = load_agent(out / "agent.npz")
    flight = fly(agent, "scenario-2")
    cache = jp.host_cache(flight.env.params.aircraft.sim_key)
    before = cache.replayed_steps
    v = verify_flight(agent, flight)
    assert cache.replayed_steps > before  # states were rebuilt by re-simulation
    jp.host_cache.cache_clear()
    again = verify_flight(agent, fly(agent, "scenario-2"))
    np.testing.assert_array_equal(v.realised, again.realised)
    assert v.realised.shape == (40, 3, 3) and np.all(np.isfinite(v.realised))


def test_an_agent_moves_to_the_jsbsim_aircraft():
    from xrlflight.flights import jsbsim_transfer as jt
    from xrlflight.runs.agent_file import load_agent as load

    thesis = load("thesis")
    moved = jt.moved_agent(thesis, "jsbsim")
    assert moved.spec.name == "jsbsim" and moved.config.env_config.reward == \
        thesis.config.env_config.reward
    rows = jt.fly_profiles(moved, [jt_profile()])
    assert rows[0]["flown_s"] == pytest.approx(30.0) and not rows[0]["terminated"]
    with pytest.raises(ValueError, match="target must be one of"):
        jt.moved_agent(thesis, "cliffworld")


def jt_profile():
    from xrlflight.envs.references import builtin_profile

    return builtin_profile("scenario-1")
