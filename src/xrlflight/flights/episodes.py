"""An agent's greedy returns over many episodes of a foreign environment, on unseen seeds.

The episodes of a bridged environment (`envs/bridge.py`) are decided by their reset seeds;
training draws them below `bridge.SEED_SPACE`, so seeds from `SEED_SPACE` on are episodes the
agent never trained on. All episodes fly at once: one compiled rollout, in batches the
spec's `max_batch` bounds (live environments on the host).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.agents import rollout
from xrlflight.envs import bridge, registry
from xrlflight.envs.core import FunctionalEnv

SOLVED_RETURN = 200.0  # Lunar Lander's "solved": a mean return of 200 over 100 episodes


@partial(jax.jit, static_argnames=("action_shape",))
def _returns(agent, env: FunctionalEnv, seeds, *, action_shape):
    states, obs = jax.vmap(
        lambda s: bridge.seeded_reset(s, env.params, env.spec, action_shape))(seeds)
    traj = rollout.rollout(env, agent, states, obs, env.max_steps)
    alive = traj.alive[..., None]
    return (traj.reward * alive).sum(1), traj.alive.sum(1), (traj.terminated & traj.alive).any(1)


def evaluate_episodes(agent, episodes: int = 100, first_seed: int = bridge.SEED_SPACE) -> dict:
    """The greedy returns of `agent` (a TrainedAgent of a bridged environment) over the
    episodes of seeds first_seed, first_seed + 1, ...: per episode and per reward type, and
    their summary (mean, standard deviation, the share of episodes that end in a terminal
    state, whether the mean reaches SOLVED_RETURN)."""
    env = registry.make_env(agent.config.env, agent.config.env_config)
    if not bridge.is_replayed(env):
        raise ValueError(f"{env.spec.name} is not a bridged environment: evaluate it with "
                         "`xrlflight evaluate`")
    if not 1 <= episodes <= 10_000:
        raise ValueError(f"episodes must be from 1 to 10000, got {episodes}")
    shape = bridge.host(env.params.key).described.action_shape
    seeds = np.arange(first_seed, first_seed + episodes, dtype=np.int64)
    batch = env.spec.max_batch or episodes
    per_type, lengths, ended = [], [], []
    for i in range(0, episodes, batch):
        part = seeds[i: i + batch]
        padded = np.concatenate([part, np.full(batch - part.size, part[0])]) \
            if part.size < batch and episodes > batch else part
        r, n, t = jax.device_get(_returns(agent.agent, env, jnp.asarray(padded, jnp.int32),
                                          action_shape=tuple(shape)))
        per_type.append(r[: part.size])
        lengths.append(n[: part.size])
        ended.append(t[: part.size])
    per_type = np.concatenate(per_type).astype(float)
    total = per_type.sum(1)
    return {
        "env": env.spec.name,
        "episodes": episodes,
        "seeds": [int(seeds[0]), int(seeds[-1])],
        "mean_return": float(total.mean()),
        "std_return": float(total.std()),
        "solved": bool(total.mean() >= SOLVED_RETURN),
        "mean_return_per_type": dict(zip(env.spec.reward_names,
                                         per_type.mean(0).tolist(), strict=True)),
        "terminated_share": float(np.concatenate(ended).mean()),
        "mean_length": float(np.concatenate(lengths).mean()),
        "returns": total.tolist(),
    }


@partial(jax.jit, static_argnames=("action_shape",))
def _fly_seed(agent, env: FunctionalEnv, seed, *, action_shape):
    state, obs = bridge.seeded_reset(seed, env.params, env.spec, action_shape)
    states, obs = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], state), obs[None]
    traj = jax.tree_util.tree_map(lambda x: x[0],
                                  rollout.rollout(env, agent, states, obs, env.max_steps))
    return traj, jax.vmap(env.physical, in_axes=(0, None))(traj.states, env.params)


def fly_seed(agent, seed: int):
    """The greedy flight (`flights.flight.Flight`) of `agent` through the episode of `seed`
    of its bridged environment (seeds from `bridge.SEED_SPACE` on: unseen in training)."""
    from xrlflight.flights.flight import record_flight

    env = registry.make_env(agent.config.env, agent.config.env_config)
    if not bridge.is_replayed(env):
        raise ValueError(f"{env.spec.name} is not a bridged environment: fly it with `fly`")
    shape = bridge.host(env.params.key).described.action_shape
    traj, phys = jax.device_get(_fly_seed(agent.agent, env, jnp.int32(seed),
                                          action_shape=tuple(shape)))
    return record_flight(env, f"seed {int(seed)}", traj, phys)
