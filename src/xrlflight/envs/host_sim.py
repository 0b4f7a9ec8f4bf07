"""Live Gymnasium environments on the host, each named by its episode's seed and action prefix.

A foreign environment (Box2D's Lunar Lander, an MO-Gymnasium world, a user's class) cannot be
compiled and often cannot be copied (a Box2D world does not deep-copy). Its state is named
instead by what made it: the seed of its `reset` and the actions taken since. `HostSims`
keeps up to `capacity` live environments keyed by that name; a step continues the one that
holds exactly the prefix (it then holds the longer one), and a prefix no live environment
holds is re-simulated from `reset(seed=seed)` (the same route as the JSBSim aircraft,
`envs/jsbsim_sim.SimCache`). Results depend only on (seed, prefix, action) for an environment
that replays exactly; `replay_mismatch` checks that before anything relies on it.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

CAPACITY = 128  # live environments kept (a verification batch, the seeds of a group)
SPARE = 8  # evicted environments kept for re-simulation (making one can be slow)


@dataclass(frozen=True)
class Outcome:
    """One host step: the next observation (flat float32), the reward vector, the ends."""

    obs: np.ndarray
    reward: np.ndarray
    terminated: bool
    truncated: bool


class HostSims:
    """Live environments by (seed, action prefix) (module doc).

    make() -> a fresh Gymnasium environment; observe(obs) -> flat float32 vector;
    rewards(reward, info) -> the reward vector [C] (checked: `envs/bridge.reward_vector`).
    `replayed_steps` counts re-simulated steps, `fresh` the environments made.
    """

    def __init__(self, make: Callable, observe: Callable, rewards: Callable,
                 capacity: int = CAPACITY):
        self._make, self._observe, self._rewards = make, observe, rewards
        self.capacity = capacity
        self._live: OrderedDict[bytes, object] = OrderedDict()
        self._spare: list = []
        self.replayed_steps = 0
        self.fresh = 0

    def _env(self):
        if self._spare:
            return self._spare.pop()
        self.fresh += 1
        return self._make()

    @staticmethod
    def _name(seed: int, prefix: np.ndarray) -> bytes:
        return int(seed).to_bytes(8, "little", signed=True) + np.ascontiguousarray(prefix).tobytes()

    def _keep(self, name: bytes, env) -> None:
        self._live[name] = env
        while len(self._live) > self.capacity:
            self._release(self._live.popitem(last=False)[1])

    def _release(self, env) -> None:
        if len(self._spare) < SPARE:
            self._spare.append(env)
        else:
            env.close()

    def reset(self, seed: int) -> np.ndarray:
        """The first observation of the episode of `seed` (its environment kept live)."""
        env = self._env()
        obs, _ = env.reset(seed=int(seed))
        self._keep(self._name(seed, np.zeros((0,), np.int32)), env)
        return self._observe(obs)

    def _replayed(self, seed: int, prefix: np.ndarray):
        env = self._env()
        env.reset(seed=int(seed))
        for i, a in enumerate(prefix):
            _, _, terminated, truncated, _ = env.step(_action(a))
            if (terminated or truncated) and i < len(prefix) - 1:
                raise ValueError(
                    f"re-simulating seed {int(seed)}: the episode ended at step {i + 1} of "
                    f"a {len(prefix)}-step prefix (the environment does not replay exactly "
                    "from its seed and actions)"
                )
        self.replayed_steps += len(prefix)
        return env

    def advance(self, seed: int, prefix: np.ndarray, action) -> Outcome:
        """The step after `prefix` (actions since `reset(seed=seed)`) with `action`."""
        prefix = np.asarray(prefix)
        env = self._live.pop(self._name(seed, prefix), None)
        if env is None:
            env = self._replayed(seed, prefix)
        obs, reward, terminated, truncated, info = env.step(_action(action))
        out = Outcome(self._observe(obs), self._rewards(reward, info), bool(terminated),
                      bool(truncated))
        if out.terminated or out.truncated:  # an ended episode is never continued
            self._release(env)
        else:
            longer = np.concatenate([prefix, np.asarray(action, prefix.dtype)[None]])
            self._keep(self._name(seed, longer), env)
        return out

    def replay_mismatch(self, seed: int, actions: np.ndarray,
                        observations: np.ndarray) -> int | None:
        """The first step whose observation a fresh re-simulation of (seed, actions) does not
        reproduce bit for bit (observations [n + 1]: after the reset and each action), or
        None where the replay is exact."""
        env = self._env()
        try:
            obs, _ = env.reset(seed=int(seed))
            if not np.array_equal(self._observe(obs), observations[0]):
                return 0
            for k, a in enumerate(np.asarray(actions)):
                obs, *_ = env.step(_action(a))
                if not np.array_equal(self._observe(obs), observations[k + 1]):
                    return k + 1
            return None
        finally:
            self._release(env)


def _action(a):
    """A Gymnasium action from a stored one: an int index, or a float vector."""
    a = np.asarray(a)
    return int(a) if a.ndim == 0 and np.issubdtype(a.dtype, np.integer) else a.astype(np.float32)
