"""The nonlinear JSBSim pitch task: trim, determinism of re-simulation, the functional core and
its Gymnasium face, and the clear ends and errors (unknown aircraft, untrimmable, diverged)."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.envs import jsbsim_pitch as jp
from xrlflight.envs import jsbsim_sim as sim
from xrlflight.envs import registry
from xrlflight.envs.registration import JSBSIM_ID

CFG = jp.JSBSimPitchConfig(reference="scenario-1")


@pytest.fixture(scope="module")
def env():
    return jp.make_jsbsim_env(CFG)


def test_trim_condition():
    s = sim.Simulator(sim.SimConfig())
    r = dict(zip(sim.READOUT_KEYS, s.readout(), strict=True))
    assert r["h_m"] == pytest.approx(2000.0, abs=1e-6)
    assert r["V_m_s"] == pytest.approx(90.0, abs=1e-6)
    assert abs(r["gamma_deg"]) < 1e-6 and abs(r["phi_deg"]) < 1e-6
    assert 2.0 < r["alpha_deg"] < 3.5 and r["theta_deg"] == pytest.approx(r["alpha_deg"])
    assert r["n_g"] == pytest.approx(1.0, abs=0.01)
    # the trim holds: 10 s at the trim elevator stay within a small band
    for _ in range(200):
        out, end = s.step(r["delta_e_deg"])
    assert end == sim.FLYING
    assert abs(out[sim.R_THETA] - r["theta_deg"]) < 0.2 and abs(out[sim.R_H] - 2000.0) < 2.0


def test_elevator_map_puts_the_elevator_where_asked():
    s = sim.Simulator(sim.SimConfig())
    for target in (-10.0, -0.3, 0.0, 4.2, 12.0):
        s.step(target)
        assert s.readout()[sim.R_DE] == pytest.approx(target, abs=1e-9)


def test_resimulation_is_bit_identical():
    rng = np.random.default_rng(0)
    history = (-0.575 + np.cumsum(rng.choice([-0.1, 0.0, 0.1], 80))).astype(np.float32)
    one = sim.Simulator(sim.SimConfig())
    straight = [one.step(float(d))[0] for d in history]
    cache = sim.SimCache(sim.SimConfig())
    # a cache that has to re-simulate from the trim gives the same readout to the last bit
    out, _ = cache.advance(history[:-1], history[-1])
    assert np.array_equal(out, straight[-1])
    assert cache.replayed_steps == len(history) - 1
    # and one that holds the history steps on without re-simulating
    out2, _ = cache.advance(history, np.float32(history[-1]))
    assert cache.replayed_steps == len(history) - 1
    assert np.array_equal(out2, one.step(float(history[-1]))[0])


def test_functional_core_and_gym_face_agree(env):
    actions = [2] * 10 + [0] * 15 + [1] * 5
    state, obs = env.reset(jax.random.PRNGKey(0), env.params)
    step = jax.jit(env.step)
    rewards = []
    for a in actions:
        state, obs, r, term, trunc = step(None, state, a, env.params)
        rewards.append(np.asarray(r))
    g = gym.make(JSBSIM_ID, reference="scenario-1").unwrapped
    o, info = g.reset(seed=0)
    assert info["t_s"] == 0.0 and info["end_reason"] == ""
    for a, r_core in zip(actions, rewards, strict=True):
        o, r, term, trunc, info = g.step(a)
        assert np.array_equal(r, r_core.astype(np.float32))
    assert np.array_equal(o, np.asarray(obs, np.float32))
    trim_deg = float(np.rad2deg(env.params.delta_e_trim_rad))
    assert info["delta_e_deg"] == pytest.approx(trim_deg - 0.5, abs=1e-5)
    assert g.reward_dim == 3 and g.observation_space.shape == (8,)


def test_batched_steps_with_equal_histories(env):
    """vmapped steps (as the rollout and verification take them) equal single steps, also where
    several rollouts share a history (one simulation serves them)."""
    s0, _ = env.reset(jax.random.PRNGKey(0), env.params)
    batch = jax.tree_util.tree_map(lambda x: jnp.stack([x] * 3), s0)
    vstep = jax.jit(jax.vmap(env.step, in_axes=(None, 0, 0, None)))
    acts = jnp.array([[2, 2, 0]] * 6 + [[0, 2, 0]] * 4)
    single = [s0, s0, s0]
    step = jax.jit(env.step)
    for row in acts:
        batch, *_ = vstep(None, batch, row, env.params)
        single = [step(None, s, int(a), env.params)[0] for s, a in zip(single, row, strict=True)]
    for i in range(3):
        assert np.array_equal(np.asarray(batch.plant.y[i]), np.asarray(single[i].plant.y))


def test_spec_and_registry():
    spec = registry.env_spec("jsbsim", CFG)
    assert spec.name == "jsbsim" and spec.references and not spec.fixed_length
    assert spec.reward_names == ("theta tracking", "load factor", "altitude")
    assert spec.action_names == ("-0.1 deg", "0 deg", "+0.1 deg")
    assert {b.key for b in spec.envelope} == {"alpha_deg", "n_g"}
    assert "T37" in spec.title


def test_unknown_aircraft_is_named():
    with pytest.raises(sim.JSBSimError, match=r"unknown JSBSim aircraft 'citation9'.*T37"):
        jp.make_params(dataclasses.replace(CFG, sim=sim.SimConfig(aircraft="citation9")))


def test_untrimmable_condition_is_named():
    with pytest.raises(sim.TrimError, match=r"cannot trim the T37 at h = 2000 m, V = 25 m/s"):
        sim.Simulator(sim.SimConfig(V_m_s=25.0))


def test_substeps_must_match_the_rates():
    bad = dataclasses.replace(CFG, sim=sim.SimConfig(substeps=5))
    with pytest.raises(ValueError, match="6 JSBSim steps, but sim.substeps = 5"):
        jp.make_params(bad)


def test_end_reasons():
    c = sim.SimConfig()
    ok = sim.Simulator(c).readout()
    assert sim.end_reason(ok, c) == sim.FLYING
    assert sim.end_reason(np.where(np.arange(ok.size) == 2, np.nan, ok), c) == sim.NON_FINITE
    low = ok.copy()
    low[sim.R_AGL] = 1.0
    assert sim.end_reason(low, c) == sim.GROUND


def test_ground_contact_and_stall_end_the_flight():
    low = dataclasses.replace(CFG, sim=sim.SimConfig(h_m=150.0))
    g = gym.make(JSBSIM_ID, reference="scenario-1", config=low).unwrapped
    g.reset(seed=0)
    term, k = False, 0
    while not term:
        _, _, term, trunc, info = g.step(2)  # nose down until the stops
        k += 1
        assert not trunc
    assert info["end_reason"].startswith("ground contact") and k < 200
    with pytest.raises(RuntimeError, match="ground contact"):
        g.step(1)
    g = gym.make(JSBSIM_ID, reference="scenario-1").unwrapped
    g.reset(seed=0)
    term = False
    while not term:
        _, _, term, trunc, info = g.step(0)  # nose up until the stops
        assert not trunc
    assert info["end_reason"].startswith("stall") and info["alpha_deg"] > 14.9


def test_worker_processes_give_the_same_steps(env):
    """A batch stepped by two JSBSim worker processes equals the in-process steps."""
    pooled = jp.make_jsbsim_env(dataclasses.replace(CFG, workers=2))
    s0, _ = env.reset(jax.random.PRNGKey(0), env.params)
    acts = jnp.array([[2, 0, 1, 2]] * 5)
    out = []
    for e in (env, pooled):
        batch = jax.tree_util.tree_map(lambda x: jnp.stack([x] * 4), s0)
        vstep = jax.jit(jax.vmap(e.step, in_axes=(None, 0, 0, None)))
        for row in acts:
            batch, *_ = vstep(None, batch, row, e.params)
        out.append(np.asarray(batch.plant.y))
    assert np.array_equal(out[0], out[1])
