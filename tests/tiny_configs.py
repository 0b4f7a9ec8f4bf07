"""Small training settings shared by the tests that run real (seconds-long) trainings."""

from xrlflight.agents.drdqn import AgentConfig


def tiny_agent(**changes) -> AgentConfig:
    """A 16-unit network with a 3000-transition buffer that starts learning after 300 steps."""
    base = dict(hidden=(16,), buffer_size=3000, learning_starts=300, target_update_steps=400,
                learning_rate=1e-3)
    return AgentConfig(**(base | changes))
