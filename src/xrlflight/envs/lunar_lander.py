"""Lunar Lander with the eight reward types of Juozapaitis et al. (2019), over Gymnasium's own.

`DecomposedLunarLander` wraps Gymnasium's LunarLander-v3 (Box2D) and adds to each step's
`info["reward_components"]` the eight named parts of its reward:

    crash, live          the terminal -100 (crashed or flew off) and +100 (came to rest)
    main engine fuel     -0.3 per frame of the main engine (continuous: its throttle)
    side engine fuel     -0.03 per frame of a side engine
    angle, leg contact,  the changes of the shaping terms -100 |angle|, +10 per leg on the
    distance, velocity   ground, -100 |position from the pad|, -100 |velocity|

Gymnasium's terminal reward replaces that step's reward (shaping and fuel included), so on a
terminal step only crash or live is non-zero. The shaping terms are computed as Gymnasium
computes its state (float64, from the Box2D bodies), and the bridge checks on every step that
the parts sum to Gymnasium's reward. `ENTRY` ("lunar-lander") is the bridged environment
(`envs/bridge.py`) with the names, bounds, readout in metres and degrees, series and the
lander's track for the viewer.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import jax.numpy as jnp
import numpy as np

from xrlflight.envs import bridge
from xrlflight.envs.spec import RewardType, Series

NAME = "lunar-lander"
GYM_ID = "LunarLander-v3"
INF = float("inf")
# name, colour, per-step (low, high), words
TYPES = (
    ("crash", "#D55E00", (-100.0, 0.0), "-100 when the lander crashes or leaves the screen"),
    ("live", "#009E73", (0.0, 100.0), "+100 when the lander comes to rest"),
    ("main engine fuel", "#E69F00", (-0.3, 0.0), "-0.3 per frame of the main engine"),
    ("side engine fuel", "#F0E442", (-0.03, 0.0), "-0.03 per frame of a side engine"),
    ("angle", "#CC79A7", (-INF, INF), "the change of -100 |tilt| (rad)"),
    ("leg contact", "#56B4E9", (-20.0, 20.0), "the change of +10 per leg on the ground"),
    ("distance", "#0072B2", (-INF, INF), "the change of -100 |position from the pad|"),
    ("velocity", "#000000", (-INF, INF), "the change of -100 |velocity|"),
)
NAMES = tuple(t[0] for t in TYPES)
ACTION_NAMES = ("do nothing", "left engine", "main engine", "right engine")


def _shaping(u) -> dict[str, float]:
    """The shaping terms of the lander's state now, as Gymnasium's step computes them."""
    ll = _gym_module()
    half_w, half_h = ll.VIEWPORT_W / ll.SCALE / 2, ll.VIEWPORT_H / ll.SCALE / 2
    pos, vel = u.lander.position, u.lander.linearVelocity
    s0 = (pos.x - half_w) / half_w
    s1 = (pos.y - (u.helipad_y + ll.LEG_DOWN / ll.SCALE)) / half_h
    s2 = vel.x * half_w / ll.FPS
    s3 = vel.y * half_h / ll.FPS
    legs = [1.0 if leg.ground_contact else 0.0 for leg in u.legs]
    return {
        "distance": -100 * np.sqrt(s0 * s0 + s1 * s1),
        "velocity": -100 * np.sqrt(s2 * s2 + s3 * s3),
        "angle": -100 * abs(u.lander.angle),
        "leg contact": 10 * legs[0] + 10 * legs[1],
    }


@functools.cache
def _gym_module():
    """Gymnasium's lunar_lander module (it imports Box2D: only once a lander is made)."""
    from gymnasium.envs.box2d import lunar_lander

    return lunar_lander


def _make() -> gym.Env:
    # Gymnasium's own checks of the API stay off: the bridge checks every step's reward.
    return gym.make(GYM_ID, disable_env_checker=True)


def _engine_powers(u, action) -> tuple[float, float]:
    """(main, side) engine power of `action`, as Gymnasium's step sets them."""
    if u.continuous:
        a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
        main = (np.clip(a[0], 0.0, 1.0) + 1.0) * 0.5 if a[0] > 0.0 else 0.0
        side = np.clip(np.abs(a[1]), 0.5, 1.0) if np.abs(a[1]) > 0.5 else 0.0
        return float(main), float(side)
    return (1.0 if action == 2 else 0.0), (1.0 if action in (1, 3) else 0.0)


class DecomposedLunarLander(gym.Wrapper):
    """Gymnasium's Lunar Lander with `info["reward_components"]` (the module doc's eight)."""

    reward_bounds = {t[0]: t[2] for t in TYPES}

    def __init__(self, env: gym.Env | None = None):
        super().__init__(env if env is not None else _make())
        self._before: dict[str, float] | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._before = _shaping(self.env.unwrapped)
        return obs, info

    def step(self, action):
        u = self.env.unwrapped
        obs, reward, terminated, truncated, info = self.env.step(action)
        after = _shaping(u)
        parts = dict.fromkeys(NAMES, 0.0)
        if terminated:  # Gymnasium's +-100 replaces the step's reward
            parts["live" if reward > 0 else "crash"] = float(reward)
        else:
            main, side = _engine_powers(u, action)
            parts["main engine fuel"] = -main * 0.30
            parts["side engine fuel"] = -side * 0.03
            for k, v in after.items():
                parts[k] = float(v - self._before[k])
        self._before = after
        return obs, reward, terminated, truncated, {**info, bridge.COMPONENTS_KEY: parts}


# ---- the readout (pure, from the observation) ------------------------------------------------

_HALF_W_M, _HALF_H_M, _FPS = 10.0, 20.0 / 3.0, 50.0  # VIEWPORT / SCALE / 2, Gymnasium's FPS


def readout(obs) -> dict:
    """The lander's state in metres, m/s and degrees (positions from the pad's centre)."""
    return {
        "x_m": obs[0] * _HALF_W_M,
        "y_m": obs[1] * _HALF_H_M,
        "vx_m_s": obs[2] * _FPS / _HALF_W_M,
        "vy_m_s": obs[3] * _FPS / _HALF_H_M,
        "angle_deg": obs[4] * (180.0 / jnp.pi),
        "omega_deg_s": obs[5] * _FPS / 20.0 * (180.0 / jnp.pi),
        "left_leg": obs[6],
        "right_leg": obs[7],
    }


FACE = bridge.BridgeFace(
    make=DecomposedLunarLander,
    title="Lunar Lander (Gymnasium's LunarLander-v3, Box2D) with eight reward types",
    action_names=ACTION_NAMES,
    obs_names=("x", "y", "vx", "vy", "angle", "angular velocity", "left leg", "right leg"),
    reward_types=tuple(RewardType(n, c, lo, hi, d) for n, c, (lo, hi), d in TYPES),
    readout=readout,
    series=(
        Series("x_m", "x (from the pad)", "m", "distance"),
        Series("y_m", "height (above the pad)", "m", "distance"),
        Series("vx_m_s", "horizontal speed", "m/s", "velocity"),
        Series("vy_m_s", "vertical speed", "m/s", "velocity"),
        Series("angle_deg", "tilt", "deg", "angle"),
        Series("left_leg", "left leg on the ground", "", "leg contact"),
        Series("right_leg", "right leg on the ground", "", "leg contact"),
    ),
    state_keys=("x_m", "y_m", "vx_m_s", "vy_m_s", "angle_deg", "left_leg", "right_leg"),
    dt_s=1.0 / _FPS,
    track=("x_m", "y_m"),
    max_steps=1000,  # Gymnasium's time limit of LunarLander-v3
    obs_range=(-10.0, 10.0),  # the widest bounds of its observation space
)
ENTRY = bridge.entry_for(NAME, FACE)
