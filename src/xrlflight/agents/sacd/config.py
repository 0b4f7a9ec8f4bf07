"""SAC-D's own settings: the `[agent.sacd]` table of the agent configuration.

The settings SAC-D shares with drDQN (hidden layers, learning rate, discount, replay, batch,
learning start, updates per step, bounded heads) are the agent table's own fields
(`agents.drdqn.AgentConfig`); these are the ones only an actor-critic has. Plain data: no
import of either algorithm, so the agent table can hold it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

METHODS = ("sacd",)


@dataclass(frozen=True)
class SACDConfig:
    """SAC-D's hyperparameters (defaults: Haarnoja et al. 2018's, as Stable-Baselines3's SAC).

    tau: the target critics' Polyak rate per environment step (target <- tau * online +
    (1 - tau) * target; `target_update_steps` = 1 syncs every step); actor_learning_rate,
    alpha_learning_rate: None takes the agent's `learning_rate`; initial_alpha: the entropy
    temperature at the start (learned: the automatic temperature); target_entropy: None is
    -action_dim; log_std_min, log_std_max: the bounds of the actor's log standard deviation;
    reward_scale: the critics learn the reward vector times this (1: as the task gives it), so
    that a task whose per-step rewards are hundredths stands well above the critics' fitting
    noise; the agent's values (`Agent.q`) are divided by it again, in the task's units;
    learn_alpha: false holds the temperature where it starts (initial_alpha, or the
    `--init-from` agent's), so that a continuation in new conditions keeps the policy's
    balance of reward and entropy.
    """

    tau: float = 0.005
    actor_learning_rate: float | None = None
    alpha_learning_rate: float | None = None
    initial_alpha: float = 1.0
    target_entropy: float | None = None
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    reward_scale: float = 1.0
    learn_alpha: bool = True

    def __post_init__(self):
        checks = [
            ("tau", 0 < self.tau <= 1),
            ("actor_learning_rate", self.actor_learning_rate is None
             or self.actor_learning_rate > 0),
            ("alpha_learning_rate", self.alpha_learning_rate is None
             or self.alpha_learning_rate > 0),
            ("initial_alpha", self.initial_alpha > 0 and math.isfinite(self.initial_alpha)),
            ("target_entropy", self.target_entropy is None
             or math.isfinite(self.target_entropy)),
            ("log_std_min", self.log_std_min < self.log_std_max),
            ("reward_scale", self.reward_scale > 0 and math.isfinite(self.reward_scale)),
            ("learn_alpha", isinstance(self.learn_alpha, bool)),
        ]
        for name, ok in checks:
            if not ok:
                raise ValueError(f"agent.sacd.{name} has an invalid value: "
                                 f"{getattr(self, name)!r}")
