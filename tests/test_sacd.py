"""SAC-D (agents/sacd/): its losses against a brute-force numpy version (the target from the
twin with the lower total, the entropy bonus, the temperature's sign), its values and policy
through the agent seam (candidate commands), K seeds, and exact resume of a run."""

import csv

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.agents import trainer, types
from xrlflight.agents.drdqn import AgentConfig
from xrlflight.agents.sacd import KIND, SACDConfig, algorithm, values
from xrlflight.envs.citation import CitationConfig, RewardConfig
from xrlflight.flights.flight import fly
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.config import TrainConfig, make_env, preset
from xrlflight.runs.training import make_group_trainer, train_run

QUIET = {"progress": False, "log": lambda s: None}
OBS, D, C, B = 5, 1, 3, 6


def _cfg(**kw):
    base = dict(method="sacd", hidden=(4,), init_std=None, learning_rate=1e-3, batch_size=16,
                buffer_size=2000, learning_starts=50, target_update_steps=1, epsilon_start=0.0,
                epsilon_end=0.0, epsilon_decay_episodes=1, sacd=SACDConfig(initial_alpha=0.3))
    return AgentConfig(**(base | kw))


def _params(seed=0, cfg=None):
    return algorithm.init_params(jax.random.PRNGKey(seed), cfg or _cfg(), OBS, D, C,
                                 [(-1.0, 0.0)] * C, (-2.0,), (2.0,))


def _batch(seed=1):
    r = np.random.default_rng(seed)
    return {"obs": jnp.asarray(r.normal(size=(B, OBS)), jnp.float32),
            "action": jnp.asarray(r.uniform(-2, 2, (B, D)), jnp.float32),
            "reward": jnp.asarray(-r.uniform(0, 1, (B, C)), jnp.float32),
            "next_obs": jnp.asarray(r.normal(size=(B, OBS)), jnp.float32),
            "terminated": jnp.asarray([False, True, False, False, True, False])}


# ---- numpy, by hand ----------------------------------------------------------------------


def _mlp(layers, net, x):
    h = x
    for i, (w, b) in enumerate(layers):
        h = h @ np.asarray(w[net]) + np.asarray(b[net])
        if i < len(layers) - 1:
            h = np.maximum(h, 0.0)
    return h


def _critic(params, obs, a_norm):  # [B, 2, C + 1]
    x = np.concatenate([obs, a_norm], -1)
    q = np.stack([_mlp(params["critic"], i, x) for i in range(2)], 1)
    sign = np.asarray(params["signs"])
    soft = sign * np.log1p(np.exp(sign * q))
    return np.where(sign == 0, q, soft)


def _policy(params, obs, noise, cfg):
    out = _mlp(params["actor"], 0, obs)
    mean, raw = out[:, :D], out[:, D:]
    lo, hi = cfg.sacd.log_std_min, cfg.sacd.log_std_max
    log_std = lo + 0.5 * (hi - lo) * (np.tanh(raw) + 1)
    u = mean + np.exp(log_std) * noise
    a = np.tanh(u)
    logp = (-0.5 * noise**2 - log_std - 0.5 * np.log(2 * np.pi) - np.log(1 - a**2)).sum(-1)
    return a, logp


def test_the_target_takes_every_type_from_the_twin_with_the_lower_total_and_the_entropy_bonus():
    cfg = _cfg()
    params, batch = _params(), _batch()
    target = jax.tree_util.tree_map(lambda x: x * 1.3, params["critic"])  # twins differ
    key = jax.random.PRNGKey(7)
    y = np.asarray(jax.jit(algorithm.td_targets, static_argnums=4)(params, target, batch, key,
                                                                    cfg))
    noise = np.asarray(jax.random.normal(key, (B, D)))
    a2, logp2 = _policy(params, np.asarray(batch["next_obs"]), noise, cfg)
    q2 = _critic({**params, "critic": target}, np.asarray(batch["next_obs"]), a2)
    alpha = float(np.exp(params["log_alpha"]))
    not_done = 1.0 - np.asarray(batch["terminated"], float)
    for i in range(B):
        j = int(np.argmin(q2[i].sum(-1)))
        want_types = np.asarray(batch["reward"][i]) + 0.99 * not_done[i] * q2[i, j, :C]
        want_h = 0.99 * not_done[i] * (q2[i, j, C] - alpha * logp2[i])
        np.testing.assert_allclose(y[i, :C], want_types, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(y[i, C], want_h, rtol=1e-5, atol=1e-6)


def test_an_n_step_row_bootstraps_with_its_own_discount_gamma_to_the_m():
    cfg = _cfg(n_step=3)
    params, batch = _params(), _batch()
    one = np.asarray(algorithm.td_targets(params, params["critic"], batch, jax.random.PRNGKey(7),
                                          cfg))
    m = np.array([3, 1, 2, 3, 1, 2])  # rows cut short by an episode's end bootstrap sooner
    discount = 0.99 ** m
    n_rows = batch | {"discount": jnp.asarray(discount, jnp.float32)}
    y = np.asarray(algorithm.td_targets(params, params["critic"], n_rows, jax.random.PRNGKey(7),
                                        cfg))
    r = np.concatenate([np.asarray(batch["reward"]), np.zeros((B, 1))], -1)
    # the bootstrap part is what the one-step target adds to the reward, rescaled
    np.testing.assert_allclose(y - r, (one - r) * (discount / 0.99)[:, None], rtol=1e-5,
                               atol=1e-6)
    assert not np.allclose(y, one)


def test_sacd_trains_on_n_step_rows(tmp_path):
    # the learner reads n-step rows from the replay: the losses are finite and not the
    # one-step run's
    train_run(_run_cfg(episodes=2, agent=_cfg(n_step=4)), tmp_path / "n4", **QUIET)
    train_run(_run_cfg(episodes=2), tmp_path / "n1", **QUIET)
    n4, n1 = _rows(tmp_path / "n4" / "metrics.csv"), _rows(tmp_path / "n1" / "metrics.csv")
    loss = [k for k in n4[-1] if k.startswith("loss_")]
    assert loss and all(np.isfinite(float(n4[-1][k])) for k in loss)
    assert any(n4[-1][k] != n1[-1][k] for k in loss)


def test_the_critic_and_actor_losses_are_the_brute_force_ones():
    cfg = _cfg()
    params, batch = _params(), _batch()
    y = np.asarray(np.random.default_rng(3).normal(size=(B, C + 1)), np.float32)
    per = np.asarray(algorithm.critic_losses(params["critic"], params, jnp.asarray(y), batch))
    a_norm = (np.asarray(batch["action"]) + 2.0) / 4.0 * 2 - 1
    q = _critic(params, np.asarray(batch["obs"]), a_norm)
    np.testing.assert_allclose(per, (0.5 * (q - y[:, None]) ** 2).mean(0).sum(0), rtol=1e-5)
    key = jax.random.PRNGKey(11)
    loss, logp = jax.jit(algorithm.actor_loss, static_argnums=5)(
        params["actor"], params, params["critic"], batch["obs"], key, cfg)
    noise = np.asarray(jax.random.normal(key, (B, D)))
    a, want_logp = _policy(params, np.asarray(batch["obs"]), noise, cfg)
    qa = _critic(params, np.asarray(batch["obs"]), a).sum(-1).min(-1)
    alpha = float(np.exp(params["log_alpha"]))
    np.testing.assert_allclose(np.asarray(logp), want_logp, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(float(loss), np.mean(alpha * want_logp - qa), rtol=1e-5)


def test_the_temperature_rises_while_the_entropy_is_below_its_target_and_falls_above():
    grad = jax.grad(algorithm.alpha_loss)
    target = -1.0
    low_entropy = jnp.full(8, 3.0)  # -log pi = -3 < -1
    high_entropy = jnp.full(8, -3.0)
    assert float(grad(jnp.float32(0.0), low_entropy, target)) < 0  # descent raises log alpha
    assert float(grad(jnp.float32(0.0), high_entropy, target)) > 0
    assert algorithm.target_entropy(_cfg(), 2) == -2.0


def test_an_update_changes_the_parts_it_learns_and_polyak_moves_the_target_by_tau():
    cfg = _cfg()
    params, batch = _params(), _batch()
    opt = algorithm.make_optimizers(cfg)
    step = jax.jit(algorithm.update, static_argnums=(5, 6))
    new, _, loss, extra = step(params, params["critic"], opt.init(params), batch,
                               jax.random.PRNGKey(0), cfg, opt)
    assert loss.shape == (C,) and extra.shape == (4,)
    for part in ("actor", "critic", "log_alpha"):
        assert not all(np.array_equal(a, b) for a, b in zip(
            jax.tree_util.tree_leaves(new[part]), jax.tree_util.tree_leaves(params[part]),
            strict=True))
    for part in ("action_low", "action_high", "signs"):
        np.testing.assert_array_equal(np.asarray(new[part]), np.asarray(params[part]))
    moved = algorithm.polyak(new, params["critic"], 0.25)
    w, w0, w1 = moved[0][0], params["critic"][0][0], new["critic"][0][0]
    np.testing.assert_allclose(np.asarray(w), 0.25 * np.asarray(w1) + 0.75 * np.asarray(w0),
                               rtol=1e-6)


def test_a_held_temperature_stays_where_it_starts_while_the_rest_learns():
    cfg = _cfg(sacd=SACDConfig(initial_alpha=0.3, learn_alpha=False))
    params, batch = _params(cfg=cfg), _batch()
    opt = algorithm.make_optimizers(cfg)
    state = opt.init(params)
    new, new_state, _, extra = jax.jit(algorithm.update, static_argnums=(5, 6))(
        params, params["critic"], state, batch, jax.random.PRNGKey(0), cfg, opt)
    assert float(new["log_alpha"]) == float(params["log_alpha"])
    assert float(extra[2]) == pytest.approx(0.3, rel=1e-6)  # the alpha it reports
    for a, b in zip(jax.tree_util.tree_leaves(new_state["alpha"]),
                    jax.tree_util.tree_leaves(state["alpha"]), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # the critics and the actor learn as with a learned temperature (same key, same batch)
    free = _cfg()
    learned, _, _, _ = algorithm.update(params, params["critic"], state, batch,
                                        jax.random.PRNGKey(0), free, opt)
    for part in ("actor", "critic"):
        for a, b in zip(jax.tree_util.tree_leaves(new[part]),
                        jax.tree_util.tree_leaves(learned[part]), strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6)
    with pytest.raises(ValueError, match="learn_alpha"):
        SACDConfig(learn_alpha="no")


def test_the_seam_gives_values_of_candidate_commands_and_the_mean_command():
    params = _params()
    obs = jax.random.normal(jax.random.PRNGKey(2), (7, OBS))
    agent = values.agent(params)
    assert types.agent_type("sacd").kind is KIND and KIND.continuous
    command = agent.act(obs)
    assert command.shape == (7, D) and np.all(np.abs(np.asarray(command)) <= 2.0)
    default = agent.q(obs)
    assert default.shape == (7, 4, C)  # command, low, hold, high
    cands = values.candidates(params, obs)
    np.testing.assert_array_equal(np.asarray(cands[:, 0]), np.asarray(command))
    np.testing.assert_array_equal(np.asarray(cands[0, 1:, 0]), [-2.0, 0.0, 2.0])
    np.testing.assert_allclose(np.asarray(agent.q(obs, cands)), np.asarray(default), rtol=1e-6)
    given = jnp.broadcast_to(jnp.asarray([[-1.0], [0.5]]), (7, 2, D))
    some = agent.q(obs, given)
    assert some.shape == (7, 2, C)
    # each candidate's values are those of the twin with the lower total, reward types only
    q = _critic(params, np.repeat(np.asarray(obs)[:, None], 2, 1).reshape(-1, OBS),
                (np.asarray(given).reshape(-1, D) + 2.0) / 4.0 * 2 - 1).reshape(7, 2, 2, C + 1)
    j = np.argmin(q.sum(-1), -1)
    want = np.take_along_axis(q, j[..., None, None], 2)[..., 0, :C]
    np.testing.assert_allclose(np.asarray(some), want, rtol=1e-4, atol=1e-6)
    assert all(s == -1.0 for s in values.q_signs(None, [(-1.0, 0.0)] * C))


def test_a_reward_scale_scales_the_critics_targets_and_the_seam_reports_task_units():
    cfg, scaled = _cfg(bounded_heads=False), _cfg(bounded_heads=False,
                                                  sacd=SACDConfig(initial_alpha=0.3,
                                                                  reward_scale=8.0))
    plain, params = _params(cfg=cfg), _params(cfg=scaled)
    assert "reward_scale" not in plain and float(params["reward_scale"]) == 8.0
    batch, key = _batch(), jax.random.PRNGKey(7)
    y1 = np.asarray(algorithm.td_targets(plain, plain["critic"], batch, key, cfg))
    y8 = np.asarray(algorithm.td_targets(params, plain["critic"], batch, key, scaled))
    np.testing.assert_allclose(y8[:, :C] - y1[:, :C], 7.0 * np.asarray(batch["reward"]),
                               rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(y8[:, C], y1[:, C], rtol=1e-6)  # the entropy bonus unscaled
    # critics that learned 8 x the values (last layer x 8) report the plain critics' values
    critic = [*plain["critic"][:-1], tuple(8.0 * x for x in plain["critic"][-1])]
    obs = jax.random.normal(jax.random.PRNGKey(2), (7, OBS))
    big = values.agent(params | {"critic": critic}).q(obs)
    np.testing.assert_allclose(np.asarray(big), np.asarray(values.agent(plain).q(obs)),
                               rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="agent.sacd.reward_scale"):
        SACDConfig(reward_scale=0.0)


def _run_cfg(**kw):
    env_config = CitationConfig(elevator_command="rate", reference="family", episode_s=3.0,
                                observation="tracking",
                                reward=RewardConfig(shape="gradual", magnification=1.0,
                                                    activity_per_deg_s=0.01))
    base = dict(env_config=env_config, episodes=4, seed=3, chunk_episodes=1,
                checkpoint_every_episodes=2, agent=_cfg())
    return TrainConfig(**(base | kw))


def _rows(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_time_s")
    return rows


def test_an_interrupted_sacd_run_resumes_bit_for_bit_and_its_agent_flies(tmp_path):
    full, broken = tmp_path / "full", tmp_path / "broken"
    train_run(_run_cfg(), full, **QUIET)
    with pytest.raises(KeyboardInterrupt):
        train_run(_run_cfg(), broken, stop_after_episodes=2, **QUIET)
    train_run(None, broken, resume=True, **QUIET)
    assert _rows(broken / "metrics.csv") == _rows(full / "metrics.csv")
    rows = _rows(full / "metrics.csv")
    assert {"loss_elevator_activity", "loss_entropy", "actor_loss", "alpha"} <= set(rows[0])
    assert float(rows[-1]["updates"]) > 0
    a, b = load_agent(full), load_agent(broken)
    for x, y in zip(jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(b.params),
                    strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert a.agent.kind is KIND and a.q_names[-1] == "elevator activity"
    flight = fly(a, "scenario-1")
    assert flight.action.shape == (flight.n_steps, 1) and flight.action.dtype.kind == "f"
    assert flight.q.shape == (flight.n_steps + 1, 4, 4)


def test_k_seeds_in_one_program_train_as_each_alone():
    # the run test's compiled one-seed trainer (cached per process): only two seeds compile
    cfg = _run_cfg()
    one, two = make_group_trainer(cfg), make_group_trainer(cfg, num_seeds=2)
    c1, c2 = one.init(jax.random.PRNGKey(5)), two.init(trainer.seed_keys([5, 6]))
    for _ in range(2):  # two one-episode chunks: updates start within the first
        (c1, m1), (c2, m2) = one.train_chunk(c1), two.train_chunk(c2)
        np.testing.assert_allclose(np.asarray(m2["return"][0]), np.asarray(m1["return"]),
                                   rtol=1e-4, atol=1e-4)
        assert not np.allclose(np.asarray(m2["return"][0]), np.asarray(m2["return"][1]))
    assert int(c1.global_step) > cfg.agent.learning_starts
    for x, y in zip(jax.tree_util.tree_leaves(c1.params), jax.tree_util.tree_leaves(c2.params),
                    strict=True):
        np.testing.assert_allclose(np.asarray(y[0]), np.asarray(x), rtol=1e-4, atol=1e-5)


def test_sacd_needs_a_continuous_action_and_the_presets_have_one():
    with pytest.raises(ValueError, match='elevator_command = "rate"'):
        trainer.make_trainer(make_env(TrainConfig(agent=_cfg())), _cfg())
    for name in ("autopilot-sacd", "autopilot-sacd-activity"):
        cfg = preset(name)
        assert cfg.agent.method == "sacd" and cfg.spec.continuous_action is not None
    assert preset("autopilot-sacd-activity").spec.reward_names[-1] == "elevator activity"
    with pytest.raises(ValueError, match="agent.sacd.tau"):
        SACDConfig(tau=0.0)
