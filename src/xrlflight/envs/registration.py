"""The xrlflight Gymnasium ids, registered with string entry points.

This module imports only Gymnasium, so that ``import xrlflight`` can register the ids cheaply:
the environments themselves (and JAX) load when ``gymnasium.make`` first builds one. Every id
is the one wrapper of `xrlflight.envs.gym` (`make`) over a registry environment, named here.
"""

from __future__ import annotations

import gymnasium as gym

CITATION_ID = "xrlflight/CitationPitch-v0"
CLIFFWORLD_ID = "xrlflight/CliffWorld-v0"
JSBSIM_ID = "xrlflight/JSBSimPitch-v0"

# Gymnasium id -> the environment's name in `xrlflight.envs.registry`.
GYM_IDS = {CITATION_ID: "citation", CLIFFWORLD_ID: "cliffworld", JSBSIM_ID: "jsbsim"}


def register_envs() -> None:
    """Register the xrlflight Gymnasium ids (idempotent)."""
    for gym_id, env_name in GYM_IDS.items():
        if gym_id not in gym.registry:
            # The passive checker expects scalar rewards; ours are vectors by default
            # (MO-Gymnasium); `reward="sum"` gives the scalar.
            gym.register(
                id=gym_id,
                entry_point="xrlflight.envs.gym:make",
                kwargs={"env_name": env_name},
                disable_env_checker=True,
            )
