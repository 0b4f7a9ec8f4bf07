"""SAC-D: soft actor-critic with one value per reward type (MacGlashan et al. 2022), for a
continuous action space (`EnvSpec.continuous_action`).

- `config.py`: its own settings, the `[agent.sacd]` table;
- `algorithm.py`: the networks, losses and update, top to bottom;
- `learner.py`: one seed's learning for the compiled trainer (`agents.agent.Learner`);
- `values.py`: the agent behind the seam (`agents.agent.Agent`): its decomposed values of
  candidate commands and its deterministic policy.
"""

from xrlflight.agents.sacd.config import METHODS, SACDConfig
from xrlflight.agents.sacd.values import CANDIDATE_NAMES, KIND, TYPE

__all__ = ["CANDIDATE_NAMES", "KIND", "METHODS", "TYPE", "SACDConfig"]
