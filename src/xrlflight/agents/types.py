"""The agent types by `AgentConfig.method`: the one place that names them.

The training driver, the trainer and the agent files look a type up here, so a new type is
its package plus its line below.
"""

from __future__ import annotations

from xrlflight.agents import drdqn, sacd
from xrlflight.agents.agent import Agent, AgentType

TYPES: dict[str, AgentType] = {method: drdqn.TYPE for method in drdqn.METHODS}
TYPES["sacd"] = sacd.TYPE  # SAC-D, a continuous elevator (agents/sacd/)


def agent_type(method: str) -> AgentType:
    """The type that trains and flies `method`; ValueError naming the known ones."""
    if method not in TYPES:
        raise ValueError(f"agent.method must be one of {', '.join(TYPES)}, got {method!r}")
    return TYPES[method]


def as_agent(agent_or_params) -> Agent:
    """An Agent as is; bare parameters as drDQN's (what callers passed before the seam)."""
    if isinstance(agent_or_params, Agent):
        return agent_or_params
    return Agent(kind=drdqn.KIND, params=agent_or_params)
