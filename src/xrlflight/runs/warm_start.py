"""Start a run from a trained agent's weights (fine-tuning, an agent moved to another model).

`TrainConfig.init_agent` names an agent (a shipped name, an agent file or its run folder);
`init_agent_sha256` is that file's digest, recorded when the run starts so that a run resumed
before its first checkpoint starts from the same weights, or is refused. The run takes the
agent's network parameters for its online and target networks and starts a fresh optimizer,
an empty replay buffer and its own epsilon schedule: what a new run does, from other weights.

The agent must fit the run: the same observation size, actions, reward types (in order) and
network shapes. Its training environment may differ (the point: the linearised aircraft's
agent continues on the nonlinear one). A decomposed run may add reward types after the
agent's own (e.g. the elevator-activity type): the agent's networks are taken for its types
and the run's fresh networks for the added ones (`with_added_types`), since each type has a
network of its own.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from xrlflight.common.files import file_sha256
from xrlflight.runs.agent_file import TrainedAgent, agent_path, load_agent
from xrlflight.runs.config import TrainConfig


def with_digest(cfg: TrainConfig) -> TrainConfig:
    """`cfg` with the digest of its init agent filled in (checked if it is given already)."""
    if not cfg.init_agent:
        if cfg.agent.manoeuvres.freeze_policy:
            raise ValueError(
                "agent.manoeuvres.freeze_policy keeps a trained policy's one-step heads: give "
                "that agent with --init-from AGENT (config init_agent)"
            )
        return cfg
    path = agent_path(cfg.init_agent)
    if not path.is_file():
        raise FileNotFoundError(f"init_agent {cfg.init_agent!r}: no agent file at {path}")
    digest = file_sha256(path)
    if cfg.init_agent_sha256 and cfg.init_agent_sha256 != digest:
        raise ValueError(
            f"init_agent {cfg.init_agent!r} has changed since the run started (sha256 "
            f"{digest[:12]}..., the run recorded {cfg.init_agent_sha256[:12]}...): give the "
            "agent file it started from, or start a new run"
        )
    return cfg.replace(init_agent_sha256=digest)


def tree_shapes(tree) -> list[tuple[str, tuple[int, ...]]]:
    leaves = jax.tree_util.tree_leaves_with_path(tree)
    return [(jax.tree_util.keystr(p), tuple(np.shape(v))) for p, v in leaves]


def with_added_types(own_params, template_params, own_types: int):
    """The run's parameters with the first `own_types` networks of every layer (the stacked
    axis of `agents/networks.py`) taken from `own_params`; the rest, and the head signs, are
    the template's. ValueError where the shared networks' shapes or signs differ."""
    def take(own, fresh):
        own, fresh = np.asarray(own), np.asarray(fresh)
        if own.shape[1:] != fresh.shape[1:] or own.shape[0] != own_types:
            raise ValueError(f"network shapes differ: {own.shape} against {fresh.shape}")
        return np.concatenate([own, fresh[own_types:]], axis=0).astype(fresh.dtype)

    *own_layers, own_signs = own_params if not isinstance(own_params[-1], tuple) else (
        *own_params, None)
    *layers, signs = template_params if not isinstance(template_params[-1], tuple) else (
        *template_params, None)
    if (own_signs is None) != (signs is None) or (
            signs is not None and not np.array_equal(np.asarray(own_signs),
                                                     np.asarray(signs)[:own_types])):
        raise ValueError("the shared reward types' head bounds differ (agent.bounded_heads)")
    out = tuple((take(w0, w1), take(b0, b1)) for (w0, b0), (w1, b1) in zip(own_layers, layers,
                                                                              strict=True))
    return out if signs is None else (*out, signs)


def initial_agent(cfg: TrainConfig, template_params) -> TrainedAgent:
    """The init agent of `cfg`, checked against the run's spec and network (`template_params`:
    the parameters the run would start from)."""
    cfg = with_digest(cfg)
    agent = load_agent(cfg.init_agent)
    spec, own = cfg.spec, agent.spec
    problems = []
    own_types, run_types = tuple(own.reward_names), tuple(spec.reward_names)
    added = (own_types != run_types and run_types[:len(own_types)] == own_types
             and agent.decomposed and cfg.agent.decomposed and cfg.agent.method == "drdqn"
             and agent.manoeuvre_params is None)
    if own_types != run_types and not added:
        problems.append(f"reward types {list(own_types)} against {list(run_types)} (a "
                        "decomposed drDQN run may only add types after the agent's own)")
    if own.num_actions != spec.num_actions:
        problems.append(f"{own.num_actions} actions against {spec.num_actions}")
    if own.obs_dim != spec.obs_dim:
        problems.append(f"observation size {own.obs_dim} against {spec.obs_dim}")
    if agent.decomposed != cfg.agent.decomposed:
        problems.append("a decomposed agent against an undecomposed run, or the reverse")
    if not problems and added:
        try:
            params = with_added_types(agent.params, template_params, len(own_types))
        except ValueError as err:
            problems.append(str(err))
        else:
            agent = dataclasses.replace(agent, params=params)
    if not problems and tree_shapes(agent.params) != tree_shapes(template_params):
        problems.append("network shapes differ (agent.hidden, agent.bounded_heads, method)")
    if problems:
        raise ValueError(f"init_agent {cfg.init_agent!r} does not fit this run: "
                         + "; ".join(problems))
    return agent
