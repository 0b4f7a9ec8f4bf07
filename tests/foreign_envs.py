"""Small foreign Gymnasium environments for the bridge's tests (named as foreign_envs:Class)."""

import gymnasium as gym
import numpy as np


class Corridor(gym.Env):
    """Walk right along 6 cells: +1 "goal" at the end, -0.1 "time" per step; components in info."""

    reward_bounds = {"goal": (0.0, 1.0), "time": (-0.1, -0.1)}

    def __init__(self, bad_sum: bool = False, continuous: bool = False):
        self.observation_space = gym.spaces.Discrete(6)
        self.action_space = (gym.spaces.Box(-1.0, 1.0, (1,)) if continuous
                             else gym.spaces.Discrete(2))
        self.bad_sum = bad_sum
        self.pos = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = int(self.np_random.integers(0, 2))
        return self.pos, {}

    def step(self, action):
        right = float(np.asarray(action).reshape(-1)[0]) > 0.5
        self.pos = min(5, self.pos + 1) if right else max(0, self.pos - 1)
        done = self.pos == 5
        parts = {"goal": 1.0 if done else 0.0, "time": -0.1}
        reward = sum(parts.values()) + (0.5 if self.bad_sum else 0.0)
        return self.pos, reward, done, False, {"reward_components": parts}


class BadSum(Corridor):
    def __init__(self):
        super().__init__(bad_sum=True)


class ContinuousCorridor(Corridor):
    def __init__(self):
        super().__init__(continuous=True)


class Unreplayable(Corridor):
    """Starts where the count of all resets says: its seed does not decide the episode."""

    resets = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        Unreplayable.resets += 1
        self.pos = Unreplayable.resets % 2
        return self.pos, {}
