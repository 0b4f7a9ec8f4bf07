"""The linear model of a JSBSim aircraft at its trim, and the fast linear task built from it.

`linearise` takes JSBSim's own linearisation (`jsbsim.FGLinearization`, on a separate trimmed
instance) and keeps its longitudinal part in the Citation model's coordinates
(`citation_model`: x = [q rad/s, V m/s, alpha rad, theta rad, h m, x_e m], u = [delta_e rad],
deviations from trim). The elevator column is JSBSim's per normalised command over the flight
control system's slope at trim (rad per unit command). The load factor row is the kinematic
one, n = n_trim + (V_trim / g) (q - alpha_dot), and gamma = theta - alpha. The tests check the
linear responses against the nonlinear simulation.

`jsbsim-linear` is the Citation task (`citation`: the same reset, step, rewards, observation)
on these matrices and this trim, so it trains on the compiled path; an agent trained on it
flies the nonlinear `jsbsim` task with the same settings (`nonlinear_config`).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from xrlflight.envs import citation
from xrlflight.envs import citation_model as model
from xrlflight.envs import jsbsim_pitch as jp
from xrlflight.envs import jsbsim_sim as sim
from xrlflight.envs.citation_continuations import make_continuations
from xrlflight.envs.core import EnvEntry, FunctionalEnv, carried_settings
from xrlflight.envs.references import THETA_REF_LIMIT_DEG
from xrlflight.envs.spec import Bound, EnvSpec

NAME = "jsbsim-linear"
# FGLinearization's state order (longitudinal ones used here) and its elevator input.
_JSB = {"Vt": 0, "Alpha": 1, "Theta": 2, "Q": 3, "Alt": 11}
_DE_CMD = 2


@dataclass(frozen=True)
class LinearModel:
    """x_dot = a x + b u, y = c x + d u in citation_model's coordinates, about `trim`."""

    a: np.ndarray  # [6, 6]
    b: np.ndarray  # [6, 1]
    c: np.ndarray  # [7, 6]
    d: np.ndarray  # [7, 1]
    trim: dict  # the trim readout (READOUT_KEYS, absolute)
    elevator_rad_per_cmd: float

    def y_trim(self) -> np.ndarray:
        t = self.trim
        return np.array([np.deg2rad(t["q_deg_s"]), t["V_m_s"], np.deg2rad(t["alpha_deg"]),
                         np.deg2rad(t["theta_deg"]), t["h_m"], t["n_g"],
                         np.deg2rad(t["gamma_deg"])])

    def modes(self) -> list[model.Mode]:
        return model.modes(self.a)


@functools.lru_cache(maxsize=8)
def linearise(config: sim.SimConfig = sim.SimConfig()) -> LinearModel:  # noqa: B008 frozen
    import jsbsim

    s = sim.Simulator(config)
    trim = dict(zip(sim.READOUT_KEYS, s.readout().tolist(), strict=True))
    lin = jsbsim.FGLinearization(s.fdm)
    names = tuple(lin.x_names)
    if tuple(names[i] for i in _JSB.values()) != tuple(_JSB):
        raise sim.JSBSimError(f"unexpected FGLinearization states {names}")
    a_j, b_j = np.asarray(lin.system_matrix), np.asarray(lin.input_matrix)
    # citation order q, V, alpha, theta, h from JSBSim's Q, Vt, Alpha, Theta, Alt (ft -> m)
    idx = [_JSB["Q"], _JSB["Vt"], _JSB["Alpha"], _JSB["Theta"], _JSB["Alt"]]
    scale = np.array([1.0, sim.FT, 1.0, 1.0, sim.FT])
    a = np.zeros((6, 6))
    a[:5, :5] = scale[:, None] * a_j[np.ix_(idx, idx)] / scale[None, :]
    a[model.IXE, model.IV] = 1.0  # range: x_e_dot = V deviation
    # elevator: rad per unit command at trim, from the flight control system's map
    pos, cmd = sim.probe_elevator(config)
    de0 = trim["delta_e_deg"]
    h = 0.05
    slope_deg = (np.interp(de0 + h, pos, pos) - np.interp(de0 - h, pos, pos)) / (
        np.interp(de0 + h, pos, cmd) - np.interp(de0 - h, pos, cmd))
    per_cmd = float(np.deg2rad(slope_deg))
    b = np.zeros((6, 1))
    b[:5, 0] = scale * b_j[idx, _DE_CMD] / per_cmd
    v_over_g = trim["V_m_s"] / sim.G0_M_S2
    c = np.zeros((7, 6))
    c[:5, :5] = np.eye(5)
    c[model.YN] = v_over_g * (np.eye(6)[model.IQ] - a[model.IALPHA])
    c[model.YGAMMA, model.IALPHA], c[model.YGAMMA, model.ITHETA] = -1.0, 1.0
    d = np.zeros((7, 1))
    d[model.YN, 0] = -v_over_g * b[model.IALPHA, 0]
    return LinearModel(a, b, c, d, trim, per_cmd)


@dataclass(frozen=True)
class JSBSimLinearConfig(jp.JSBSimTaskConfig):
    """The pitch task on the linearised JSBSim aircraft: `jsbsim_pitch.JSBSimTaskConfig`'s
    fields (the aircraft and trim in `sim`), plus the RK4 substeps of the Citation task."""

    substeps: int = 5


def nonlinear_config(config: JSBSimLinearConfig) -> jp.JSBSimPitchConfig:
    """The nonlinear task with the same aircraft, trim and task settings."""
    return carried_settings(config, jp.JSBSimPitchConfig)


def _citation_config(config: JSBSimLinearConfig) -> citation.CitationConfig:
    return carried_settings(config, citation.CitationConfig, exclude=("elevator_limits_deg",))


def envelope(lm: LinearModel) -> tuple[Bound, ...]:
    """The Citation task's envelope rules (docs/model-and-environment.md) about this trim."""
    t = lm.trim
    return (
        Bound("theta_deg", t["theta_deg"] - THETA_REF_LIMIT_DEG,
              t["theta_deg"] + THETA_REF_LIMIT_DEG, "deg",
              f"pitch angle within {THETA_REF_LIMIT_DEG:g} deg of trim (small angles)"),
        Bound("alpha_deg", t["alpha_deg"] - 5.0, t["alpha_deg"] + 5.0, "deg",
              "angle of attack within 5 deg of trim (linear lift, below the stall)"),
        Bound("V_m_s", 0.8 * t["V_m_s"], 1.2 * t["V_m_s"], "m/s",
              "airspeed within 20% of trim (dynamic pressure ~ V^2)"),
        Bound("h_m", t["h_m"] - 1000.0, t["h_m"] + 1000.0, "m",
              "altitude within 1000 m of trim (air density within about 10%)"),
        Bound("n_g", -1.0, 2.5, "g", "load factor within the limit loads -1 .. +2.5 g"),
    )


def make_params(config: JSBSimLinearConfig | None = None, reference=None):
    """citation.CitationParams with this aircraft's matrices, trim, elevator and envelope."""
    config = config or JSBSimLinearConfig()
    lm = linearise(config.sim)
    base = citation.make_params(_citation_config(config), reference)
    phi, gam = model.discretise(config.dt_s, config.substeps, lm.a, lm.b)
    y0 = lm.y_trim()
    de0 = np.deg2rad(lm.trim["delta_e_deg"])
    lo, hi = config.elevator_limits_deg
    if not np.rad2deg(de0) > lo or not np.rad2deg(de0) < hi:
        raise ValueError(f"elevator_limits_deg {config.elevator_limits_deg} must contain the "
                         f"trim elevator {np.rad2deg(de0):.3f} deg")
    low, high = config.obs_bounds.as_arrays()
    trim_obs = np.array([0.0, *y0[[model.YQ, model.YV, model.YALPHA, model.YTHETA, model.YH,
                                  model.YN]], de0])
    scale = 2.0 / (high - low)
    bounds = {b.key: b for b in envelope(lm)}
    f = lambda v: jnp.asarray(v, dtype=base.phi.dtype)  # noqa: E731
    return dataclasses.replace(
        base,
        phi=f(phi), gamma=f(gam[:, 0]), c=f(lm.c), d=f(lm.d[:, 0]), y_trim=f(y0),
        delta_e_trim_rad=f(de0), delta_e_min_rad=f(np.deg2rad(lo)),
        delta_e_max_rad=f(np.deg2rad(hi)), obs_scale=f(scale),
        obs_offset=f((trim_obs - low) * scale - 1.0),
        envelope_low=f([bounds[k].low for k in citation.ENVELOPE_KEYS]),
        envelope_high=f([bounds[k].high for k in citation.ENVELOPE_KEYS]),
    )


def make_spec(config: JSBSimLinearConfig | None = None) -> EnvSpec:
    """The Citation task's spec under this name. Its envelope is about the trim, so the spec
    trims the aircraft once (`linearise` is cached per condition): the spec and the built
    environment agree, as every environment's must."""
    config = config or JSBSimLinearConfig()
    c = config.sim
    return dataclasses.replace(
        citation.make_spec(_citation_config(config)),
        name=NAME,
        title=(f"pitch tracking on the JSBSim {c.aircraft} linearised at {c.h_m:g} m, "
               f"{c.V_m_s:g} m/s"),
        envelope=envelope(linearise(c)),
    )


def make_env(config: JSBSimLinearConfig | None = None, reference=None) -> FunctionalEnv:
    config = config or JSBSimLinearConfig()
    if reference is not None:
        config = dataclasses.replace(config, reference=reference)
    return FunctionalEnv(
        spec=make_spec(config),
        reset=citation.reset,
        step=citation.step,
        physical=citation.physical,
        params=make_params(config),
        config=config,
        sensed=citation.decode_observation,
    )


def mode_table(config: sim.SimConfig = sim.SimConfig()) -> dict:  # noqa: B008 frozen
    """{"trim": ..., "modes": [...]}: the linearised aircraft's modes, for `xrlflight model`."""
    lm = linearise(config)
    return {"aircraft": config.aircraft, "trim": lm.trim,
            "modes": [m.to_dict() for m in lm.modes()],
            "elevator_rad_per_cmd": lm.elevator_rad_per_cmd}


ENTRY = EnvEntry(
    name=NAME,
    config_cls=JSBSimLinearConfig,
    make=make_env,
    spec=make_spec,
    reference_field="reference",
    continuations=make_continuations,  # its parameters are the Citation task's
)
