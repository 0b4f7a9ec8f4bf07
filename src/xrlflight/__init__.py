"""xrlflight: explainable reinforcement learning in flight control through reward decomposition."""

__version__ = "0.1.0"

# Gymnasium ids (xrlflight/CitationPitch-v0, xrlflight/CliffWorld-v0) are registered on import
# of xrlflight.envs.gym, which Gymnasium's plugin entry point also triggers.
