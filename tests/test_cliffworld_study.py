"""The CliffWorld study (thesis 3.2.3-3.2.4): drDQN's learned agents against the thesis's claims.

The claims are checked on agents trained by the real protocol (2000 episodes, evaluations
every 25) for two runs (seeds 0 and 1), drDQN only: shorter protocols are not reliable (with
800 episodes one of 12 seeds had a wrong policy and 5 had Q errors above 0.5; 1250 episodes
passed for 12 of 12), and the two runs take about 10 s. The end-to-end command runs at a tiny
scale.
"""

import json

import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.cliffworld_study import analysis, protocol, training
from xrlflight.envs import cliffworld as cw
from xrlflight.envs.cliffworld_exact import exact_policy, exact_q
from xrlflight.explain import explain_comparison

CLIFF, COIN = cw.REWARD_NAMES.index("cliff"), cw.REWARD_NAMES.index("coin")


@pytest.fixture(scope="module")
def drdqn_study():
    cfg = protocol.StudyConfig(runs=2, episodes=2000, seed=0, methods=("drdqn",))
    # shared, compiled once
    evaluate, starts = training.shared_evaluator(cfg.eval_episodes, cfg.eval_seed)
    res = training.train_method("drdqn", cfg, evaluate)
    return cfg, res, analysis.summarise(cfg, {"drdqn": res}, starts)


# ---- the claims on learned drDQN -----------------------------------------------------------


def test_drdqn_policy_is_figure_3_9_in_every_run(drdqn_study):
    _, res, summary = drdqn_study
    for q in res.q_final:
        policy = analysis.greedy_policy(q)
        assert analysis.matches_figure_3_9(policy), analysis.policy_differences(policy)
    assert summary["claims"]["drdqn_policy_figure_3_9_every_run"]


def test_drdqn_q_at_the_four_states_within_half_of_exact(drdqn_study):
    cfg, res, summary = drdqn_study
    exact = exact_q(0.99)
    for q in res.q_final:
        for s in protocol.STATES:
            np.testing.assert_allclose(q[s], exact[s], atol=cfg.q_tol, err_msg=str(s))
    # Measured: well inside the tolerance (0.002 to 0.08 over ten seeds).
    assert summary["methods"]["drdqn"]["q_error_four_states"]["max"] < 0.25
    assert summary["methods"]["drdqn"]["q_error_greedy"]["max"] < 0.25


def test_drdqn_alarm_at_1_2_down_vs_right(drdqn_study):
    _, res, summary = drdqn_study
    for q in res.q_final:
        c = explain_comparison(q[1, 2], protocol.DOWN, protocol.RIGHT)
        assert c.alarm, c
        # Down is still the greedy action: the agent picks it on a small learned difference.
        assert c.totals[0] > c.totals[1]
    assert summary["claims"]["drdqn_alarm_1_2_down_vs_right_every_run"]


def test_drdqn_boundary_rule_at_0_2_right_vs_down(drdqn_study):
    """With the rule, MSX+ is {cliff, coin} in every run. Without it, it is {cliff} only when
    the learned cliff estimate of Down outweighs its gold estimate (plus the other small
    negative components): the sign of a ~1e-3 estimation error (5 of 10 seeds measured with
    version 0.1; 0 of seeds 0-3 with the current trainer, whose float32 round-off differs at
    1e-7 and so sends each run down another path). Then the rule adds coin; otherwise the
    paper's MSX+ is already {cliff, coin} and the rule adds nothing. The rule's adding coin is
    checked on constructed values in tests/explain."""
    _, res, summary = drdqn_study
    transitions = 0
    for q in res.q_final:
        on = explain_comparison(q[0, 2], protocol.RIGHT, protocol.DOWN)
        off = explain_comparison(q[0, 2], protocol.RIGHT, protocol.DOWN, boundary_rule=False)
        assert not on.alarm
        assert on.plus == (CLIFF, COIN)
        if off.plus == (CLIFF,):
            assert on.boundary_added == COIN
            transitions += 1
        else:
            assert off.plus == (CLIFF, COIN) and on.boundary_added is None
    claims = summary["claims"]
    assert claims["drdqn_msx_plus_0_2_with_rule_cliff_coin_every_run"]
    assert claims["drdqn_boundary_rule_cliff_to_cliff_coin_runs"] == transitions


def test_drdqn_converges_and_evaluates_at_the_optimum(drdqn_study):
    _, res, summary = drdqn_study
    m = summary["methods"]["drdqn"]
    opt = summary["evaluation"]["optimum"]
    assert m["convergence_episode"] is not None and m["convergence_episode"] <= 1250
    assert m["every_run_optimal_from"] is not None
    np.testing.assert_allclose(res.eval_score[:, -1], opt, atol=1e-5)
    assert res.eval_score.shape == (2, 80)
    assert list(res.eval_episode[:2]) == [25, 50] and res.eval_episode[-1] == 2000


def test_undertrained_drdqn_makes_mistakes(drdqn_study):
    """At episode 250 the agent still goes for the coin from (0,0) (figure 3.29): its treasure
    estimate of Down is far too low, its coin route (Right) is already about right."""
    _, res, summary = drdqn_study
    exact = exact_q(0.99)
    for q in res.q_under:
        assert not analysis.matches_figure_3_9(analysis.greedy_policy(q))
        assert analysis.greedy_policy(q)[0, 0] == protocol.RIGHT
        assert abs(q[0, 0, protocol.RIGHT].sum() - exact[0, 0, protocol.RIGHT].sum()) < 0.5
        assert exact[0, 0, protocol.DOWN, -1] - q[0, 0, protocol.DOWN, -1] > 5.0  # treasure too low
    under = summary["methods"]["drdqn"]["explanations"]["undertrained"]
    assert under["episode"] == 250
    pairs = [(c["a1"], c["a2"]) for c in under["states"]["(0,0)"]["comparisons"]]
    assert ("Right", "Up") in pairs  # figure 3.30


# ---- the pieces ----------------------------------------------------------------------------


def test_figure_3_9_is_the_exact_optimal_policy():
    policy = exact_policy(0.99)
    assert analysis.policy_names(policy) == [list(row) for row in protocol.FIGURE_3_9]
    assert analysis.matches_figure_3_9(policy)
    for alt in (protocol.UP, protocol.RIGHT):
        p = policy.copy()
        p[1, 2] = alt
        assert analysis.matches_figure_3_9(p)
    p = policy.copy()
    p[1, 2] = protocol.LEFT
    assert not analysis.matches_figure_3_9(p)
    assert analysis.policy_differences(p) == [
        {"cell": [1, 2], "learned": "Left", "figure_3_9": "Down"}
    ]


def _exact_params():
    """Linear networks (20 -> 4, one per type) that reproduce exact_q(0.99) on every cell."""
    q = np.nan_to_num(exact_q(0.99)).reshape(cw.NUM_CELLS, 4, 6)
    w = jnp.asarray(np.moveaxis(q, -1, 0), jnp.float32)  # [C, 20, 4]
    return ((w, jnp.zeros((6, 4), jnp.float32)),)


def test_evaluator_scores_the_exact_policy_at_the_optimum():
    env = cw.make_cliffworld()
    evaluate, starts = training.make_evaluator(env, 50, 2024)
    params = _exact_params()
    np.testing.assert_allclose(training.q_table(params), np.nan_to_num(exact_q(0.99)), atol=1e-5)
    ret, length = evaluate(params)
    assert ret.shape == (50, 6) and length.shape == (50,)
    assert starts.shape == (50, 2)
    assert all((r, c) in cw.WHITE_CELLS for r, c in starts.tolist())
    optimum = analysis.evaluation_optimum(starts)
    assert float(np.asarray(ret).sum(-1).mean()) == pytest.approx(optimum, abs=1e-5)
    assert np.asarray(length).max() <= 8  # the optimal policy ends within 8 steps
    # The same key gives the same starts; a bad policy scores lower.
    _, starts2 = training.make_evaluator(env, 50, 2024)
    np.testing.assert_array_equal(starts, starts2)
    ((w, b),) = params
    worse = ((w.at[:, :, protocol.UP].add(100.0), b),)  # always Up: bumps until the time limit
    ret_bad, length_bad = evaluate(worse)
    assert float(np.asarray(ret_bad).sum(-1).mean()) < optimum - 10
    assert np.asarray(length_bad).max() == cw.MAX_STEPS


def test_q_errors():
    exact = exact_q(0.99)
    q = np.nan_to_num(exact).copy()
    assert analysis.q_error_greedy(q, exact) == pytest.approx(0.0, abs=1e-12)
    q[0, 0, protocol.DOWN, 5] += 0.3  # on the greedy action
    q[1, 1, protocol.RIGHT, 0] -= 0.7  # a non-greedy action at one of the four states
    assert analysis.q_error_greedy(q, exact) == pytest.approx(0.3)
    assert analysis.q_error_states(q, exact) == pytest.approx(0.7)


def test_convergence_episode():
    eps = np.array([25, 50, 75, 100])
    f = analysis.convergence_episode
    assert f(eps, [1.0, 4.0, 4.05, 4.0], 4.0, 0.1) == 50
    assert f(eps, [4.0, 3.0, 4.0, 4.0], 4.0, 0.1) == 75  # a dip resets it
    assert f(eps, [4.0, 4.0, 4.0, 4.0], 4.0, 0.1) == 25
    assert f(eps, [4.0, 4.0, 4.0, 3.0], 4.0, 0.1) is None
    assert f(eps, [4.0, 4.0, 3.95, 4.0], 4.0, 1e-6) == 100


def test_moving_average():
    x = np.array([[1.0, 2.0, 3.0, 4.0, 5.0]])
    np.testing.assert_allclose(analysis.moving_average(x, 2), [[1.0, 1.5, 2.5, 3.5, 4.5]])
    np.testing.assert_allclose(analysis.moving_average(x[0], 10), [1.0, 1.5, 2.0, 2.5, 3.0])


def test_study_config_rejects_bad_protocols():
    for bad in (
        dict(runs=0),
        dict(episodes=30),  # not a multiple of 25
        dict(undertrained_episode=260),
        dict(undertrained_episode=2025),
        dict(methods=("dqn",)),
        dict(methods=()),
        dict(convergence_tol=-1.0),
    ):
        with pytest.raises(ValueError):
            protocol.StudyConfig(**bad)
    assert protocol.StudyConfig(runs=3, seed=7).seeds == [7, 8, 9]


def test_explanations_of_the_exact_values():
    """On the exact values the alarm fires at (1,2) Down vs Right, and the paper's MSX+ at
    (0,2) is already {cliff, coin} (cliff +9.9 exactly balances gold -9.9, so cliff alone does
    not strictly exceed d): the boundary case needs an estimation error."""
    e = analysis.explanations(np.nan_to_num(exact_q(0.99)))
    assert e["(0,0)"]["greedy"] == "Down" and e["(1,1)"]["greedy"] == "Left"
    down_right = e["(1,2)"]["comparisons"][1]
    assert (down_right["a1"], down_right["a2"]) == ("Down", "Right") and down_right["alarm"]
    right_down = e["(0,2)"]["comparisons"][0]
    assert right_down["msx_plus"] == ["cliff", "coin"]
    assert right_down["msx_plus_boundary_rule"] == ["cliff", "coin"]
    assert right_down["boundary_added"] is None
    assert right_down["sentence"].startswith("The agent chose Right over Down because of")


# ---- the command ---------------------------------------------------------------------------


def test_cliffworld_command_end_to_end(tmp_path, capsys):
    from xrlflight.cli import main

    out = tmp_path / "cw"
    argv = [
        "cliffworld",
        "--runs",
        "2",
        "--episodes",
        "50",
        "--undertrained-episode",
        "25",
        "--seed",
        "3",
        "--out",
        str(out),
        "--json",
        "--no-progress",
    ]
    assert main(argv) == 0
    printed = json.loads(capsys.readouterr().out)
    assert set(printed["methods"]) == {"drdqn", "drdsarsa"}
    for m in printed["methods"].values():
        assert m["seeds"] == [3, 4]
        assert len(m["policy"]["consensus"]) == 4 and len(m["policy"]["runs"]) == 2
        assert m["policy"]["consensus"][2][1] is None  # a grey cell
        assert set(m["q_four_states"]) == {"(0,0)", "(1,1)", "(1,2)", "(0,2)"}
        assert np.asarray(m["q_four_states"]["(1,2)"]["mean"]).shape == (4, 6)
        assert m["q_error_greedy"]["max"] >= 0 and m["wall_time_s"] > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["schema"] == protocol.SCHEMA
    assert summary["protocol"]["episodes"] == 50
    assert summary["methods"]["drdqn"]["evaluation"]["episodes"] == [25, 50]
    names = set(summary["files"])
    for f in [
        "fig3_4_drdqn_training_score.png",
        "fig3_5_drdsarsa_training_score.png",
        "fig3_6_drdqn_loss.png",
        "fig3_7_drdsarsa_loss.png",
        "fig3_8_evaluation_score.png",
        "fig3_9_policy_drdqn.png",
        "fig3_9_policy_drdsarsa.png",
        *(f"explain_drdqn_{r}_{c}.png" for r, c in protocol.STATES),
        *(f"explain_drdqn_undertrained_{r}_{c}.png" for r, c in protocol.STATES),
        "curves.csv",
        "summary.json",
    ]:
        assert f in names and (out / f).stat().st_size > 0, f
    header = (out / "curves.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["episode", "drdqn_return_mean", "drdqn_return_ma150", "drdqn_loss_mean"]
    assert len((out / "curves.csv").read_text().splitlines()) == 51
    # Text output (no --json) names the claims; --quiet is the old spelling of --no-progress.
    assert main([*argv[:-2], "--no-figures", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "drDQN claims:" in text and "convergence episode" in text


def test_cliffworld_command_rejects_bad_input(tmp_path, capsys):
    from xrlflight.cli import main

    assert main(["cliffworld", "--episodes", "30", "--out", str(tmp_path), "--quiet"]) == 2
    assert "multiple" in capsys.readouterr().err


@pytest.mark.slow
def test_vectorised_runs_give_the_sequential_results():
    """jax.vmap over the seeds computes the same runs (it is only much slower on CPU)."""
    evaluate, _ = training.shared_evaluator(50, 2024)
    kw = dict(runs=2, episodes=10, eval_every=5, undertrained_episode=5, methods=("drdqn",))
    seq = training.train_method("drdqn", protocol.StudyConfig(**kw), evaluate)
    vec = training.train_method("drdqn", protocol.StudyConfig(**kw, vectorise=True), evaluate)
    np.testing.assert_allclose(vec.q_final, seq.q_final, atol=1e-4)
    np.testing.assert_allclose(vec.q_under, seq.q_under, atol=1e-4)
    np.testing.assert_allclose(vec.train_return, seq.train_return, atol=1e-4)
    np.testing.assert_allclose(vec.eval_score, seq.eval_score, atol=1e-4)
    np.testing.assert_array_equal(vec.env_steps, seq.env_steps)
