"""The host loop learns on a real MO-Gymnasium environment with the same compiled update."""

import warnings

import numpy as np
import pytest

from xrlflight.agents import drdqn
from xrlflight.agents.drdqn import AgentConfig
from xrlflight.agents.host_loop import train_host

mo_gym = pytest.importorskip("mo_gymnasium")


def onehot(obs):
    return np.eye(121, dtype=np.float32)[int(obs[0]) * 11 + int(obs[1])]


def greedy_return(env, params, seed=1):
    obs, _ = env.reset(seed=seed)
    total = np.zeros(2)
    for _ in range(100):
        obs, r, term, trunc, _ = env.step(int(drdqn.greedy_action(params, onehot(obs))))
        total += r
        if term or trunc:
            break
    return total


def test_drdqn_host_loop_learns_deep_sea_treasure():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = mo_gym.make("deep-sea-treasure-v0")
    cfg = AgentConfig(
        hidden=(64,),
        init_std=None,
        learning_rate=1e-3,
        buffer_size=20_000,
        target_update_steps=200,
        epsilon_start=1.0,
        epsilon_end=0.05,
        epsilon_decay_episodes=600,
        learning_starts=200,
    )
    res = train_host(
        env,
        cfg,
        800,
        seed=0,
        obs_transform=onehot,
        reward_names=("treasure", "time"),
        max_episode_steps=100,
    )
    assert res.episode_returns.shape == (800, 2) and res.losses.shape == (800, 2)
    treasure, time_penalty = greedy_return(env, res.params)
    # The nearest treasure (0.7, one step) is the myopic trap; the best total is about 7.
    assert treasure >= 8.2 and treasure + time_penalty >= 5.0
    assert res.episode_returns[-100:].sum(1).mean() > 3.0


def test_host_loop_needs_a_vector_reward():
    import gymnasium as gym

    env = gym.make("CartPole-v1")
    with pytest.raises(ValueError, match="reward_dim"):
        train_host(env, AgentConfig(hidden=(4,), buffer_size=100, batch_size=8), 1)
