"""The linear model of a JSBSim aircraft at its trim, and the fast linear task built from it.

`linearise` takes JSBSim's own linearisation (`jsbsim.FGLinearization`, on a separate trimmed
instance) and keeps its longitudinal part in the Citation model's coordinates
(`citation_model`: x = [q rad/s, V m/s, alpha rad, theta rad, h m, x_e m], u = [delta_e rad],
deviations from trim). The elevator column is JSBSim's per normalised command over the flight
control system's slope at trim (rad per unit command). The load factor row is the kinematic
one, n = n_trim + (V_trim / g) (q - alpha_dot), and gamma = theta - alpha. The tests check the
linear responses against the nonlinear simulation.

`jsbsim-linear` is the pitch task (`pitch_task`) on this linear aircraft (`linear_aircraft`,
the Citation's kind of model with these matrices and this trim), so it trains on the compiled
path; an agent trained on it flies the nonlinear `jsbsim` task with the same settings
(`nonlinear_config`). `make_entry` makes the entry of another aircraft's linearisation.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from xrlflight.envs import citation_model as model
from xrlflight.envs import jsbsim_pitch as jp
from xrlflight.envs import jsbsim_sim as sim
from xrlflight.envs import linear_aircraft, pitch_task
from xrlflight.envs.citation_continuations import make_continuations
from xrlflight.envs.core import EnvEntry, FunctionalEnv
from xrlflight.envs.linear_aircraft import linear_envelope
from xrlflight.envs.pitch_task import PitchParams, PitchTaskConfig, on_aircraft, with_reference
from xrlflight.envs.pitch_task import make_spec as make_task_spec
from xrlflight.envs.spec import Bound, EnvSpec

NAME = "jsbsim-linear"
# FGLinearization's longitudinal states used here and its elevator input (found by name).
_JSB = ("Vt", "Alpha", "Theta", "Q", "Alt")
_DE_CMD = "DeCmd"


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
    names, inputs = tuple(lin.x_names), tuple(lin.u_names)
    if not set(_JSB) <= set(names) or _DE_CMD not in inputs:
        raise sim.JSBSimError(f"unexpected FGLinearization states {names} or inputs {inputs}")
    a_j, b_j = np.asarray(lin.system_matrix), np.asarray(lin.input_matrix)
    # citation order q, V, alpha, theta, h from JSBSim's Q, Vt, Alpha, Theta, Alt (ft -> m)
    idx = [names.index(n) for n in ("Q", "Vt", "Alpha", "Theta", "Alt")]
    b_de = b_j[:, inputs.index(_DE_CMD)]
    # A propeller's speed (the c172p's Rpm0) is left out: held at its trim value. JSBSim's
    # linearisation of it is near-singular (eigenvalue -0.001 /s), and residualising it
    # turns the phugoid unstable; without it the phugoid is the usual lightly damped one.
    a_kk = a_j[np.ix_(idx, idx)]
    b_k = b_de[idx]
    scale = np.array([1.0, sim.FT, 1.0, 1.0, sim.FT])
    a = np.zeros((6, 6))
    a[:5, :5] = scale[:, None] * a_kk / scale[None, :]
    a[model.IXE, model.IV] = 1.0  # range: x_e_dot = V deviation
    # elevator: rad per unit command at trim, from the flight control system's map
    pos, cmd = sim.probe_elevator(config)
    de0 = trim["delta_e_deg"]
    h = 0.05
    slope_deg = (np.interp(de0 + h, pos, pos) - np.interp(de0 - h, pos, pos)) / (
        np.interp(de0 + h, pos, cmd) - np.interp(de0 - h, pos, cmd))
    per_cmd = float(np.deg2rad(slope_deg))
    b = np.zeros((6, 1))
    b[:5, 0] = scale * b_k / per_cmd
    v_over_g = trim["V_m_s"] / sim.G0_M_S2
    c = np.zeros((7, 6))
    c[:5, :5] = np.eye(5)
    c[model.YN] = v_over_g * (np.eye(6)[model.IQ] - a[model.IALPHA])
    c[model.YGAMMA, model.IALPHA], c[model.YGAMMA, model.ITHETA] = -1.0, 1.0
    d = np.zeros((7, 1))
    d[model.YN, 0] = -v_over_g * b[model.IALPHA, 0]
    return LinearModel(a, b, c, d, trim, per_cmd)


@dataclass(frozen=True)
class JSBSimLinearConfig(PitchTaskConfig):
    """The pitch task (`pitch_task.PitchTaskConfig`) on the linearised JSBSim aircraft: the
    aircraft and its trim in `sim`, plus the RK4 substeps of the linear model."""

    sim: sim.SimConfig = field(default_factory=sim.SimConfig)
    substeps: int = 5


def nonlinear_config(config: JSBSimLinearConfig, cls: type | None = None):
    """The nonlinear task with the same aircraft, trim and task settings (cls: the nonlinear
    configuration class, default the T-37's `jsbsim_pitch.JSBSimPitchConfig`)."""
    return on_aircraft(config, cls or jp.JSBSimPitchConfig, sim=config.sim)


def envelope(lm: LinearModel, n_limits_g=(-1.0, 2.5)) -> tuple[Bound, ...]:
    """The Citation task's envelope rules (docs/model-and-environment.md) about this trim."""
    return linear_envelope(lm.trim, n_limits_g)


def make_params(config: JSBSimLinearConfig | None = None, reference=None) -> PitchParams:
    """The pitch task on this aircraft's linear model, trim, elevator and envelope."""
    config = config or JSBSimLinearConfig()
    lm = linearise(config.sim)
    return linear_aircraft.make_params(
        config, lm.a, lm.b, lm.c, lm.d[:, 0], lm.y_trim(),
        float(np.deg2rad(lm.trim["delta_e_deg"])), envelope(lm),
        substeps=config.substeps, reference=reference,
    )


def make_spec(config: JSBSimLinearConfig | None = None, name: str = NAME) -> EnvSpec:
    """The pitch task's spec on this aircraft. Its envelope is about the trim, so the spec
    trims the aircraft once (`linearise` is cached per condition): the spec and the built
    environment agree, as every environment's must."""
    config = config or JSBSimLinearConfig()
    c = config.sim
    return make_task_spec(
        config, name=name,
        title=(f"pitch tracking on the JSBSim {c.aircraft} linearised at {c.h_m:g} m, "
               f"{c.V_m_s:g} m/s"),
        envelope=envelope(linearise(c)),
        aircraft=f"JSBSim {c.aircraft} (linearised at {c.h_m:g} m, {c.V_m_s:g} m/s)",
    )


def make_entry(name: str, config_cls: type) -> EnvEntry:
    """The registry entry of the pitch task on a linearised JSBSim aircraft (its defaults in
    `config_cls`, a JSBSimLinearConfig)."""
    spec = functools.partial(make_spec, name=name)

    def make(config=None, reference=None) -> FunctionalEnv:
        config = with_reference(config or config_cls(), reference)
        return FunctionalEnv(spec=spec(config), reset=pitch_task.reset, step=pitch_task.step,
                             physical=pitch_task.physical, params=make_params(config),
                             config=config, sensed=pitch_task.decode_observation)

    return EnvEntry(name=name, config_cls=config_cls, make=make, spec=spec,
                    reference_field="reference", continuations=make_continuations)


def mode_table(config: sim.SimConfig = sim.SimConfig()) -> dict:  # noqa: B008 frozen
    """{"trim": ..., "modes": [...]}: the linearised aircraft's modes, for `xrlflight model`."""
    lm = linearise(config)
    return {"aircraft": config.aircraft, "trim": lm.trim,
            "modes": [m.to_dict() for m in lm.modes()],
            "elevator_rad_per_cmd": lm.elevator_rad_per_cmd}


ENTRY = make_entry(NAME, JSBSimLinearConfig)
make_env = ENTRY.make
