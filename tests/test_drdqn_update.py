"""One drDQN update against a direct, written-out computation of Algorithm 1."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.agents import drdqn, networks

OBS, ACT, C, B = 4, 3, 3, 5


def tiny(method="drdqn", **kw):
    return drdqn.AgentConfig(method=method, hidden=(6,), batch_size=B, buffer_size=B, **kw)


def batch(seed=0, terminated=None):
    rng = np.random.default_rng(seed)
    return {
        "obs": jnp.asarray(rng.normal(size=(B, OBS)), jnp.float32),
        "action": jnp.asarray(rng.integers(0, ACT, B), jnp.int32),
        "reward": jnp.asarray(rng.normal(size=(B, C)), jnp.float32),
        "next_obs": jnp.asarray(rng.normal(size=(B, OBS)), jnp.float32),
        "next_action": jnp.asarray(rng.integers(0, ACT, B), jnp.int32),
        "terminated": jnp.asarray(
            terminated if terminated is not None else [False, True, False, False, True]
        ),
    }


def net_forward(w1, b1, w2, b2, x):
    """One network written out plainly: x -> relu(x W1 + b1) W2 + b2."""
    return np.maximum(x @ w1 + b1, 0) @ w2 + b2


def per_net(params, c):
    (w1, b1), (w2, b2) = params
    return [np.asarray(a[c], np.float64) for a in (w1, b1, w2, b2)]


def huber(x):
    return np.where(np.abs(x) < 1, 0.5 * x**2, np.abs(x) - 0.5)


def test_q_values_are_the_per_network_forward_passes():
    cfg = tiny()
    params = drdqn.init_params(jax.random.PRNGKey(1), cfg, OBS, ACT, C)
    x = np.asarray(batch()["obs"])
    q = np.asarray(networks.q_values(params, x))
    assert q.shape == (B, ACT, C)
    for c in range(C):
        np.testing.assert_allclose(q[:, :, c], net_forward(*per_net(params, c), x), rtol=1e-5)


def test_init_is_normal_with_std_1_over_128():
    cfg = drdqn.AgentConfig()
    params = drdqn.init_params(jax.random.PRNGKey(0), cfg, 8, 3, 3)
    assert [w.shape for w, _ in params] == [(3, 8, 128), (3, 128, 128), (3, 128, 128), (3, 128, 3)]
    w = np.concatenate([np.ravel(np.asarray(w)) for w, _ in params[1:3]])
    assert np.std(w) == pytest.approx(1 / 128, rel=0.02)
    assert abs(np.mean(w)) < 1e-4
    b = np.concatenate([np.ravel(np.asarray(b)) for _, b in params])
    assert np.std(b) == pytest.approx(1 / 128, rel=0.1)


@pytest.mark.parametrize("method", ["drdqn", "drdsarsa", "dqn"])
def test_one_update_matches_algorithm_1_written_out(method):
    cfg = tiny(method, learning_rate=1e-3)
    n_nets = C if cfg.decomposed else 1
    params = drdqn.init_params(jax.random.PRNGKey(2), cfg, OBS, ACT, C)
    target = drdqn.init_params(jax.random.PRNGKey(3), cfg, OBS, ACT, C)
    opt = drdqn.make_optimizer(cfg)
    bt = batch()
    new_params, _, loss = drdqn.update(params, target, opt.init(params), bt, cfg, opt)

    s, a = np.asarray(bt["obs"], np.float64), np.asarray(bt["action"])
    s2, done = np.asarray(bt["next_obs"], np.float64), np.asarray(bt["terminated"])
    r = np.asarray(bt["reward"], np.float64)
    r = r if cfg.decomposed else r.sum(1, keepdims=True)
    q_next = np.stack([net_forward(*per_net(target, c), s2) for c in range(n_nets)], -1)
    if cfg.sarsa:
        a_plus = np.asarray(bt["next_action"])
    else:
        a_plus = np.argmax(q_next.sum(-1), axis=1)  # joint greedy action over the summed target Q
    y = np.array(
        [
            [r[i, c] + (0.0 if done[i] else 0.99 * q_next[i, a_plus[i], c]) for c in range(n_nets)]
            for i in range(B)
        ]
    )

    expected_loss = []
    for c in range(n_nets):
        w1, b1, w2, b2 = per_net(params, c)
        q_sa = net_forward(w1, b1, w2, b2, s)[np.arange(B), a]
        err = y[:, c] - q_sa
        expected_loss.append(huber(err).mean())
        # Gradient of mean Huber(y - Q(s, a)) written out by hand (backprop through one layer).
        dq = -np.clip(err, -1, 1) / B  # dL/dQ(s_i, a_i)
        h_pre = s @ w1 + b1
        h = np.maximum(h_pre, 0)
        d_out = np.zeros((B, ACT))
        d_out[np.arange(B), a] = dq
        g_w2, g_b2 = h.T @ d_out, d_out.sum(0)
        d_h = (d_out @ w2.T) * (h_pre > 0)
        g_w1, g_b1 = s.T @ d_h, d_h.sum(0)
        # Adam's first step: m_hat = g, v_hat = g^2, so p <- p - lr * g / (|g| + eps).
        for got, p, g in zip(
            per_net(new_params, c), (w1, b1, w2, b2), (g_w1, g_b1, g_w2, g_b2), strict=True
        ):
            np.testing.assert_allclose(got, p - 1e-3 * g / (np.abs(g) + 1e-8), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(np.asarray(loss), expected_loss, rtol=1e-5)


def test_termination_does_not_bootstrap_truncation_does():
    cfg = tiny()
    params = drdqn.init_params(jax.random.PRNGKey(4), cfg, OBS, ACT, C)
    term = batch(terminated=[True] * B)
    trunc = batch(terminated=[False] * B)  # a time-limit end is stored as not terminated
    y_term = np.asarray(drdqn.td_targets(params, term, cfg))
    y_trunc = np.asarray(drdqn.td_targets(params, trunc, cfg))
    np.testing.assert_allclose(y_term, np.asarray(term["reward"]))
    q_next = np.asarray(networks.q_values(params, trunc["next_obs"]))
    a_plus = q_next.sum(-1).argmax(1)
    np.testing.assert_allclose(
        y_trunc, np.asarray(trunc["reward"]) + 0.99 * q_next[np.arange(B), a_plus], rtol=1e-6
    )


def test_dqn_learns_the_summed_reward():
    cfg = tiny("dqn")
    r = jnp.array([[1.0, -2.0, 0.5]])
    np.testing.assert_allclose(np.asarray(drdqn.agent_reward(r, cfg)), [[-0.5]])
    params = drdqn.init_params(jax.random.PRNGKey(0), cfg, OBS, ACT, C)
    assert params[0][0].shape[0] == 1


def test_epsilon_schedule_per_episode():
    cfg = drdqn.AgentConfig()
    eps = np.asarray([drdqn.epsilon_at(e, cfg) for e in (0, 2750, 5500, 6999)])
    np.testing.assert_allclose(eps, [0.75, 0.425, 0.1, 0.1], atol=1e-6)


def test_huber_is_smooth_l1():
    x = jnp.array([-3.0, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0])
    np.testing.assert_allclose(
        np.asarray(drdqn.huber(x, 1.0)), [2.5, 0.5, 0.125, 0, 0.125, 0.5, 2.5]
    )


def test_bad_agent_config():
    with pytest.raises(ValueError, match="agent.method"):
        drdqn.AgentConfig(method="ppo")
    with pytest.raises(ValueError, match="agent.learning_rate"):
        drdqn.AgentConfig(learning_rate=0)
