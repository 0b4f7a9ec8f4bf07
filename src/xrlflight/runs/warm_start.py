"""Start a run from a trained agent's weights (fine-tuning, an agent moved to another model).

`TrainConfig.init_agent` names an agent (a shipped name, an agent file or its run folder);
`init_agent_sha256` is that file's digest, recorded when the run starts so that a run resumed
before its first checkpoint starts from the same weights, or is refused. The run takes the
agent's network parameters for its online and target networks and starts a fresh optimizer,
an empty replay buffer and its own epsilon schedule: what a new run does, from other weights.

The agent must fit the run: the same observation size, actions, reward types (in order) and
network shapes. Its training environment may differ (the point: the linearised aircraft's
agent continues on the nonlinear one).
"""

from __future__ import annotations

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


def initial_agent(cfg: TrainConfig, template_params) -> TrainedAgent:
    """The init agent of `cfg`, checked against the run's spec and network (`template_params`:
    the parameters the run would start from)."""
    cfg = with_digest(cfg)
    agent = load_agent(cfg.init_agent)
    spec, own = cfg.spec, agent.spec
    problems = []
    if tuple(own.reward_names) != tuple(spec.reward_names):
        problems.append(f"reward types {list(own.reward_names)} against {list(spec.reward_names)}")
    if own.num_actions != spec.num_actions:
        problems.append(f"{own.num_actions} actions against {spec.num_actions}")
    if own.obs_dim != spec.obs_dim:
        problems.append(f"observation size {own.obs_dim} against {spec.obs_dim}")
    if agent.decomposed != cfg.agent.decomposed:
        problems.append("a decomposed agent against an undecomposed run, or the reverse")
    if not problems and tree_shapes(agent.params) != tree_shapes(template_params):
        problems.append("network shapes differ (agent.hidden, agent.bounded_heads, method)")
    if problems:
        raise ValueError(f"init_agent {cfg.init_agent!r} does not fit this run: "
                         + "; ".join(problems))
    return agent
