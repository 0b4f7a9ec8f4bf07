"""A trained agent as a small shippable file: parameters, configuration, names, metadata.

Loading needs nothing but the file: the network shapes come from the stored arrays and the
environment's spec from the stored configuration, so an agent trained on a reference file
still loads once that file is gone.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np

from xrlflight.agents import types
from xrlflight.agents.agent import Agent
from xrlflight.agents.drdqn import manoeuvres
from xrlflight.common import config_io
from xrlflight.envs.spec import EnvSpec
from xrlflight.runs import checkpoint
from xrlflight.runs.config import TrainConfig

_AGENTS = Path(__file__).resolve().parents[1] / "data" / "agents"
# The shipped agents by name; every --agent option takes a name or a path. "activity" (the
# default) is the autopilot continued with an elevator-activity reward type, so that it holds
# its elevator where working it gains nothing, with learned manoeuvre values (docs/manoeuvres.md,
# "the policy lever"): its explanations compare manoeuvres whose consequences it can tell.
# "manoeuvres" is the first autopilot's policy with manoeuvre values; "autopilot" that policy
# as first shipped (one-step comparisons only); "thesis" reproduces the thesis's agent.
SHIPPED_AGENTS = {
    "activity": _AGENTS / "autopilot-activity" / "agent.npz",
    "manoeuvres": _AGENTS / "autopilot-manoeuvres" / "agent.npz",
    "autopilot": _AGENTS / "autopilot-drdqn" / "agent.npz",
    "thesis": _AGENTS / "citation-drdqn" / "agent.npz",
    # The JSBSim T-37's (docs/jsbsim.md, docs/results/jsbsim/): the autopilot trained on its
    # linearisation, and that agent continued on the nonlinear aircraft.
    "t37-linear": _AGENTS / "t37-linear-drdqn" / "agent.npz",
    "t37": _AGENTS / "t37-nonlinear-drdqn" / "agent.npz",
    # The Cessna 172's (docs/jsbsim.md, docs/results/c172p/): the autopilot on its linearisation.
    "c172p-linear": _AGENTS / "c172p-linear-drdqn" / "agent.npz",
    # SAC-D with a continuous elevator (docs/sacd.md): the combined policy of "Lag" with its
    # manoeuvre heads; not the default, since its explanations miss the truth targets.
    "sacd": _AGENTS / "autopilot-sacd" / "agent.npz",
    # Lunar Lander with eight reward types (docs/foreign-envs.md): `demo --env lunar-lander`.
    "lunar-lander": _AGENTS / "lunar-lander-drdqn" / "agent.npz",
}
DEFAULT_AGENT = "activity"
SHIPPED_AGENT = SHIPPED_AGENTS[DEFAULT_AGENT]
THESIS_AGENT = SHIPPED_AGENTS["thesis"]


def shipped_name(path: str | Path | None) -> str | None:
    """The shipped agent's name if `path` is one of the shipped agent files, else None."""
    if path is None:
        return None
    resolved = Path(path).resolve()
    return next((n for n, f in SHIPPED_AGENTS.items() if f.resolve() == resolved), None)


def agent_path(path: str | Path | None = None) -> Path:
    """The agent file a user means: a shipped agent's name, a file, or a run folder (None:
    the default shipped agent). A file or folder of that name wins over a shipped name."""
    if path is None:
        return SHIPPED_AGENT
    p = Path(path)
    if str(path) in SHIPPED_AGENTS and not p.exists():
        return SHIPPED_AGENTS[str(path)]
    return p / "agent.npz" if p.is_dir() else p


MANOEUVRE_TREE = "manoeuvre"  # the prefix of the manoeuvre heads' entries in an agent file


@dataclass(frozen=True)
class TrainedAgent:
    """A loaded agent: its file's parameters, configuration and names, behind the agent seam
    (`agents/agent.py`): `act(obs)` the greedy actions, `q(obs, actions=None)` decomposed
    values [..., candidates, C], `agent` the seam record that compiled code flies; where it
    learned them, `plan_gaps(obs, horizon_s)` for its manoeuvre values."""

    params: Any
    config: TrainConfig
    reward_names: tuple[str, ...]
    action_names: tuple[str, ...]
    meta: dict
    path: Path | None = None
    manoeuvre_params: Any = None  # agents/drdqn/manoeuvres.py; None: no manoeuvre heads

    @property
    def agent(self) -> Agent:
        """The seam record (a pytree: pass it into compiled code)."""
        return Agent(kind=types.agent_type(self.config.agent.method).kind, params=self.params)

    def q(self, obs, actions=None) -> jax.Array:
        """Decomposed values [..., candidates, C] of every action (None) or the given ones."""
        return self.agent.q(obs, actions)

    def act(self, obs) -> jax.Array:
        """The greedy actions [...]."""
        return self.agent.act(obs)

    @property
    def horizons_s(self) -> tuple[float, ...]:
        """The manoeuvre horizons the agent learned values for (s; () for none)."""
        return self.config.agent.manoeuvres.horizons_s if self.manoeuvre_params is not None else ()

    @property
    def continuous(self) -> bool:
        """Whether its actions are vectors of a continuous space (SAC-D's commands)."""
        return self.agent.kind.continuous

    def plan_gaps(self, obs, horizon_s: float, commands=None) -> jax.Array:
        """What the agent believes its plan gains over holding each action for `horizon_s`:
        D_c(s, a, h) = V_c(s) - Q_c(s, a, h), [..., ensemble, actions, C]; a continuous
        agent's held commands are given ([..., K, d], the spec's units)."""
        mcfg = self.config.agent.manoeuvres
        if horizon_s not in self.horizons_s:
            have = ", ".join(f"{h:g}" for h in self.horizons_s) or "none"
            raise ValueError(
                f"the agent has learned no manoeuvre values at {horizon_s:g} s (its horizons: "
                f"{have} s)"
            )
        steps = manoeuvres.horizon_steps(mcfg, self.spec.dt_s)
        gaps = types.agent_type(self.config.agent.method).manoeuvre_gaps(
            mcfg, steps, float(self.spec.dt_s or 1.0), self.manoeuvre_params, self.params,
            obs, len(self.action_names), len(self.reward_names), commands,
        )
        return gaps[..., self.horizons_s.index(horizon_s), :, :]

    @property
    def spec(self) -> EnvSpec:
        """The spec of the environment the agent was trained on."""
        return self.config.spec

    @property
    def decomposed(self) -> bool:
        return self.config.agent.decomposed

    @property
    def q_names(self) -> tuple[str, ...]:
        """Names of the Q components: the reward types, or ("total",) for DQN."""
        return types.agent_type(self.config.agent.method).q_names(self.config.agent,
                                                                  self.reward_names)

    @property
    def q_signs(self) -> tuple[float, ...]:
        """Per Q component, the sign its values are bounded to by the reward ranges of the
        spec: -1 never positive, +1 never negative, 0 either."""
        return types.agent_type(self.config.agent.method).q_signs(self.config.agent,
                                                                  self.spec.reward_ranges)


def save_agent(path: str | Path, params, config: TrainConfig, meta: dict,
               manoeuvre_params=None) -> Path:
    spec = config.spec
    full_meta = {
        "format": checkpoint.AGENT_FORMAT,
        "config": config_io.to_dict(config),
        "reward_names": list(spec.reward_names),
        "action_names": list(spec.action_names),
        **meta,
    }
    extra = {} if manoeuvre_params is None else {MANOEUVRE_TREE: manoeuvre_params}
    return checkpoint.save_npz(path, params, full_meta, extra_trees=extra)


def load_agent(path: str | Path | None = None) -> TrainedAgent:
    """Load an exported agent: a shipped agent's name ("activity", the default, "manoeuvres",
    "autopilot" or "thesis"), an agent file or its run folder."""
    path = agent_path(path)
    arrays, meta = checkpoint.read_npz(path, checkpoint.AGENT_FORMAT)
    try:
        config = config_io.from_dict(TrainConfig, meta["config"])
        reward_names = tuple(meta["reward_names"])
        action_names = tuple(meta["action_names"])
    except KeyError as err:
        raise checkpoint.CheckpointError(
            f"{path}: not a complete agent file: its metadata has no key {err}"
        ) from None
    except (TypeError, config_io.ConfigError) as err:
        raise checkpoint.CheckpointError(
            f"{path}: bad configuration in agent file: {err}"
        ) from None
    kind = types.agent_type(config.agent.method)
    num_actions = (len(action_names) if kind.action_size is None
                   else kind.action_size(config.spec))
    obs_dim = kind.file_obs_dim(arrays)
    if obs_dim is None:
        raise checkpoint.CheckpointError(f"{path}: no first-layer weights [C, obs, out] found")
    template = jax.eval_shape(
        lambda k: kind.template(
            k, config.agent, obs_dim, num_actions, len(reward_names),
            config.spec.reward_ranges,
        ),
        jax.random.PRNGKey(0),
    )
    m_arrays = checkpoint.split_prefix(arrays, MANOEUVRE_TREE)
    params = checkpoint.restore_tree(arrays, template, path)
    m_params = None
    mcfg = config.agent.manoeuvres
    if mcfg.enabled and kind.manoeuvre_template is None:
        raise checkpoint.CheckpointError(
            f"{path}: its configuration names manoeuvre heads, which a {config.agent.method} "
            "agent does not have")
    if mcfg.enabled:
        if not m_arrays:
            raise checkpoint.CheckpointError(
                f"{path}: its configuration names manoeuvre heads but the file holds none"
            )
        m_template = jax.eval_shape(
            lambda k: kind.manoeuvre_template(k, mcfg, obs_dim, num_actions, len(reward_names)),
            jax.random.PRNGKey(0),
        )
        m_params = checkpoint.restore_tree(m_arrays, m_template, path)
    elif m_arrays:
        raise checkpoint.CheckpointError(
            f"{path}: manoeuvre heads that its configuration does not name"
        )
    every = arrays | {MANOEUVRE_TREE + k: v for k, v in m_arrays.items()}
    bad = [k for k, v in every.items() if v.dtype.kind == "f" and not np.isfinite(v).all()]
    if bad:
        raise checkpoint.CheckpointError(
            f"{path}: corrupted agent file: non-finite weights in {', '.join(sorted(bad)[:3])}"
        )
    return TrainedAgent(
        params=params,
        config=config,
        reward_names=reward_names,
        action_names=action_names,
        meta=meta,
        path=path,
        manoeuvre_params=m_params,
    )


def agent_summary(agent: TrainedAgent) -> dict:
    m = agent.meta
    keys = ("version", "seed", "episodes", "env_steps", "training_time_s", "created")
    return {k: m.get(k) for k in keys} | {
        "method": agent.config.agent.method,
        "parameters": int(sum(np.asarray(x).size for x in jax.tree_util.tree_leaves(agent.params))),
    }
