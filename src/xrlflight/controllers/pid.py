"""A classical baseline: a PID pitch controller with a load-factor limiter and an altitude guard,
acting through the agent's own discrete elevator increments and reading the agent's own sensors.

The law (docs/pid-baseline.md), all in deg, deg/s, g and m, every step of dt_s:

    e      = max(theta_error, gamma_min - gamma)       pitch error, or the altitude guard's
    gamma_min = -kh * (h - h_guard)                    flight-path floor (gamma = theta - alpha)
    p      = clip(kp * e, -kq * q_max, kq * q_max)     proportional demand, capped
    excess = max(0, n - n_high) - max(0, n_low - n)    load factor beyond the limiter band
    u      = p + ki * I - kq * q - kn * excess         nose-up demand, deg of elevator
    delta_e_cmd = delta_e_0 - u                        positive elevator pitches nose DOWN

delta_e_0 is the elevator when the controller engages (trim: no bump), q is the measured pitch
rate (the derivative acts on the measurement: no kick when the reference steps) and I the
integral of e. The load-factor limiter has two halves: the cap on p makes a large error command
at most the pitch rate q_max (read as a cascade, p - kq q = kq (q_cmd - q) with q_cmd =
clip(kp / kq * e, +-q_max)), and in a steady pull-up n - 1 is about V q / g; the dead-zone term
kn * excess catches the transients beyond the band [n_low, n_high]. The altitude guard lets the
flight path descend at most kh deg per m above h_guard, so a descent levels off there.

The actuator takes one increment per step (`env.spec.action_values`), so the command becomes
the increment that moves the elevator nearest to it, none within the dead band. Anti-windup by
conditional integration: I stops growing while the actuator cannot follow the command (more
than one increment away), the cap on p or the limiter acts, in the direction of that
saturation, and |I| stays within `integral_limit_deg_s`.

Everything the controller reads comes from the observation through `env.sensed`, as the agent
sees it (sensor noise in the observation reaches it too). `PID(gains)` is the controller as
`xrlflight.controllers.Controller`: `xrlflight.flights.flight.fly_controller` flies it on the
same rollout as an agent.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.agents import rollout
from xrlflight.common import config_io
from xrlflight.common.files import write_text_atomic
from xrlflight.envs.core import FunctionalEnv

# What the law reads from `env.sensed` (readout units).
SENSED_KEYS = ("theta_error_deg", "q_deg_s", "theta_deg", "alpha_deg", "h_m", "n_g",
               "delta_e_deg")
GAINS_HEADER = "# xrlflight PID pitch controller (docs/pid-baseline.md)"


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PIDGains:
    """The controller's gains and thresholds (every field is a pytree leaf, so a batch of gains
    is one PIDGains of arrays and `jax.vmap` flies them all)."""

    kp_deg_per_deg: float  # elevator per deg of pitch error
    ki_deg_per_deg_s: float  # elevator per deg*s of integrated pitch error
    kq_deg_per_deg_s: float  # elevator per deg/s of pitch rate (damping)
    q_max_deg_s: float  # limiter: the pitch rate the capped proportional demand asks at most
    kn_deg_per_g: float  # limiter: elevator per g beyond [n_low_g, n_high_g]
    n_low_g: float  # limiter band: it acts below n_low_g and above n_high_g
    n_high_g: float
    kh_deg_per_m: float  # guard: flight-path floor, deg per m above h_guard_m (0 at it)
    h_guard_m: float
    integral_limit_deg_s: float  # anti-windup clamp of |I|
    deadband_deg: float  # the quantiser moves the elevator only beyond this gap to the command

    def replace(self, **changes) -> PIDGains:
        return PIDGains(**{**self.to_dict(), **changes})

    def to_dict(self) -> dict:
        return config_io.to_dict(self)


def check_gains(gains: PIDGains, source: str = "PID gains") -> PIDGains:
    """The gains if usable; ConfigError (a ValueError) naming `source` and the field otherwise."""
    for name, value in gains.to_dict().items():
        if not math.isfinite(value):
            raise config_io.ConfigError(f"{source}: {name} must be a finite number, got {value!r}")
    for name in ("kp_deg_per_deg", "ki_deg_per_deg_s", "kq_deg_per_deg_s", "q_max_deg_s",
                 "kn_deg_per_g", "kh_deg_per_m", "integral_limit_deg_s", "deadband_deg"):
        if getattr(gains, name) < 0:
            raise config_io.ConfigError(
                f"{source}: {name} must be >= 0, got {getattr(gains, name):g}"
            )
    if not gains.n_low_g < gains.n_high_g:
        raise config_io.ConfigError(
            f"{source}: n_low_g ({gains.n_low_g:g}) must be below n_high_g ({gains.n_high_g:g})"
        )
    return gains


def load_gains(path: str | Path) -> PIDGains:
    """A gains file (.toml): every PIDGains field, no other key; errors name the file and key."""
    if not Path(path).is_file() and not Path(path).is_dir():
        raise config_io.ConfigError(f"gains file not found: {path} (give a gains file .toml, "
                                    "written by xrlflight tune-pid)")
    data = config_io.read_file(path)
    missing = [f for f in PIDGains.__dataclass_fields__ if f not in data]
    if missing:
        raise config_io.ConfigError(f"{path}: missing gain {missing[0]!r}")
    try:
        gains = config_io.from_dict(PIDGains, data)
    except config_io.ConfigError as err:
        raise config_io.ConfigError(f"{path}: {err}") from None
    return check_gains(gains, str(path))


def gains_toml(gains: PIDGains, header: list[str] = ()) -> str:
    """The gains file's text: GAINS_HEADER and `header` as comments, then the gains."""
    wrapped = [textwrap.wrap(line, 96, subsequent_indent="  ") or [""] for line in header]
    comments = [GAINS_HEADER, *(f"# {part}".rstrip() for line in wrapped for part in line)]
    return "\n".join(comments) + "\n\n" + config_io.to_toml(check_gains(gains).to_dict())


def save_gains(path: str | Path, gains: PIDGains, header: list[str] = ()) -> Path:
    return write_text_atomic(path, gains_toml(gains, header))


def shipped_gains_path() -> Path:
    return Path(__file__).resolve().parents[1] / "data" / "controllers" / "pid.toml"


def shipped_gains() -> PIDGains:
    """The gains `xrlflight tune-pid` produced for the project (data/controllers/pid.toml)."""
    path = shipped_gains_path()
    if not path.is_file():
        raise config_io.ConfigError(
            f"the shipped PID gains ({path.name}) are not installed; write a gains file with "
            "`xrlflight tune-pid --out FILE` and give it with --gains FILE"
        )
    return load_gains(path)


# ---- the law ------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PIDMemory:
    """The controller's state: I (deg*s) and the elevator at engagement (deg), each [N]."""

    integral_deg_s: jax.Array
    delta_e0_deg: jax.Array


def engage(sensed: dict) -> PIDMemory:
    """The memory on engagement: no integral, the current elevator as the bias (no bump)."""
    de = jnp.asarray(sensed["delta_e_deg"])
    return PIDMemory(integral_deg_s=jnp.zeros_like(de), delta_e0_deg=de)


def law(gains: PIDGains, sensed: dict, memory: PIDMemory) -> dict:
    """The law of the module doc: {"error_deg", "excess_g", "capped" (the cap on p acts),
    "command_deg"} (arrays like the sensed values)."""
    gamma = sensed["theta_deg"] - sensed["alpha_deg"]
    gamma_min = -gains.kh_deg_per_m * (sensed["h_m"] - gains.h_guard_m)
    error = jnp.maximum(sensed["theta_error_deg"], gamma_min - gamma)
    n = sensed["n_g"]
    excess = jnp.maximum(0.0, n - gains.n_high_g) - jnp.maximum(0.0, gains.n_low_g - n)
    cap = gains.kq_deg_per_deg_s * gains.q_max_deg_s
    proportional = gains.kp_deg_per_deg * error
    nose_up = (
        jnp.clip(proportional, -cap, cap)
        + gains.ki_deg_per_deg_s * memory.integral_deg_s
        - gains.kq_deg_per_deg_s * sensed["q_deg_s"]
        - gains.kn_deg_per_g * excess
    )
    return {"error_deg": error, "excess_g": excess, "capped": jnp.abs(proportional) > cap,
            "command_deg": memory.delta_e0_deg - nose_up}


def quantise(command_deg, delta_e_deg, increments_deg, deadband_deg) -> jax.Array:
    """The action index whose increment takes the elevator nearest to the command; the zero
    increment while the gap is within the dead band. increments_deg: every action's, one 0."""
    inc = jnp.asarray(increments_deg)
    gap = jnp.asarray(command_deg - delta_e_deg)
    nearest = jnp.argmin(jnp.abs(gap[..., None] - inc), axis=-1)
    zero = jnp.argmin(jnp.abs(inc))
    return jnp.where(jnp.abs(gap) <= deadband_deg, zero, nearest).astype(jnp.int32)


def integrate(gains: PIDGains, memory: PIDMemory, parts: dict, delta_e_deg, max_step_deg,
              dt_s: float) -> PIDMemory:
    """I after one step (conditional integration, see the module doc). A positive error asks
    for nose up, a lower command: it is held while the actuator lags the command downwards by
    more than one increment, the cap on p holds the demand or the limiter pushes the nose
    down; a negative error likewise. An error that unwinds I is always integrated."""
    error = parts["error_deg"]
    gap = parts["command_deg"] - delta_e_deg
    capped = parts["capped"]
    held_up = (error > 0) & ((gap < -max_step_deg) | (parts["excess_g"] > 0) | capped)
    held_down = (error < 0) & ((gap > max_step_deg) | (parts["excess_g"] < 0) | capped)
    grown = memory.integral_deg_s + error * dt_s
    limit = gains.integral_limit_deg_s
    integral = jnp.where(held_up | held_down, memory.integral_deg_s, jnp.clip(grown, -limit, limit))
    return PIDMemory(integral_deg_s=integral, delta_e0_deg=memory.delta_e0_deg)


def pid_policy(gains: PIDGains, env: FunctionalEnv) -> rollout.Policy:
    """The controller as a rollout Policy on `env` (build it inside the compiled function;
    `check_env` first)."""
    increments = jnp.asarray(env.spec.action_values)
    max_step = float(np.max(np.abs(env.spec.action_values)))

    def act(memory: PIDMemory, obs, k):
        del k
        sensed = env.sensed(obs, env.params)
        parts = law(gains, sensed, memory)
        de = sensed["delta_e_deg"]
        action = quantise(parts["command_deg"], de, increments, gains.deadband_deg)
        return action, integrate(gains, memory, parts, de, max_step, env.spec.dt_s)

    return rollout.Policy(act=act, observe=lambda memory, obs: memory)


def check_env(env: FunctionalEnv) -> None:
    """ValueError unless the PID can fly `env`: sensed readings with SENSED_KEYS, a time step,
    actions that are elevator increments including 0."""
    spec = env.spec
    if env.sensed is None:
        raise ValueError(f"the {spec.name} environment offers no sensed readings for a PID")
    if spec.dt_s is None or 0.0 not in spec.action_values:
        raise ValueError(
            f"the PID needs a timed environment whose actions are increments including 0; "
            f"{spec.name} has actions {spec.action_values}"
        )
    _, obs = jax.eval_shape(env.reset, jax.random.PRNGKey(0), env.params)
    sensed = jax.eval_shape(env.sensed, obs, env.params)
    missing = [k for k in SENSED_KEYS if k not in sensed]
    if missing:
        raise ValueError(
            f"the PID reads {', '.join(SENSED_KEYS)}; the {spec.name} environment's sensed "
            f"readings lack {', '.join(missing)}"
        )


def start(env: FunctionalEnv, key) -> tuple:
    """(states, obs, memory) with a rollout axis of one: the environment's reset, engaged."""
    state, obs = env.reset(key, env.params)
    add_axis = lambda x: jnp.asarray(x)[None]  # noqa: E731
    states, obs = jax.tree_util.tree_map(add_axis, state), obs[None]
    return states, obs, engage(env.sensed(obs, env.params))


def fly_one(gains: PIDGains, key, env: FunctionalEnv) -> rollout.Trajectory:
    """One episode of the PID on `env` (traceable: vmap it over gains or environment params)."""
    states, obs, memory = start(env, key)
    traj = rollout.rollout_policy(env, pid_policy(gains, env), memory, states, obs,
                                  env.max_steps)
    return jax.tree_util.tree_map(lambda x: x[0], traj)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PID:
    """The PID baseline as a Controller (`xrlflight.controllers`): its gains are the data,
    so a batch of gains flies as one program."""

    gains: PIDGains

    name = "PID"

    def check(self, env: FunctionalEnv) -> PID:
        """The controller with its gains as float arrays, once `env` and the gains are checked
        (ValueError otherwise)."""
        check_env(env)
        gains = check_gains(self.gains)
        return PID(jax.tree_util.tree_map(lambda v: jnp.asarray(v, jnp.result_type(float)),
                                          gains))

    def policy(self, env: FunctionalEnv) -> rollout.Policy:
        return pid_policy(self.gains, env)

    def engage(self, env: FunctionalEnv, obs) -> PIDMemory:
        """The memory on engagement from the observations obs [N, obs_dim]."""
        return engage(env.sensed(obs, env.params))


def can_fly(env: FunctionalEnv) -> bool:
    """Whether the PID can fly `env` (see check_env)."""
    try:
        check_env(env)
    except ValueError:
        return False
    return True
