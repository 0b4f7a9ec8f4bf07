"""drDQN and its relatives (DQN, drDSARSA, DSARSA) with the manoeuvre heads that ride on them.

- `algorithm.py`: the configuration and the update, thesis Algorithm 1, top to bottom;
- `manoeuvres.py`: the learned values of held manoeuvres (docs/manoeuvres.md);
- `learner.py`: one seed's learning for the compiled trainer (`agents.agent.Learner`);
- `values.py`: the agent behind the seam (`agents.agent.Agent`): its Q-values and policy.

The algorithm's names are exported here, so `drdqn.AgentConfig`, `drdqn.update` and the rest
read as before.
"""

from xrlflight.agents.drdqn.algorithm import (
    ALL_METHODS,
    METHODS,
    AgentConfig,
    agent_reward,
    epsilon_at,
    epsilon_greedy,
    epsilon_greedy_q,
    greedy_action,
    head_signs,
    huber,
    init_params,
    losses,
    make_optimizer,
    num_nets,
    td_targets,
    update,
)
from xrlflight.agents.drdqn.values import KIND, TYPE

__all__ = [
    "ALL_METHODS", "KIND", "METHODS", "TYPE", "AgentConfig", "agent_reward", "epsilon_at",
    "epsilon_greedy", "epsilon_greedy_q", "greedy_action", "head_signs", "huber", "init_params",
    "losses", "make_optimizer", "num_nets", "td_targets", "update",
]
