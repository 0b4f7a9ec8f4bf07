"""Simulated manoeuvre values (hold an action h, then the policy) against a hand-rolled
rollout; a flight's learned manoeuvre values in the one-step layout; calibration and the
uncertainty it marks; the stated truth metrics against a brute-force count."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rollouts_by_hand import hand_rolled
from tiny_configs import tiny_agent

from xrlflight.agents import drdqn
from xrlflight.agents.drdqn.manoeuvres import ManoeuvreConfig
from xrlflight.envs import citation
from xrlflight.envs.citation import CitationConfig, RewardConfig
from xrlflight.envs.references import ReferenceFamily
from xrlflight.explain import THESIS
from xrlflight.flights import calibration, manoeuvre_values
from xrlflight.flights.flight import fly
from xrlflight.flights.truth_metrics import comparisons, truth_metrics
from xrlflight.flights.verify import realised_q, verify_flight
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.config import TrainConfig
from xrlflight.runs.training import train_run

GAMMA = 0.99




@pytest.mark.parametrize("hold", [1, 3, 8])
def test_held_rollouts_equal_hand_rolled_ones(hold):
    env = citation.make_citation_env(citation.CitationConfig(episode_s=1.0), "scenario-2")
    params = drdqn.init_params(jax.random.PRNGKey(5), drdqn.AgentConfig(hidden=(16,),
                                                                        init_std=0.3), 8, 3, 3)
    state, _ = citation.reset_to_profile(0, env.params)
    starts = [state]
    for a in (2, 2, 0, 1, 2, 2, 2):
        state, *_ = env.step(None, state, a, env.params)
        starts.append(state)
    steps, acts = [0, 0, 3, 7, 7], [0, 2, 1, 0, 2]
    batch = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *[starts[k] for k in steps])
    got = realised_q(env, params, batch, acts, GAMMA, env.max_steps, hold_steps=hold)
    for i, (k, a) in enumerate(zip(steps, acts, strict=True)):
        want = hand_rolled(env, params, starts[k], a, GAMMA, hold)
        np.testing.assert_allclose(got[i], want, rtol=2e-5, atol=2e-5)


@pytest.fixture(scope="module")
def agent(tmp_path_factory):
    out = tmp_path_factory.mktemp("m") / "run"
    env_config = CitationConfig(
        reference="family", observation="tracking", episode_s=10.0,
        reward=RewardConfig(shape="gradual", magnification=1.0),
        family=ReferenceFamily(n_profiles=8, duration_s=10.0, min_segment_s=2.0,
                               n_segments=(1, 3)),
    )
    mc = ManoeuvreConfig(horizons_s=(0.25, 0.5), hold_probability=0.05, ensemble=2)
    cfg = TrainConfig(env_config=env_config, episodes=3, chunk_episodes=1,
                      checkpoint_every_episodes=1, agent=tiny_agent(manoeuvres=mc))
    train_run(cfg, out, progress=False, log=lambda s: None)
    return load_agent(out)


def test_learned_values_in_the_one_step_layout(agent):
    flight = fly(agent, "scenario-1")
    v = manoeuvre_values.learned(agent, flight, 0.5)
    n = flight.n_steps
    rows = np.arange(n + 1)
    q = np.asarray(flight.q, float)
    np.testing.assert_array_equal(v.chosen[:n], flight.action)
    np.testing.assert_allclose(v.q[rows, v.chosen], q[rows, v.chosen])  # the plan: V(s)
    gaps = np.asarray(agent.plan_gaps(np.asarray(flight.obs, np.float32), 0.5), float)
    for k in (0, 37, n):
        for a in range(3):
            if a != v.chosen[k]:
                # every type of the pitch task is a penalty: a held value is never positive
                want = np.minimum(q[k, v.chosen[k]] - gaps[k, :, a].mean(0), 0.0)
                np.testing.assert_allclose(v.q[k, a], want, rtol=1e-6, atol=1e-6)
                np.testing.assert_allclose(v.spread[k, a], gaps[k, :, a].std(0), atol=1e-9)
    step = manoeuvre_values.learned(agent, flight, None)
    np.testing.assert_array_equal(step.q, q)
    assert v.horizon_steps == 10


def test_verified_manoeuvres_hold_the_alternative(agent):
    flight = fly(agent, "scenario-2")
    v = verify_flight(agent, flight, mode="realised", horizon_s=0.25)
    assert v.horizon_s == 0.25
    k = 50
    for a in range(3):
        if a == v.greedy[k]:
            continue
        want = hand_rolled(flight.env, agent.params, flight.state_at(k), a, GAMMA, 5)
        np.testing.assert_allclose(v.realised[k, a], want, rtol=2e-4, atol=2e-4)
    one = verify_flight(agent, flight, mode="realised")
    # the plan's value does not depend on the horizon; the alternatives' do
    g = v.greedy
    rows = np.arange(g.size)
    np.testing.assert_allclose(v.realised[rows, g], one.realised[rows, g])
    assert not np.allclose(v.realised, one.realised)


def test_expected_mode_at_a_horizon_runs_and_keeps_the_plan(agent):
    flight = fly(agent, "scenario-2")
    v = verify_flight(agent, flight, mode="expected", continuations=2, horizon_s=0.5)
    assert v.realised.shape == v.predicted.shape and v.mode == "expected"
    assert v.uncertain.shape == v.predicted.shape[:2]


def test_calibration_bounds_mark_uncertain_explanations(agent, tmp_path):
    bounds = calibration.measure_bounds(agent, profiles=2, continuations=2)
    assert set(bounds["horizons"]) == {"step", "0.25", "0.5"}
    for b in bounds["horizons"].values():  # a size, or None: no size made the sign trustworthy
        assert len(b["per_type"]) == 3 and (b["total"] is None or b["total"] >= 0)
        assert b["abs_error_quantile_total"] >= 0
    path = tmp_path / "agent.npz"
    path.write_bytes(agent.path.read_bytes())
    calibration.calibrate_agent(path, bounds)
    cal = load_agent(path)
    assert manoeuvre_values.error_bounds(cal, 0.5) == bounds["horizons"]["0.5"]
    flight = fly(cal, "scenario-1")
    # a bound larger than every difference leaves nothing stated
    huge = dataclasses.replace(cal, meta={**cal.meta, "manoeuvre_error_bounds": {
        "horizons": {"0.5": {"per_type": [1e9] * 3, "total": 1e9}}}})
    values = manoeuvre_values.learned(huge, flight, 0.5)
    unc = manoeuvre_values.uncertainty(huge, values)
    others = np.arange(3)[None, :] != values.chosen[:, None]
    assert unc.comparison[others].all() and not unc.comparison[~others].any()
    v = verify_flight(huge, flight, mode="realised", horizon_s=0.5)
    t = truth_metrics(v.predicted, v.realised, v.greedy, v.q_names, v.signs,
                      uncertain=v.uncertain, unresolved=v.unresolved)
    assert t["stated_decisions"] == 0 and t["contradicted_share_stated"] is None
    assert all(m["named_comparisons"] == 0 for m in t["per_type"].values())


def test_stated_metrics_against_a_brute_force_count():
    rng = np.random.default_rng(1)
    n, a, c = 40, 3, 2
    pred = rng.normal(size=(n, a, c)) - 3
    real = pred + rng.normal(scale=0.5, size=(n, a, c))
    greedy = rng.integers(0, a, size=n)
    uncertain = rng.random((n, a)) < 0.3
    t = truth_metrics(pred, real, greedy, ["x", "y"], (0.0, 0.0),
                      options=THESIS.replace(equal_reward_alarm=False), uncertain=uncertain)
    stated_dec = [all(not uncertain[k, b] for b in range(a) if b != greedy[k]) for k in range(n)]
    assert t["stated_decisions"] == sum(stated_dec)
    best = real.sum(-1).argmax(-1) == greedy
    assert t["greedy_best_share_stated"] == pytest.approx(best[np.array(stated_dec)].mean())
    wrong, count = 0, 0
    for k in range(n):
        for b in range(a):
            if b == greedy[k] or uncertain[k, b]:
                continue
            count += 1
            dp = pred[k, greedy[k]] - pred[k, b]
            dr = real[k, greedy[k]] - real[k, b]
            plus = np.argsort(-dp, kind="stable")
            # MSX+ of dp: the largest positive types until they outweigh the negatives
            d = -dp[dp < 0].sum()
            chosen, run = [], 0.0
            for i in plus:
                if dp[i] <= 0 or run > d:
                    break
                chosen.append(i)
                run += dp[i]
            bad = (dp.sum() >= 0 and dr.sum() <= 0) or (dp.sum() < 0 and dr.sum() >= 0)
            bad = bad or any(dr[i] <= 0 for i in (chosen if run > d else []))
            wrong += bad
    assert t["stated_comparisons"] == count
    assert t["contradicted_share_stated"] == pytest.approx(wrong / count)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(-6, 6), st.integers(-6, 6)), min_size=1, max_size=30),
       st.sampled_from([0.0, 0.1, 0.25, 0.5]))
def test_sign_threshold_is_the_smallest_trustworthy_size(pairs, alpha):
    p = np.array([a for a, _ in pairs], float) / 4
    v = np.array([b for _, b in pairs], float) / 4
    wrong = np.sign(p) != np.sign(v)
    best = None
    for tau in sorted(set(np.abs(p).tolist())):
        above = np.abs(p) >= tau
        if wrong[above].mean() <= alpha:
            best = tau
            break
    assert calibration.sign_threshold(p, v, alpha) == best


@pytest.mark.parametrize("k", [0, -1, 10**9, 2.5, True])
def test_continuations_are_bounded_in_the_api(agent, k):
    with pytest.raises(ValueError, match="continuations must be a whole number from 1 to 1024"):
        verify_flight(agent, None, mode="expected", continuations=k)


@settings(max_examples=60, deadline=None)
@given(st.integers(5, 40), st.integers(2, 4), st.integers(0, 2**31 - 1),
       st.sampled_from([0.02, 0.1, 0.25]))
def test_named_thresholds_bound_the_sign_errors_of_named_types(n, n_types, seed, alpha):
    """After `named_thresholds`, the verifier's own metric (truth_metrics, the stated
    comparisons naming a type) finds that type's sign wrong on at most alpha of them; no
    threshold falls below the one over every comparison."""
    rng = np.random.default_rng(seed)
    pred = rng.normal(size=(n, 3, n_types)) - 2.0
    real = pred + rng.normal(scale=rng.uniform(0.05, 1.0, n_types), size=(n, 3, n_types))
    greedy = pred.sum(-1).argmax(-1)
    _, _, d_pred, scale = comparisons(pred, greedy)
    d_real = comparisons(real, greedy)[2]
    both = lambda d: np.concatenate([d, d.sum(-1, keepdims=True)], -1)  # noqa: E731
    overall = [calibration.sign_threshold(both(d_pred)[:, c], both(d_real)[:, c], alpha)
               for c in range(n_types + 1)]
    zeros = np.zeros_like(d_pred)
    tau = calibration.named_thresholds(d_pred, d_real, scale, zeros, zeros[:, 0], overall,
                                       alpha)
    assert tau[-1] == overall[-1]
    for t, o in zip(tau[:-1], overall[:-1], strict=True):
        assert (t is None) if o is None else (t is None or t >= o)
    rows = np.arange(n)
    delta = pred[rows, greedy][:, None, :] - pred
    b_types, b_total = manoeuvre_values.bound_sizes({"per_type": tau[:-1], "total": tau[-1]},
                                                    n_types)
    uncertain, unresolved = manoeuvre_values.within_bounds(delta, 0.0, 0.0, b_types, b_total)
    t = truth_metrics(pred, real, greedy, [f"t{c}" for c in range(n_types)], (0.0,) * n_types,
                      uncertain=uncertain, unresolved=unresolved)
    for c, m in enumerate(t["per_type"].values()):
        if m["named_stated_comparisons"]:
            assert m["named_rdx_sign_agreement_stated"] >= 1 - alpha - 1e-12, c
        if tau[c] is not None and not np.any(
                np.sign(np.round(d_pred[:, c], 9)) != np.sign(np.round(d_real[:, c], 9))):
            assert tau[c] == overall[c]  # a type never wrong keeps its threshold
