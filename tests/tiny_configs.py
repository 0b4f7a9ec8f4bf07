"""Small training settings shared by the tests that run real (seconds-long) trainings."""

from xrlflight.agents.drdqn import AgentConfig


def tiny_agent(**changes) -> AgentConfig:
    """A 16-unit network with a 3000-transition buffer that starts learning after 300 steps."""
    base = dict(hidden=(16,), buffer_size=3000, learning_starts=300, target_update_steps=400,
                learning_rate=1e-3)
    return AgentConfig(**(base | changes))


def tracking_agent(out, episode_s: float, preview_changes: int, preview_horizon_s: float,
                   family):
    """A tracking agent trained for one episode (tiny network, gradual rewards) on `family`'s
    profiles of `episode_s`, written to `out` and loaded back."""
    from xrlflight.envs.citation import CitationConfig, RewardConfig
    from xrlflight.runs.agent_file import load_agent
    from xrlflight.runs.config import TrainConfig
    from xrlflight.runs.training import train_run

    env_config = CitationConfig(
        episode_s=episode_s, reference="family", observation="tracking",
        preview_changes=preview_changes, preview_horizon_s=preview_horizon_s,
        reward=RewardConfig(shape="gradual", magnification=1.0), family=family,
    )
    cfg = TrainConfig(env_config=env_config, episodes=1, chunk_episodes=1,
                      checkpoint_every_episodes=1, agent=tiny_agent())
    train_run(cfg, out, progress=False, log=lambda s: None)
    return load_agent(out / "agent.npz")
