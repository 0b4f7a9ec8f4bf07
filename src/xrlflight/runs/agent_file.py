"""A trained agent as a small shippable file: parameters, configuration, names, metadata."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np

from xrlflight.agents import drdqn, networks
from xrlflight.common import config_io
from xrlflight.runs import checkpoint
from xrlflight.runs.config import TrainConfig, make_env

SHIPPED_AGENT = (
    Path(__file__).resolve().parents[1] / "data" / "agents" / "citation-drdqn" / "agent.npz"
)


@dataclass(frozen=True)
class TrainedAgent:
    """A loaded agent: call `q(obs)` for decomposed Q-values [..., actions, C]."""

    params: Any
    config: TrainConfig
    reward_names: tuple[str, ...]
    action_names: tuple[str, ...]
    meta: dict
    path: Path | None = None

    def q(self, obs) -> jax.Array:
        return networks.q_values(self.params, obs)

    def greedy(self, obs) -> jax.Array:
        return drdqn.greedy_action(self.params, obs)

    @property
    def decomposed(self) -> bool:
        return self.config.agent.decomposed

    @property
    def q_names(self) -> tuple[str, ...]:
        """Names of the Q components: the reward types, or ("total",) for DQN."""
        return self.reward_names if self.decomposed else ("total",)


def save_agent(path: str | Path, params, config: TrainConfig, meta: dict) -> Path:
    env = make_env(config)
    action_names = _action_names(config)
    full_meta = {
        "format": checkpoint.AGENT_FORMAT,
        "config": config_io.to_dict(config),
        "reward_names": list(env.reward_names),
        "action_names": list(action_names),
        **meta,
    }
    return checkpoint.save_npz(path, params, full_meta)


def _action_names(config: TrainConfig) -> tuple[str, ...]:
    if config.env == "citation":
        return tuple(f"{d:+g} deg" if d else "0 deg" for d in config.citation.action_deltas_deg)
    from xrlflight.envs.cliffworld import ACTION_NAMES

    return tuple(ACTION_NAMES)


def load_agent(path: str | Path | None = None) -> TrainedAgent:
    """Load an exported agent (default: the shipped autopilot)."""
    path = Path(path) if path is not None else SHIPPED_AGENT
    if path.is_dir():
        path = path / "agent.npz"
    arrays, meta = checkpoint.read_npz(path, checkpoint.AGENT_FORMAT)
    try:
        config = config_io.from_dict(TrainConfig, meta["config"])
    except (KeyError, config_io.ConfigError) as err:
        raise checkpoint.CheckpointError(
            f"{path}: bad configuration in agent file: {err}"
        ) from None
    env = make_env(config)
    template = drdqn.init_params(
        jax.random.PRNGKey(0), config.agent, env.obs_dim, env.num_actions, env.num_rewards
    )
    params = checkpoint.restore_tree(arrays, template, path)
    return TrainedAgent(
        params=params,
        config=config,
        reward_names=tuple(meta["reward_names"]),
        action_names=tuple(meta["action_names"]),
        meta=meta,
        path=path,
    )


def agent_summary(agent: TrainedAgent) -> dict:
    m = agent.meta
    keys = ("version", "seed", "episodes", "env_steps", "training_time_s", "created")
    return {k: m.get(k) for k in keys} | {
        "method": agent.config.agent.method,
        "parameters": int(sum(np.asarray(x).size for x in jax.tree_util.tree_leaves(agent.params))),
    }
