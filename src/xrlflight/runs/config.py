"""The training configuration: one typed dataclass, presets, and the environment it names."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from xrlflight.agents.drdqn import AgentConfig
from xrlflight.common.config_io import ConfigError
from xrlflight.envs.citation import CitationConfig
from xrlflight.envs.core import FunctionalEnv

ENVS = ("citation", "cliffworld")


@dataclass(frozen=True)
class TrainConfig:
    """A whole training run. Written beside its results as config.toml."""

    env: str = "citation"  # citation | cliffworld
    reference: str = "training"  # citation only: scenario-1 | scenario-2 | training | a file
    episodes: int = 7000
    seed: int = 0
    agent: AgentConfig = field(default_factory=AgentConfig)
    citation: CitationConfig = field(default_factory=CitationConfig)
    chunk_episodes: int = 10  # episodes per compiled call (progress/log granularity)
    checkpoint_every_episodes: int = 250  # rounded up to a multiple of chunk_episodes
    moving_average_episodes: int = 100  # window of the logged moving average

    def __post_init__(self):
        if self.env not in ENVS:
            raise ConfigError(f"env must be one of {', '.join(ENVS)}, got {self.env!r}")
        for name in (
            "episodes",
            "chunk_episodes",
            "checkpoint_every_episodes",
            "moving_average_episodes",
        ):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1, got {getattr(self, name)}")

    @property
    def checkpoint_every(self) -> int:
        c = self.chunk_episodes
        return max(c, -(-self.checkpoint_every_episodes // c) * c)

    def replace(self, **changes) -> TrainConfig:
        return dataclasses.replace(self, **changes)


def make_env(cfg: TrainConfig) -> FunctionalEnv:
    if cfg.env == "citation":
        from xrlflight.envs.citation import make_citation_env

        return make_citation_env(cfg.citation, cfg.reference)
    from xrlflight.envs.cliffworld import make_cliffworld

    return make_cliffworld()


def _cliffworld(method: str) -> TrainConfig:
    # Thesis section 3.2 / SPEC section 6.
    agent = AgentConfig(
        method=method,
        hidden=(),
        init_std=None,
        learning_rate=0.01,
        gamma=0.99,
        buffer_size=100_000,
        batch_size=64,
        target_update_steps=100,
        epsilon_start=0.9,
        epsilon_end=0.1,
        epsilon_decay_episodes=1250,
        learning_starts=64,
    )
    return TrainConfig(
        env="cliffworld",
        episodes=2000,
        agent=agent,
        chunk_episodes=25,
        checkpoint_every_episodes=250,
        moving_average_episodes=150,
    )


PRESETS = {
    # The thesis's drDQN (Table 2, SPEC section 4) on the two training tasks.
    "thesis": TrainConfig(),
    "thesis-dqn": TrainConfig(agent=AgentConfig(method="dqn")),
    "cliffworld-drdqn": _cliffworld("drdqn"),
    "cliffworld-drdsarsa": _cliffworld("drdsarsa"),
}


def preset(name: str) -> TrainConfig:
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
    return PRESETS[name]
