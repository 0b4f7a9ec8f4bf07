"""Fly a trained agent greedily, or a controller, and record everything: the record every
consumer reads.

The whole flight is one compiled rollout (`xrlflight.agents.rollout`), the same for an agent
(`fly`: the seam's `Agent`, greedy on its values) and a controller (`fly_controller`: a
policy with a memory of its own, `xrlflight.controllers`). Decision k is taken at
t_k = k * dt_s in state s_k; `q[k]` are the decomposed Q-values there and `action[k]` the
greedy choice. The record keeps the environment state at every step (`states`) and the
environment itself, so verification and explanations continue from any decision without
rebuilding a state by hand. Physical quantities are the environment's readout, in the units a
person reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from xrlflight.agents import rollout
from xrlflight.agents.agent import Agent
from xrlflight.controllers import Controller
from xrlflight.envs import registry
from xrlflight.envs.core import FunctionalEnv
from xrlflight.envs.references import ReferenceProfile, resolve_profiles
from xrlflight.runs.agent_file import TrainedAgent


@dataclass(frozen=True)
class Flight:
    """A recorded greedy flight of n decisions (n + 1 states)."""

    reference: str
    t_s: np.ndarray  # [n + 1] (steps for an environment without time)
    obs: np.ndarray  # [n + 1, obs_dim]
    # [n + 1, actions, C] decomposed Q at each state; None for a controller without Q-values
    # (a classical baseline such as `xrlflight.controllers.pid`: evaluated, never explained)
    q: np.ndarray | None
    action: np.ndarray  # [n] action index taken at t_k (the agent's: greedy)
    reward: np.ndarray  # [n, C] reward vector of step k (on the state reached)
    physical: dict[str, np.ndarray]  # each [n + 1], the environment's readout
    states: Any  # the environment state pytree, leaves [n + 1, ...]
    env: FunctionalEnv  # the environment flown (its spec, functions and parameters)
    dt_s: float
    terminated: bool = False  # ended in a terminal state (else at the time limit)

    @property
    def n_steps(self) -> int:
        return int(self.action.shape[0])

    def state_at(self, k: int):
        """The environment state before decision k."""
        return jax.tree_util.tree_map(lambda a: a[k], self.states)

    def step_at(self, t_s: float) -> int:
        """The decision index nearest to time t_s; errors outside the flight."""
        k = int(round(t_s / self.dt_s))
        if not 0 <= k < self.n_steps:
            raise ValueError(
                f"time {t_s:g} s is outside the flight's decisions "
                f"[0, {(self.n_steps - 1) * self.dt_s:g}] s"
            )
        return k


@jax.jit
def _fly(pilot, key, env: FunctionalEnv):
    """One episode of `pilot` (an Agent or a Controller) from the environment's reset."""
    state, obs = env.reset(key, env.params)
    add_axis = lambda x: jax.numpy.asarray(x)[None]  # noqa: E731
    states, obs = jax.tree_util.tree_map(add_axis, state), obs[None]
    if isinstance(pilot, Agent):
        traj = rollout.rollout(env, pilot, states, obs, env.max_steps)
    else:
        traj = rollout.rollout_policy(env, pilot.policy(env), pilot.engage(env, obs), states,
                                      obs, env.max_steps)
    traj = jax.tree_util.tree_map(lambda x: x[0], traj)
    phys = jax.vmap(env.physical, in_axes=(0, None))(traj.states, env.params)
    return traj, phys


def flight_env(agent: TrainedAgent, reference: str | ReferenceProfile | None = None):
    """(environment, reference name): the agent's environment flying `reference`.

    reference: for environments that fly reference profiles, one profile (a name, a file, or
    a ReferenceProfile); None flies the agent's own configuration (which must name one).
    """
    spec = agent.spec
    config = agent.config.env_config
    if not spec.references:
        if reference is not None:
            raise ValueError(f"the {spec.name} environment flies no reference profiles")
        return registry.make_env(agent.config.env, config), spec.name
    field = registry.entry(agent.config.env).reference_field
    chosen = getattr(config, field) if reference is None else reference
    profiles = resolve_profiles(chosen)
    if len(profiles) != 1:
        raise ValueError(f"fly one profile at a time; {chosen!r} names {len(profiles)}")
    config = registry.with_reference(agent.config.env, config, profiles[0])
    return registry.make_env(agent.config.env, config), profiles[0].name


def fly(
    agent: TrainedAgent, reference: str | ReferenceProfile | None = None, *, seed: int = 0
) -> Flight:
    """Fly `agent` greedily through one episode (one reference profile where the environment
    flies them; `seed` draws the start where the environment's reset is random)."""
    env, name = flight_env(agent, reference)
    traj, phys = jax.device_get(
        _fly(agent.agent, jax.random.PRNGKey(seed), env)
    )
    return record_flight(env, name, traj, phys)


def fly_controller(controller: Controller, env: FunctionalEnv, name: str, *,
                   seed: int = 0) -> Flight:
    """`controller`'s flight through `env` (one episode; `name` names its reference): the
    same Flight record as an agent's, without Q-values (`q` is None). ValueError where the
    controller cannot fly `env`."""
    ready = controller.check(env)
    traj, phys = jax.device_get(_fly(ready, jax.random.PRNGKey(seed), env))
    return record_flight(env, name, traj, phys)


def record_flight(env: FunctionalEnv, name: str, traj: rollout.Trajectory, phys: dict) -> Flight:
    """The Flight of one recorded rollout (`traj` and its readout `phys`, on the host, without
    the rollout axis), cut at its first termination or at the time limit."""
    n = int(np.asarray(traj.alive).sum())
    traj = jax.tree_util.tree_map(lambda x: x[: n + 1], traj)
    phys = {k: v[: n + 1] for k, v in phys.items()}
    dt = env.spec.dt_s
    return Flight(
        reference=name,
        t_s=np.arange(n + 1) * (dt if dt is not None else 1.0),
        obs=np.asarray(traj.obs),
        q=None if traj.q is None else np.asarray(traj.q),
        action=np.asarray(traj.action[:n]),
        reward=np.asarray(traj.reward[:n]),
        terminated=bool(np.asarray(traj.terminated)[n - 1]),
        physical={k: np.asarray(v, dtype=float) for k, v in phys.items()},
        states=traj.states,
        env=env,
        dt_s=float(dt if dt is not None else 1.0),
    )
