"""The pitch task's rewards (SPEC section 2, thesis Eq. 14-17): configuration, parameters in
core units, the reward vector, and the texts the spec shows for the load-factor and altitude
types. Pure functions of absolute n (g), h (m) and the theta error (rad); `citation` calls them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

REWARD_SHAPES = ("step", "gradual")


@dataclass(frozen=True)
class RewardConfig:
    """SPEC section 2 (thesis Eq. 14-17). n and h are absolute.

    shape "step" is the thesis's: n_penalty outside [n_min_g, n_max_g], h_penalty below
    h_limit_m, nothing otherwise. shape "gradual" (the thesis's recommendation for more
    intuitive explanations; ours in detail) ramps each penalty linearly from 0 at a margin
    inside the limit to the thesis penalty at the limit, and on beyond it at the same slope,
    up to `gradual_cap` times the penalty:

        r_n = n_penalty * clip(u_n, 0, cap),  u_n = max(n - (n_max - m_n), (n_min + m_n) - n) / m_n
        r_h = h_penalty * clip(u_h, 0, cap),  u_h = ((h_limit + m_h) - h) / m_h

    so a type is still never positive, is zero well inside its limit, and says how close the
    aircraft came. magnification 1 removes the thesis's x10 above h_break_m, which otherwise
    makes every type prefer flying low (SPEC section 2).
    """

    theta_clip_deg: float = 30.0  # w_clip: r_theta = clip(-|theta_error / w_clip|, -1, 0)
    n_min_g: float = 0.7
    n_max_g: float = 1.3
    n_penalty: float = -0.3
    h_limit_m: float = 1900.0
    h_penalty: float = -0.6
    h_break_m: float = 1915.0  # at or above this altitude the whole vector is magnified
    magnification: float = 10.0
    shape: str = "step"  # step | gradual
    n_margin_g: float = 0.1  # gradual: the ramp's width inside the band, g
    h_margin_m: float = 25.0  # gradual: the ramp's width above the floor, m
    gradual_cap: float = 5.0  # gradual: the largest penalty, in units of the limit's penalty
    # An elevator-activity type, -w per deg/s of elevator rate (envs/elevator_command.py);
    # 0: no such type (the thesis's three)
    activity_per_deg_s: float = 0.0


_REWARD_FIELDS = (
    "theta_clip_rad", "n_min_g", "n_max_g", "n_penalty", "h_limit_m", "h_penalty", "h_break_m",
    "magnification", "n_margin_g", "h_margin_m", "gradual_cap",
)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class RewardParams:
    """RewardConfig in core units (rad, g, m), read by name.

    The values travel as one array (`values`, in `_REWARD_FIELDS` order) because the compiled
    reward then rounds exactly as it always has; callers use the named properties.
    """

    values: jax.Array  # [len(_REWARD_FIELDS)]
    shape: str = field(default="step", metadata=dict(static=True))

    @classmethod
    def from_config(cls, r: RewardConfig, dtype=None) -> RewardParams:
        named = {
            "theta_clip_rad": np.deg2rad(r.theta_clip_deg),
            "n_min_g": r.n_min_g,
            "n_max_g": r.n_max_g,
            "n_penalty": r.n_penalty,
            "h_limit_m": r.h_limit_m,
            "h_penalty": r.h_penalty,
            "h_break_m": r.h_break_m,
            "magnification": r.magnification,
            "n_margin_g": r.n_margin_g,
            "h_margin_m": r.h_margin_m,
            "gradual_cap": r.gradual_cap,
        }
        values = np.array([named[f] for f in _REWARD_FIELDS])
        return cls(values=jnp.asarray(values, dtype=dtype or jnp.result_type(float)), shape=r.shape)

    @property
    def theta_clip_rad(self) -> jax.Array:
        return self.values[0]

    @property
    def n_min_g(self) -> jax.Array:
        return self.values[1]

    @property
    def n_max_g(self) -> jax.Array:
        return self.values[2]

    @property
    def n_penalty(self) -> jax.Array:
        return self.values[3]

    @property
    def h_limit_m(self) -> jax.Array:
        return self.values[4]

    @property
    def h_penalty(self) -> jax.Array:
        return self.values[5]

    @property
    def h_break_m(self) -> jax.Array:
        return self.values[6]

    @property
    def magnification(self) -> jax.Array:
        return self.values[7]

    @property
    def n_margin_g(self) -> jax.Array:
        return self.values[8]

    @property
    def h_margin_m(self) -> jax.Array:
        return self.values[9]

    @property
    def gradual_cap(self) -> jax.Array:
        return self.values[10]


def reward_vector(theta_error_rad, n_g, h_m, p: RewardParams) -> jax.Array:
    """[r_theta, r_n, r_h] of SPEC section 2, on absolute n (g) and h (m); x10 at h >= h_break.

    The "gradual" shape replaces the step penalties by ramps (see RewardConfig)."""
    r_theta = jnp.clip(-jnp.abs(theta_error_rad / p.theta_clip_rad), -1.0, 0.0)
    if p.shape == "gradual":
        u_n = jnp.maximum(n_g - (p.n_max_g - p.n_margin_g), (p.n_min_g + p.n_margin_g) - n_g)
        r_n = p.n_penalty * jnp.clip(u_n / p.n_margin_g, 0.0, p.gradual_cap)
        u_h = ((p.h_limit_m + p.h_margin_m) - h_m) / p.h_margin_m
        r_h = p.h_penalty * jnp.clip(u_h, 0.0, p.gradual_cap)
    else:
        r_n = jnp.where((n_g >= p.n_min_g) & (n_g <= p.n_max_g), 0.0, p.n_penalty)
        r_h = jnp.where(h_m >= p.h_limit_m, 0.0, p.h_penalty)
    r = jnp.stack(jnp.broadcast_arrays(r_theta, r_n, r_h), axis=-1)
    scale = jnp.where(h_m >= p.h_break_m, p.magnification, 1.0)
    return (r * scale[..., None]).astype(jnp.result_type(float))


def load_text(r: RewardConfig) -> str:
    band = f"[{r.n_min_g:g}, {r.n_max_g:g}] g"
    if r.shape == "gradual":
        return (f"passenger comfort: 0 inside {band} by {r.n_margin_g:g} g, ramping to "
                f"{r.n_penalty:g} at its edge and on (at most {r.gradual_cap:g}x)")
    return f"passenger comfort: {r.n_penalty:g} outside {band}"


def altitude_text(r: RewardConfig) -> str:
    if r.shape == "gradual":
        return (f"altitude safety: 0 above {r.h_limit_m + r.h_margin_m:g} m, ramping to "
                f"{r.h_penalty:g} at {r.h_limit_m:g} m and on (at most {r.gradual_cap:g}x)")
    return f"altitude safety: {r.h_penalty:g} below {r.h_limit_m:g} m"


def check_reward_config(r: RewardConfig) -> None:
    """ValueError naming the setting (reward.*) for a shape or ramp that cannot be used."""
    if r.shape not in REWARD_SHAPES:
        raise ValueError(f"reward.shape must be one of {', '.join(REWARD_SHAPES)}, got {r.shape!r}")
    if r.n_margin_g <= 0 or r.h_margin_m <= 0 or r.gradual_cap < 1:
        raise ValueError(
            "need reward.n_margin_g > 0, reward.h_margin_m > 0 and reward.gradual_cap >= 1"
        )
