"""Manoeuvre heads (agents/drdqn/manoeuvres.py): the windows and targets against a brute-force sum
over a hand-made replay, the behaviour's holds, training with heads (exact resume, the agent
file round trip) and an agent without heads left as it was."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tiny_configs import tiny_agent

from xrlflight.agents import replay
from xrlflight.agents.drdqn import manoeuvres
from xrlflight.agents.drdqn.manoeuvres import ManoeuvreConfig
from xrlflight.envs.citation import CitationConfig, RewardConfig
from xrlflight.runs import checkpoint
from xrlflight.runs.agent_file import load_agent
from xrlflight.runs.config import TrainConfig
from xrlflight.runs.training import train_run

QUIET = {"progress": False, "log": lambda s: None}


def hand_replay(n=12, c=2):
    """Rows 0-11 of one environment: an episode ends at row 7 (truncated) and the buffer has
    capacity 16; a hold of 5 steps starts at row 1 and one of 4 at row 8."""
    buf = replay.init_replay(16, 3, c, holds=True, values=True)
    rng = np.random.default_rng(0)
    hold = [1, 5, 4, 3, 2, 1, 1, 1, 4, 3, 2, 1]
    for i in range(n):
        buf = replay.add(
            buf, jnp.full(3, i, jnp.float32), jnp.int32(i % 3),
            jnp.asarray(rng.normal(size=c), jnp.float32), jnp.full(3, i + 1, jnp.float32),
            jnp.int32(0), jnp.asarray(False), episode_end=jnp.asarray(i == 7),
            hold_left=jnp.int32(hold[i]),
            values=(jnp.full(c, -i, jnp.float32), jnp.full(c, -(i + 1), jnp.float32)),
        )
    return buf


def brute_target(buf, i, h, gamma, form, dt):
    hold = np.asarray(buf.hold_left)
    ends = np.asarray(buf.episode_end)
    if hold[i] < h or i + h > int(buf.size) or ends[i: i + h - 1].any():
        return None
    r = np.asarray(buf.reward)
    y = sum(gamma**j * r[i + j] for j in range(h))
    y = y + gamma**h * np.asarray(buf.value_next)[i + h - 1]  # never terminated here
    if form == "advantage":
        return (np.asarray(buf.value_obs)[i] - y) / (h * dt)
    return y


@pytest.mark.parametrize("form", ["advantage", "direct"])
@pytest.mark.parametrize("h", [1, 2, 3, 4])
def test_targets_are_the_windowed_sums(form, h):
    buf = hand_replay()
    cfg = ManoeuvreConfig(horizons_s=(0.05 * h,), form=form)
    idx = jnp.arange(12)
    valid, y = manoeuvres.targets(None, buf, idx, h, 0.9, cfg, 0.05)
    for i in range(12):
        want = brute_target(buf, i, h, 0.9, form, 0.05)
        assert bool(valid[i]) == (want is not None), (i, h)
        if want is not None:
            np.testing.assert_allclose(np.asarray(y[i]), want, rtol=1e-5, atol=1e-6)


def test_sampled_batches_start_valid_windows_of_the_shortest_horizon():
    buf = hand_replay()
    cfg = ManoeuvreConfig(horizons_s=(0.1, 0.2), batch_size=8, oversample=8)
    b = manoeuvres.sample_targets(buf, jax.random.PRNGKey(3), None, cfg, (2, 4), 0.9, 0.05)
    starts = [int(np.flatnonzero(np.all(np.asarray(buf.obs) == o, -1))[0])
              for o in np.asarray(b["obs"])]
    for k, i in enumerate(starts):
        assert (brute_target(buf, i, 2, 0.9, "advantage", 0.05) is not None)
        assert bool(b["weight"][1, k]) == (brute_target(buf, i, 4, 0.9, "advantage", 0.05)
                                           is not None)


def test_behaviour_holds_its_action_for_the_drawn_length():
    cfg = ManoeuvreConfig(horizons_s=(0.5,), hold_probability=1.0)
    key = jax.random.PRNGKey(0)
    a, _, left = manoeuvres.behaviour(key, jnp.int32(1), jnp.int32(0), jnp.int32(0), cfg, 10, 3)
    assert 10 <= int(left) <= 20
    for k in range(int(left) - 1):  # the hold continues whatever the free choice would be
        a2, _, left2 = manoeuvres.behaviour(jax.random.fold_in(key, k + 1), jnp.int32(2), a,
                                            left, cfg, 10, 3)
        assert int(a2) == int(a) and int(left2) == int(left) - 1
        left = left2
    free = ManoeuvreConfig(horizons_s=(0.5,), hold_probability=0.0)
    a3, _, left3 = manoeuvres.behaviour(key, jnp.int32(2), a, jnp.int32(1), free, 10, 3)
    assert int(a3) == 2 and int(left3) == 1


def test_horizons_must_be_whole_steps():
    with pytest.raises(ValueError, match="whole number of steps"):
        manoeuvres.horizon_steps(ManoeuvreConfig(horizons_s=(0.33,)), 0.05)
    assert manoeuvres.horizon_steps(ManoeuvreConfig(horizons_s=(0.25, 1.0)), 0.05) == (5, 20)
    with pytest.raises(ValueError, match="default_horizon_s"):
        ManoeuvreConfig(horizons_s=(0.5,), default_horizon_s=1.0)
    with pytest.raises(ValueError, match="form"):
        ManoeuvreConfig(horizons_s=(0.5,), form="other")


def manoeuvre_cfg(**m):
    env_config = CitationConfig(reference="family", observation="tracking", episode_s=10.0,
                                reward=RewardConfig(shape="gradual", magnification=1.0))
    mc = ManoeuvreConfig(horizons_s=(0.25, 0.5), hold_probability=0.05, **m)
    return TrainConfig(env_config=env_config, episodes=4, chunk_episodes=1,
                       checkpoint_every_episodes=2, agent=tiny_agent(manoeuvres=mc))


def test_training_with_heads_resumes_exactly_and_round_trips(tmp_path):
    cfg = manoeuvre_cfg()
    train_run(cfg, tmp_path / "full", **QUIET)
    with pytest.raises(KeyboardInterrupt):
        train_run(cfg, tmp_path / "cut", stop_after_episodes=2, **QUIET)
    train_run(None, tmp_path / "cut", resume=True, **QUIET)
    a, b = load_agent(tmp_path / "full"), load_agent(tmp_path / "cut")
    for x, y in zip(jax.tree_util.tree_leaves((a.params, a.manoeuvre_params)),
                    jax.tree_util.tree_leaves((b.params, b.manoeuvre_params)), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert a.horizons_s == (0.25, 0.5)
    gaps = a.plan_gaps(np.zeros((4, a.spec.obs_dim), np.float32), 0.5)
    assert gaps.shape == (4, 1, 3, 3)
    header = (tmp_path / "full" / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "manoeuvre_loss_0.25s" in header and "manoeuvre_valid_0.5s" in header
    with pytest.raises(ValueError, match="no manoeuvre values at 1 s"):
        a.plan_gaps(np.zeros((1, a.spec.obs_dim), np.float32), 1.0)


def test_agent_file_heads_must_match_its_configuration(tmp_path):
    cfg = manoeuvre_cfg()
    train_run(cfg.replace(episodes=1), tmp_path / "r", **QUIET)
    arrays, meta = checkpoint.read_npz(tmp_path / "r" / "agent.npz", checkpoint.AGENT_FORMAT)
    without = {k: v for k, v in arrays.items() if not k.startswith("manoeuvre")}
    checkpoint.save_arrays(tmp_path / "no_heads.npz", without, meta)
    with pytest.raises(checkpoint.CheckpointError, match="holds none"):
        load_agent(tmp_path / "no_heads.npz")
    plain = dict(meta)
    plain["config"] = dict(meta["config"])
    plain["config"]["agent"] = dict(meta["config"]["agent"], manoeuvres={})
    checkpoint.save_arrays(tmp_path / "extra.npz", arrays, plain)
    with pytest.raises(checkpoint.CheckpointError, match="does not name"):
        load_agent(tmp_path / "extra.npz")


def test_frozen_policy_keeps_its_one_step_heads(tmp_path):
    base = manoeuvre_cfg().replace(episodes=1)
    train_run(base, tmp_path / "start", **QUIET)
    frozen = dataclasses.replace(
        base.agent, manoeuvres=dataclasses.replace(base.agent.manoeuvres, freeze_policy=True))
    train_run(base.replace(agent=frozen, episodes=2, init_agent=str(tmp_path / "start")),
              tmp_path / "frozen", **QUIET)
    a, b = load_agent(tmp_path / "start"), load_agent(tmp_path / "frozen")
    for x, y in zip(jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(b.params),
                    strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    moved = [not np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(
        jax.tree_util.tree_leaves(a.manoeuvre_params),
        jax.tree_util.tree_leaves(b.manoeuvre_params), strict=True)]
    assert any(moved)  # the heads learned (from the start agent's heads)


def test_freeze_without_a_start_is_refused(tmp_path):
    cfg = manoeuvre_cfg(freeze_policy=True)
    with pytest.raises(ValueError, match="init_agent"):
        train_run(cfg, tmp_path / "r", **QUIET)
    assert not (tmp_path / "r" / "config.toml").exists()


def test_plan_windows_are_greedy_stretches_inside_an_episode():
    buf = replay.init_replay(16, 3, 2, holds=True, greedy=True)
    greedy = [1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 0, 1]
    for i, g in enumerate(greedy):
        buf = replay.add(buf, jnp.full(3, i, jnp.float32), jnp.int32(0), jnp.zeros(2),
                         jnp.zeros(3), jnp.int32(0), jnp.asarray(False),
                         episode_end=jnp.asarray(i == 6), greedy=jnp.asarray(bool(g)))
    for h in (1, 2, 3, 4):
        valid, _ = manoeuvres.windows(buf, jnp.arange(12), h, plan=True)
        for i in range(12):
            want = (i + h <= 12 and all(greedy[i: i + h])
                    and not any(j == 6 for j in range(i, i + h - 1)))
            assert bool(valid[i]) == want, (h, i)


def test_plan_heads_give_gaps_between_two_learned_values():
    cfg = ManoeuvreConfig(horizons_s=(0.25, 0.5), plan_heads=True)
    params = manoeuvres.init_params(jax.random.PRNGKey(0), cfg, 5, 3, 2)
    obs = jax.random.normal(jax.random.PRNGKey(1), (4, 5))
    out = manoeuvres.raw_outputs(params, obs, 4, 2)  # 3 held actions and the plan
    gaps = manoeuvres.plan_gaps(cfg, (5, 10), 0.05, params, None, obs, 3, 2)
    scale = jnp.asarray([0.25, 0.5])[:, None, None]
    np.testing.assert_allclose(gaps, (out[..., :3, :] - out[..., 3:, :]) * scale, rtol=1e-6)
    direct = dataclasses.replace(cfg, form="direct")
    np.testing.assert_allclose(manoeuvres.plan_gaps(direct, (5, 10), 0.05, params, None, obs,
                                                    3, 2), out[..., 3:, :] - out[..., :3, :])
