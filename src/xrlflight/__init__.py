"""xrlflight: explainable reinforcement learning in flight control through reward decomposition."""

from xrlflight.envs.registration import register_envs

__version__ = "0.2.0"

# The Gymnasium ids (xrlflight/CitationPitch-v0, xrlflight/CliffWorld-v0), with string entry
# points: this imports only Gymnasium, the environments load on the first gymnasium.make.
register_envs()
