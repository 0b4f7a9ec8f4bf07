"""K seeds of one trainer on the nonlinear aircraft share each JSBSim host call, and the
transitions they store are those each seed stores alone (one host call per seed and step)."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from xrlflight.agents import trainer
from xrlflight.agents.drdqn import AgentConfig
from xrlflight.envs import jsbsim_pitch as jp
from xrlflight.envs import jsbsim_sim as sim

# 5 s flights in a narrow band of angle of attack about the trim (2.71 deg), so that some seeds
# end theirs before the others (a seed whose flight ended is skipped in the shared call while
# the others go on). Actions are drawn at
# random (epsilon 1): batched and single matrix products round differently, and only then are
# the trajectories those of the keys alone (tests/test_trainer.py); the updates still run.
CFG = jp.JSBSimPitchConfig(reference="training", episode_s=5.0,
                           sim=sim.SimConfig(alpha_min_deg=2.6, stall_alpha_deg=2.85))
AGENT = AgentConfig(method="drdqn", hidden=(8,), buffer_size=1000, learning_starts=32,
                    target_update_steps=50, epsilon_start=1.0, epsilon_end=1.0)
SEEDS = (0, 1, 2)
ROWS = ("obs", "action", "reward", "next_obs", "terminated", "episode_end")


@pytest.fixture()
def host_calls(monkeypatch):
    """The batch shape of every host call of the JSBSim step (traced after this fixture)."""
    calls = []
    made = jp._host_step

    def counting(sim_key, workers=1):
        step = made(sim_key, workers)

        def counted(packed):
            calls.append(np.shape(packed)[:-1])
            return step(packed)

        return counted

    monkeypatch.setattr(jp, "_host_step", counting)
    return calls


def _train(env, seeds, episodes):
    k = len(seeds)
    tr = trainer.make_trainer(env, AGENT, chunk_episodes=1, num_seeds=k)
    c = tr.init(jax.random.PRNGKey(seeds[0]) if k == 1 else trainer.seed_keys(seeds))
    metrics = []
    for _ in range(episodes):
        c, m = tr.train_chunk(c)
        metrics.append(jax.device_get(m))
    return jax.device_get(c), metrics


def _rows(replay, i=None):
    pick = (lambda x: x) if i is None else (lambda x: x[i])
    size = int(pick(replay.size))
    return {name: np.asarray(pick(getattr(replay, name)))[:size] for name in ROWS}


def test_seeds_share_each_host_call_and_store_what_they_store_alone(host_calls):
    env = jp.make_jsbsim_env(CFG)
    together, m_together = _train(env, SEEDS, episodes=2)
    shared = list(host_calls)
    # one call per step of the group, each with every seed in it
    assert shared and set(shared) == {(len(SEEDS),)}
    lengths = np.concatenate([m["length"] for m in m_together], axis=1)  # [K, episodes]
    assert len(shared) == lengths.max(0).sum()
    assert lengths.min() < lengths.max()  # some flight ended before the others
    for i, seed in enumerate(SEEDS):
        host_calls.clear()
        alone, m_alone = _train(env, (seed,), episodes=2)
        assert set(host_calls) == {()}  # alone: one aircraft per call
        a, b = _rows(alone.replay), _rows(together.replay, i)
        # The host's readouts reach the observations through an affine map: the same bits.
        # The rewards are compiled arithmetic, which rounds differently under vmap (1e-7).
        for name in ROWS:
            if name == "reward":
                np.testing.assert_allclose(a[name], b[name], rtol=1e-6, atol=1e-6)
            else:
                assert np.array_equal(a[name], b[name]), (seed, name)
        for e in range(2):
            assert m_alone[e]["length"] == m_together[e]["length"][i]
            np.testing.assert_allclose(m_alone[e]["return"], m_together[e]["return"][i],
                                       rtol=1e-5)


def test_the_packed_call_carries_the_step_and_the_end_exactly():
    """Step indices, elevator commands and end reasons pass the one float32 operand and result
    of the host call unchanged (a step near the end of the longest episode allowed)."""
    env = jp.make_jsbsim_env(dataclasses.replace(CFG, sim=sim.SimConfig()))
    params = env.params.aircraft
    step = jp._host_step(params.sim_key, params.workers)
    history = np.full(env.max_steps, np.float32(-0.575), np.float32)
    k = env.max_steps - 1
    packed = np.concatenate([history, np.float32([k, -0.675, 0.0])])
    out = step(packed[None])[0]
    cache = sim.SimCache(sim.SimConfig())
    readout, end = cache.advance(history[:k], np.float32(-0.675))
    assert np.array_equal(out[: jp.NUM_READOUT],
                          (readout - cache.trim_readout).astype(np.float32))
    assert out[jp.NUM_READOUT] == end == sim.FLYING
    skipped = step(np.concatenate([history, np.float32([k, -0.675, 1.0])]))
    assert not skipped.any()
