"""The definition of a realised value, one step at a time in Python (what the batched
verification is checked against)."""

import jax.numpy as jnp
import numpy as np

from xrlflight.agents import networks


def hand_rolled(env, params, state, action, gamma, hold: int = 1):
    """Take `action` (held `hold` steps), then greedy to the end, with the time-limit
    bootstrap of the agent's own Q."""
    total = np.zeros(networks.q_values(params, jnp.zeros(env.obs_dim)).shape[-1])
    discount = 1.0
    for k in range(10_000):
        state, obs, reward, term, trunc = env.step(None, state, action, env.params)
        q = np.asarray(networks.q_values(params, obs))
        total += discount * np.asarray(reward)
        if bool(term):
            return total
        if bool(trunc):
            return total + discount * gamma * q[q.sum(-1).argmax()]
        action = action if k + 1 < hold else int(q.sum(-1).argmax())
        discount *= gamma
    raise AssertionError("episode did not end")
