"""Any linear longitudinal model about a trim, as an aircraft of the pitch task.

x_dot = A x + B delta_e, y = C x + D delta_e in `citation_model`'s coordinates (x = [q rad/s,
V m/s, alpha rad, theta rad, h m, x_e m], y = [q, V, alpha, theta, h, n g, gamma rad]),
deviations from trim; integrated by `substeps` RK4 steps per agent step, composed into one
exact map x' = Phi x + Gamma delta_e (`citation_model.discretise`). The Citation 500
(`citation`) and the linearised JSBSim aircraft (`jsbsim_linear`) are this aircraft with their
own matrices and trim. The disturbances of `citation_disturbances` (gusts, sensor noise) act
here; their defaults change nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs import citation_disturbances as disturbances
from xrlflight.envs import citation_model as model
from xrlflight.envs import pitch_task as task


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class LinearParams:
    phi: jax.Array  # [6, 6] state transition over one agent step
    gamma: jax.Array  # [6] input column over one agent step
    c: jax.Array  # [7, 6]
    d: jax.Array  # [7]
    disturbance: disturbances.DisturbanceParams


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class LinearState:
    x: jax.Array  # [6] deviation from trim (q rad/s, V m/s, alpha rad, theta rad, h m, x_e m)
    # The disturbances' key and gust filter (citation_disturbances).
    disturbance: disturbances.DisturbanceState = field(
        default_factory=disturbances.DisturbanceState
    )


def initial(key: jax.Array, params: task.PitchParams) -> LinearState:
    a = params.aircraft
    return LinearState(x=jnp.zeros(6, a.phi.dtype),
                       disturbance=disturbances.initial_state(key, a.disturbance))


def advance(plant: LinearState, delta_e_rad, step, params: task.PitchParams) -> LinearState:
    a = params.aircraft
    x = a.phi @ plant.x + a.gamma * delta_e_rad
    x, dist = disturbances.advance(x, plant.disturbance, step, params.dt_s, a.disturbance)
    return LinearState(x=x, disturbance=dist)


def outputs(plant: LinearState, delta_e_rad, step, params: task.PitchParams) -> jax.Array:
    """Absolute y = y_trim + C x + D u, the load factor with the gust's lift."""
    a = params.aircraft
    y = params.y_trim + a.c @ plant.x + a.d * delta_e_rad
    return disturbances.with_gust_outputs(y, plant.disturbance, step, params.dt_s,
                                          a.disturbance)


def deviations(plant: LinearState, delta_e_rad, step, params: task.PitchParams) -> jax.Array:
    a = params.aircraft
    y_dev = a.c @ plant.x + a.d * delta_e_rad
    return disturbances.with_gust_outputs(y_dev, plant.disturbance, step, params.dt_s,
                                          a.disturbance)


def sensor_noise(plant: LinearState, step, params: task.PitchParams):
    d = params.aircraft.disturbance
    return disturbances.sensor_noise(plant.disturbance, step, d) if d.noisy else None


AIRCRAFT = task.Aircraft(initial=initial, advance=advance, outputs=outputs,
                         deviations=deviations, sensor_noise=sensor_noise)


def make_params(
    config: task.PitchTaskConfig, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
    y_trim: np.ndarray, delta_e_trim_rad: float, envelope: tuple, *, substeps: int,
    perturbations: disturbances.Perturbations | None = None, reference=None,
    terminate_outside_envelope: bool = False,
) -> task.PitchParams:
    """The pitch task's parameters on the linear model (a, b, c, d) about the trim `y_trim`
    (absolute outputs) with the elevator at `delta_e_trim_rad`. perturbations: the robustness
    cases (`citation_disturbances`, defined on the Citation's model; None: none)."""
    if substeps < 1:
        raise ValueError(f"need substeps >= 1, got {substeps}")
    perturbations = perturbations or disturbances.Perturbations()
    phi, gam = model.discretise(config.dt_s, substeps, a, b)
    f = lambda v: jnp.asarray(v, dtype=jnp.result_type(float))  # noqa: E731 float32 unless x64
    a_dist = disturbances.perturbed_matrices(perturbations)[0]
    aircraft = LinearParams(
        phi=f(phi), gamma=f(gam[:, 0]), c=f(c), d=f(np.asarray(d).reshape(-1)),
        disturbance=disturbances.make_disturbance_params(
            perturbations, a_dist, config.dt_s, substeps, f),
    )
    return task.make_params(config, AIRCRAFT, aircraft, y_trim, delta_e_trim_rad, envelope,
                            reference, terminate_outside_envelope=terminate_outside_envelope)


def linear_envelope(trim: dict, n_limits_g=(-1.0, 2.5)) -> tuple:
    """The envelope rules of docs/model-and-environment.md about a trim (readout keys,
    absolute): where a linear model about it is trusted."""
    from xrlflight.envs.references import THETA_REF_LIMIT_DEG
    from xrlflight.envs.spec import Bound

    t = trim
    lo, hi = n_limits_g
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
        Bound("n_g", lo, hi, "g", f"load factor within the limit loads {lo:g} .. +{hi:g} g"),
    )
