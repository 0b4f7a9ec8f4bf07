import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import matplotlib

matplotlib.use("Agg")


import pytest


@pytest.fixture(scope="session")
def tiny_agent_path(tmp_path_factory):
    """A small drDQN aircraft agent trained by the project's own code (a few seconds)."""
    from xrlflight.agents.drdqn import AgentConfig
    from xrlflight.runs.config import TrainConfig
    from xrlflight.runs.training import train_run

    cfg = TrainConfig(
        episodes=4,
        seed=3,
        chunk_episodes=2,
        checkpoint_every_episodes=2,
        agent=AgentConfig(
            hidden=(32, 32),
            buffer_size=5000,
            learning_starts=200,
            target_update_steps=500,
            learning_rate=1e-3,
            epsilon_decay_episodes=4,
        ),
    )
    out = tmp_path_factory.mktemp("tiny_agent")
    train_run(cfg, out / "run", progress=False, log=lambda s: None)
    return out / "run" / "agent.npz"


@pytest.fixture(scope="session")
def manoeuvre_agent_path(tmp_path_factory):
    """A tiny agent with manoeuvre heads at 0.25 and 0.5 s, an ensemble of two (so some of its
    comparisons are uncertain), trained for two 30 s episodes (seconds): for shape tests."""
    from tiny_configs import tiny_agent

    from xrlflight.agents.drdqn.manoeuvres import ManoeuvreConfig
    from xrlflight.runs.config import TrainConfig
    from xrlflight.runs.training import train_run

    mc = ManoeuvreConfig(horizons_s=(0.25, 0.5), hold_probability=0.05, ensemble=2,
                         hidden=(16,))
    cfg = TrainConfig(episodes=2, seed=1, chunk_episodes=1, checkpoint_every_episodes=1,
                      agent=tiny_agent(manoeuvres=mc))
    out = tmp_path_factory.mktemp("manoeuvre_agent")
    train_run(cfg, out / "run", progress=False, log=lambda s: None)
    return out / "run" / "agent.npz"
