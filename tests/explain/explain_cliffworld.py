"""Test helper: decomposed Q-values of CliffWorld (SPEC section 6) under the final policy.

``cliffworld_q_values(cell)`` rolls the thesis's final policy (Figure 3.9) out of ``cell``
after each first action, with discount 0.99, and returns the exact discounted return per
reward type, shape [4 actions (Up, Down, Left, Right),
6 types (cliff, coin, gold, monster, time, treasure)]. These are the values a perfectly
trained agent would estimate.
"""

from __future__ import annotations

import numpy as np

TYPES = ("cliff", "coin", "gold", "monster", "time", "treasure")
ACTIONS = ("Up", "Down", "Left", "Right")
T = {name: i for i, name in enumerate(TYPES)}
A = {name: i for i, name in enumerate(ACTIONS)}

_MOVES = {"Up": (-1, 0), "Down": (1, 0), "Left": (0, -1), "Right": (0, 1)}
_GREY = {
    (0, 4): {"coin": 4.0},
    (1, 4): {"monster": -20.0},
    (2, 1): {"cliff": -10.0},
    (2, 2): {"cliff": -10.0, "gold": 10.0},
    (2, 3): {"cliff": -10.0},
    (2, 4): {"treasure": 15.0},
}
_POLICY = {
    (0, 0): "Down", (0, 1): "Right", (0, 2): "Right", (0, 3): "Right",
    (1, 0): "Down", (1, 1): "Left", (1, 2): "Down", (1, 3): "Up",
    (2, 0): "Down",
    (3, 0): "Right", (3, 1): "Right", (3, 2): "Right", (3, 3): "Right", (3, 4): "Up",
}  # fmt: skip


def _step(cell, action):
    r, c = cell
    dr, dc = _MOVES[action]
    nxt = (r + dr, c + dc)
    if not (0 <= nxt[0] < 4 and 0 <= nxt[1] < 5):
        nxt = cell  # bump into the wall: stay, pay time
    reward = np.zeros(len(TYPES))
    if nxt in _GREY:
        for name, value in _GREY[nxt].items():
            reward[T[name]] = value
        return nxt, reward, True
    reward[T["time"]] = -2.0
    return nxt, reward, False


def _q_value(cell, action, gamma):
    cell, total, done = _step(cell, action)
    discount = 1.0
    while not done:
        discount *= gamma
        cell, reward, done = _step(cell, _POLICY[cell])
        total = total + discount * reward
    return total


def cliffworld_q_values(cell, gamma: float = 0.99) -> np.ndarray:
    """[4, 6] decomposed Q-values of ``cell`` under the final policy."""
    return np.stack([_q_value(cell, a, gamma) for a in ACTIONS])
