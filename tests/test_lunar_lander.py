"""Lunar Lander's eight reward types (envs/lunar_lander.py) against Gymnasium's own reward."""

import jax
import numpy as np
import pytest

pytest.importorskip("Box2D", reason="Lunar Lander needs gymnasium[box2d] (the project installs it)")

from gymnasium.envs.box2d.lunar_lander import heuristic

from xrlflight.envs import bridge, lunar_lander, registry


def episode(env, seed, policy):
    """Every step's (reward, components, terminated) of one episode."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    while True:
        action = policy(obs, rng)
        obs, reward, term, trunc, info = env.step(action)
        out.append((reward, info[bridge.COMPONENTS_KEY], term))
        if term or trunc:
            return out


def test_the_eight_types_sum_to_gymnasiums_reward_on_every_step_terminal_included():
    env = lunar_lander.DecomposedLunarLander()
    ends = set()
    policies = (lambda o, rng: int(rng.integers(4)), lambda o, rng: heuristic(env.unwrapped, o))
    for seed in range(3):
        for policy in policies:
            steps = episode(env, seed, policy)
            for reward, parts, _ in steps:
                assert tuple(parts) == lunar_lander.NAMES
                assert abs(sum(parts.values()) - reward) <= 1e-9 * max(1.0, abs(reward))
            reward, parts, term = steps[-1]
            if term:  # the terminal +-100 replaces the step's reward: one type pays it
                paid = {k: v for k, v in parts.items() if v != 0.0}
                assert paid in ({"crash": -100.0}, {"live": 100.0})
                ends.add(next(iter(paid)))
    assert ends == {"crash", "live"}  # random crashes, the heuristic lands


def test_the_spec_names_types_bounds_actions_and_a_track():
    spec = registry.env_spec("lunar-lander")
    assert spec.reward_names == lunar_lander.NAMES and spec.max_steps == 1000
    crash, live, main, side = spec.reward_types[:4]
    assert crash.never_positive and live.never_negative and main.never_positive
    assert side.never_positive and spec.num_actions == 4 and spec.dt_s == 0.02
    assert bridge.track_of(registry.make_env("lunar-lander")) == ("x_m", "y_m")


def test_the_compiled_environment_is_gymnasiums_step_for_step_and_replays_exactly():
    env = registry.make_env("lunar-lander")
    direct = lunar_lander.DecomposedLunarLander()
    state, obs = env.reset(jax.random.PRNGKey(1), env.params)
    seed = int(state.seed)
    first, _ = direct.reset(seed=seed)
    assert np.array_equal(np.asarray(obs), first)
    step = jax.jit(env.step)
    actions, observed = [], [np.asarray(obs)]
    for k in range(60):
        a = k % 4
        state, obs, r, term, trunc = step(jax.random.PRNGKey(k), state, a, env.params)
        o2, reward, t2, _, info = direct.step(a)
        assert np.array_equal(np.asarray(obs), o2) and bool(term) == t2
        assert np.allclose(np.asarray(r).sum(), reward, atol=1e-4)
        actions.append(a)
        observed.append(o2)
        if t2:
            break
    assert bridge.replay_mismatch(env, seed, np.array(actions, np.int32),
                                  np.stack(observed)) is None
    readout = env.physical(state, env.params)
    assert set(readout) >= {"x_m", "y_m", "angle_deg", "left_leg"}


@pytest.mark.slow  # a 1000-step episode explained decision by decision
def test_the_demo_flies_unseen_episodes_and_the_report_draws_the_track(tmp_path):
    from xrlflight.agents.drdqn import AgentConfig, algorithm
    from xrlflight.demo import episode_names, run_demo
    from xrlflight.runs.agent_file import load_agent, save_agent
    from xrlflight.runs.config import TrainConfig

    cfg = TrainConfig(env="lunar-lander", episodes=1, agent=AgentConfig(hidden=(8,)))
    params = algorithm.init_params(jax.random.PRNGKey(0), cfg.agent, 8, 4, 8)
    agent = load_agent(save_agent(tmp_path / "agent.npz", params, cfg, {}))
    out = run_demo(agent, tmp_path / "demo", verify=False, figures=False,
                   scenarios=episode_names(1), horizon_s=None)
    (sc,) = out.scenarios
    assert sc.reference == f"seed {bridge.SEED_SPACE}"
    html = sc.report_path.read_text(encoding="utf-8")
    assert '"track":{"x":"x_m","y":"y_m"' in html
    assert len(sc.explain["instants"]) == 3 and sc.explain["reward_names"] == list(
        lunar_lander.NAMES)


def test_the_shipped_agent_is_solved_and_flies_as_its_evaluation_says():
    import json

    from xrlflight.flights.episodes import evaluate_episodes
    from xrlflight.runs.agent_file import SHIPPED_AGENTS, load_agent

    agent = load_agent("lunar-lander")
    shipped = json.loads((SHIPPED_AGENTS["lunar-lander"].parent / "evaluation.json").read_text())
    assert shipped["episodes"] == 100 and shipped["seeds"][0] == bridge.SEED_SPACE
    assert shipped["mean_return"] >= 200.0 and shipped["solved"]
    got = evaluate_episodes(agent, episodes=3)
    np.testing.assert_allclose(got["returns"], shipped["returns"][:3], rtol=1e-6)
