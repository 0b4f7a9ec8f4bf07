"""Fly a trained agent greedily through a reference profile and record everything.

The whole flight is one compiled `lax.scan` over the functional core. Decision k is taken at
t_k = k * dt_s in state s_k; `q[k]` are the decomposed Q-values there and `action[k]` the
greedy choice. Physical quantities are absolute, in the units a person reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.agents import networks
from xrlflight.envs import citation
from xrlflight.envs.references import ReferenceProfile, resolve_profiles
from xrlflight.runs.agent_file import TrainedAgent


@dataclass(frozen=True)
class Flight:
    """A recorded greedy flight of n decisions (n + 1 states)."""

    reference: str
    t_s: np.ndarray  # [n + 1]
    obs: np.ndarray  # [n + 1, 8]
    q: np.ndarray  # [n + 1, actions, C] decomposed Q at each state
    action: np.ndarray  # [n] greedy action index taken at t_k
    reward: np.ndarray  # [n, 3] reward vector of step k (on the state reached)
    physical: dict[str, np.ndarray]  # each [n + 1], absolute
    x: np.ndarray  # [n + 1, 6] model state (deviation from trim), for verification
    delta_e_rad: np.ndarray  # [n + 1] elevator deviation from trim
    dt_s: float

    @property
    def n_steps(self) -> int:
        return int(self.action.shape[0])

    def step_at(self, t_s: float) -> int:
        """The decision index nearest to time t_s; errors outside the flight."""
        k = int(round(t_s / self.dt_s))
        if not 0 <= k < self.n_steps:
            raise ValueError(
                f"time {t_s:g} s is outside the flight's decisions "
                f"[0, {(self.n_steps - 1) * self.dt_s:g}] s"
            )
        return k


@partial(jax.jit, static_argnames=())
def _fly(params, env_params: citation.CitationParams):
    state, obs = citation.reset_to_profile(0, env_params)

    def body(carry, _):
        state, obs = carry
        q = networks.q_values(params, obs)
        action = jnp.argmax(q.sum(-1))
        new, obs2, reward, _, _ = citation.step(None, state, action, env_params)
        rec = (state, obs, q, action, reward)
        return (new, obs2), rec

    (last, last_obs), (states, obs_seq, q_seq, actions, rewards) = jax.lax.scan(
        body, (state, obs), None, length=env_params.max_steps
    )
    q_last = networks.q_values(params, last_obs)
    all_states = jax.tree_util.tree_map(
        lambda a, b: jnp.concatenate([a, b[None]], axis=0), states, last
    )
    phys = jax.vmap(citation.physical, in_axes=(0, None))(all_states, env_params)
    return (
        all_states,
        jnp.concatenate([obs_seq, last_obs[None]]),
        jnp.concatenate([q_seq, q_last[None]]),
        actions,
        rewards,
        phys,
    )


def fly(agent: TrainedAgent, reference: str | ReferenceProfile) -> Flight:
    """Fly `agent` greedily through one reference profile (a name, a file, or a profile)."""
    if agent.config.env != "citation":
        raise ValueError(
            f"fly() needs an aircraft agent; this one was trained on {agent.config.env}"
        )
    profiles = resolve_profiles(reference)
    if len(profiles) != 1:
        raise ValueError(f"fly one profile at a time; {reference!r} names {len(profiles)}")
    env_params = citation.make_params(agent.config.citation, profiles[0])
    states, obs, q, actions, rewards, phys = jax.device_get(_fly(agent.params, env_params))
    dt = agent.config.citation.dt_s
    return Flight(
        reference=profiles[0].name,
        t_s=np.arange(env_params.max_steps + 1) * dt,
        obs=np.asarray(obs),
        q=np.asarray(q),
        action=np.asarray(actions),
        reward=np.asarray(rewards),
        physical={k: np.asarray(v, dtype=float) for k, v in phys.items()},
        x=np.asarray(states.x),
        delta_e_rad=np.asarray(states.delta_e_rad),
        dt_s=dt,
    )
