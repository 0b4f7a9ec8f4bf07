"""Robustness cases for the Citation pitch task as environment options: no retraining.

`Perturbations` (held by `CitationConfig.perturbations`; its defaults change nothing) changes
the aircraft the agent flies without changing what it was trained on:

- elevator effectiveness: scales the elevator's input column B and its direct term D in the
  load factor (0.5 halves every elevator effect);
- pitching-moment derivatives: scale M_alpha (A[q, alpha], stiffness) and M_q (A[q, q],
  damping) of the q row; the discretisation is recomputed from the changed A;
- sensor noise on q and theta: Gaussian, independent per step, added to what the observation
  reports (theta_error sees the same theta noise, with the opposite sign); rewards, dynamics
  and the readout use the true state;
- vertical gusts: a discrete 1-cosine gust or continuous Dryden turbulence (MIL-F-8785C),
  entering the linear model as an angle of attack alpha_g = w_g / V on the aerodynamic terms.

How the gust enters. The model's x = [q, V, alpha, theta, h, x_e] is inertial: alpha is the
angle between the body axis and the flight path over the ground (gamma = theta - alpha). In a
vertical gust w_g (positive up) the air meets the wing at alpha + alpha_g, so every force and
moment the air makes sees alpha + alpha_g, while the kinematics do not. The gust's input column
is therefore the alpha column of A in the rows the aerodynamics drive -- q (M_alpha), V and
alpha -- and zero in the kinematic rows theta_dot = q, h_dot = V (theta - alpha) and x_e_dot.
The V row's alpha entry (+4.17) is the drag slope plus the forward tilt of the lift vector
(L = W at trim), the same term seen from flight-path axes as gravity along gamma; in a gust the
lift tilts with the relative wind, so the whole entry applies. Quasi-steady: the M_alpha_dot
lag of the tail and the gust's pitch-rate gradient are left out. The load factor, lift over
weight, sees C[n, alpha] alpha_g; the readouts alpha_deg and gamma_deg stay inertial. The
gust is held over each agent step like the elevator (the 1-cosine sampled at the step's middle,
the Dryden filter's output at its start), and alpha_g uses the trim airspeed.

Random numbers (sensor noise, turbulence) come from a key kept in the state, not from `step`'s
key: the draw for step k is `fold_in(fold_in(state key, stream), k)`. A state thus carries its
own future disturbances, so a flight is reproducible from its reset key, and a verification
that continues from a recorded state (stepping with key None) meets the same noise and the same
air as the flight did. The reset key makes the state key (`fold_in(key, EPISODE)`); training
resets with fresh keys and so meets fresh realisations each episode.

A training family of intensities (`turbulence_sigma_drawn`): each episode flies Dryden
turbulence of its own sigma, drawn uniformly in [0, turbulence_sigma_m_s] from the state key.
The filter is linear in sigma, so it runs at the top intensity and its output is scaled by the
episode's share: no state is added, and a continued verification meets the same air. With
`turbulent_episode_share` below 1, only that share of the episodes (drawn from the state key
too) is turbulent; the others fly calm air.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from xrlflight.common.checks import check_number
from xrlflight.envs import citation_model as model

GUSTS = ("none", "1-cosine", "dryden")
FT_M = 0.3048
# MIL-F-8785C 3.7.2.3, medium/high altitude (above 2000 ft): L_u = L_v = L_w = 1750 ft in the
# Dryden form written with L_w (MIL-HDBK-1797 writes the same spectrum with 2 L_w = 1750 ft).
DRYDEN_SCALE_LENGTH_M = 1750.0 * FT_M
# CS-25.341(a) / FAR 25.341(a): gust gradients H from 30 to 350 ft; the gust length is 2 H.
# The longest is the default: at trim it lasts 2.37 s, about the short period's 2.25 s.
GUST_LENGTH_M = 2 * 350.0 * FT_M
# MIL-F-8785C figure 7: turbulence intensity sigma_u = sigma_v = sigma_w (ft/s) against
# altitude (ft) for the probabilities of exceedance of light (1e-2), moderate (1e-3) and
# severe (1e-5) turbulence (the curves JSBSim tabulates as severities 3, 4 and 6).
MILSPEC_ALTITUDES_FT = (500, 1750, 3750, 7500, 15000, 25000, 35000, 45000, 55000, 65000, 75000,
                        80000)
MILSPEC_SIGMA_FT_S = {
    "light": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    "moderate": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    "severe": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
}
# Sub-streams of the state's key (see the module doc).
EPISODE = 0x5EED
_SENSOR, _TURBULENCE, _TURBULENCE_START, _INTENSITY, _TURBULENT_EPISODE = 1, 2, 3, 4, 5


def milspec_sigma_w_m_s(severity: str, altitude_m: float) -> float:
    """MIL-F-8785C figure 7's vertical intensity (m/s) at an altitude above 2000 ft, linear in
    altitude between the tabulated points."""
    if severity not in MILSPEC_SIGMA_FT_S:
        raise ValueError(
            f"severity must be one of {', '.join(MILSPEC_SIGMA_FT_S)}, got {severity!r}"
        )
    h_ft = altitude_m / FT_M
    if not 2000.0 <= h_ft <= MILSPEC_ALTITUDES_FT[-1]:
        raise ValueError(f"figure 7 holds from 2000 to 80000 ft, got {h_ft:.0f} ft")
    return float(np.interp(h_ft, MILSPEC_ALTITUDES_FT, MILSPEC_SIGMA_FT_S[severity]) * FT_M)


# Each number's range: (low, high, low end open). A perturbation of this aircraft, not another
# one: the scales stay positive (a sign change is a statically unstable or undamped aircraft)
# and within 10x (beyond it the linear model flies numbers, not an aircraft: 1e308 overflows
# to NaN); noise, gusts and turbulence within the obs bounds and the severe-turbulence levels;
# times and lengths within an hour of flight. One check (common.checks.check_number).
PERTURBATION_RANGES = {
    "elevator_effectiveness": (0.0, 10.0, True),
    "pitch_stiffness_scale": (0.0, 10.0, True),
    "pitch_damping_scale": (0.0, 10.0, True),
    "q_noise_deg_s": (0.0, 10.0, False),
    "theta_noise_deg": (0.0, 10.0, False),
    "gust_amplitude_m_s": (-30.0, 30.0, False),
    "gust_start_s": (0.0, 3600.0, False),
    "gust_length_m": (0.0, 10_000.0, True),
    "turbulence_sigma_m_s": (0.0, 10.0, False),
    "turbulence_scale_length_m": (0.0, 10_000.0, True),
    "turbulent_episode_share": (0.0, 1.0, True),
}


@dataclass(frozen=True)
class Perturbations:
    """What differs from the aircraft the agent was trained on (defaults: nothing)."""

    elevator_effectiveness: float = 1.0  # scales B and the elevator's D in n; 0.5 halves it
    pitch_stiffness_scale: float = 1.0  # scales M_alpha = A[q, alpha] (-8.118 1/s^2)
    pitch_damping_scale: float = 1.0  # scales M_q = A[q, q] (-2.030 1/s)
    q_noise_deg_s: float = 0.0  # sensor noise standard deviation on the observed q
    theta_noise_deg: float = 0.0  # on the observed theta (and so theta_error)
    gust: str = "none"  # none | 1-cosine | dryden
    # 1-cosine: w = (U / 2) (1 - cos(2 pi x / L)) for 0 <= x <= L, x = V (t - start)
    gust_amplitude_m_s: float = 0.0  # U, the peak (positive up)
    gust_start_s: float = 0.0
    gust_length_m: float = GUST_LENGTH_M  # L, the whole gust (twice the gust gradient H)
    # dryden: vertical Dryden turbulence of intensity sigma and scale length L_w
    turbulence_sigma_m_s: float = 0.0
    turbulence_scale_length_m: float = DRYDEN_SCALE_LENGTH_M
    # each episode's sigma drawn uniformly in [0, turbulence_sigma_m_s] (a training family),
    # in this share of the episodes (the others calm)
    turbulence_sigma_drawn: bool = False
    turbulent_episode_share: float = 1.0

    def __post_init__(self):
        if self.gust not in GUSTS:
            raise ValueError(f"perturbations.gust must be one of {', '.join(GUSTS)}, got "
                             f"{self.gust!r}")
        if not isinstance(self.turbulence_sigma_drawn, bool):
            raise ValueError("perturbations.turbulence_sigma_drawn must be true or false, got "
                             f"{self.turbulence_sigma_drawn!r}")
        if self.turbulence_sigma_drawn and self.gust != "dryden":
            raise ValueError("perturbations.turbulence_sigma_drawn draws a Dryden intensity: "
                             f"it needs gust = \"dryden\", got {self.gust!r}")
        for name, (low, high, low_open) in PERTURBATION_RANGES.items():
            check_number(f"perturbations.{name}", getattr(self, name), low=low, high=high,
                         low_open=low_open)
        if self.turbulent_episode_share != 1.0 and not self.turbulence_sigma_drawn:
            raise ValueError("perturbations.turbulent_episode_share applies to drawn "
                             "intensities: it needs turbulence_sigma_drawn = true")

    @property
    def noisy(self) -> bool:
        return self.q_noise_deg_s > 0 or self.theta_noise_deg > 0


def perturbed_matrices(p: Perturbations) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, D) of the perturbed aircraft (copies; C is unchanged)."""
    a, b, d = model.A.copy(), model.B.copy(), model.D.copy()
    a[model.IQ, model.IALPHA] *= p.pitch_stiffness_scale
    a[model.IQ, model.IQ] *= p.pitch_damping_scale
    b *= p.elevator_effectiveness
    d *= p.elevator_effectiveness
    return a, b, d


def short_period(p: Perturbations) -> model.Mode:
    """The short-period mode of the perturbed aircraft (wn, zeta, period)."""
    return model.modes(perturbed_matrices(p)[0])[0]


def gust_input_column(a: np.ndarray) -> np.ndarray:
    """[6, 1]: x_dot per rad of alpha_g -- the alpha column of A in the aerodynamic rows."""
    col = np.zeros((a.shape[0], 1))
    for row in (model.IQ, model.IV, model.IALPHA):
        col[row, 0] = a[row, model.IALPHA]
    return col


def one_minus_cosine_m_s(t_s, amplitude_m_s, start_s, duration_s):
    """The discrete gust w = (U/2)(1 - cos(2 pi x / L)) at time t_s (zero outside the gust);
    x / L = (t_s - start_s) / duration_s, the share of the gust flown."""
    share = (t_s - start_s) / duration_s
    inside = (share >= 0.0) & (share <= 1.0)
    return jnp.where(inside, 0.5 * amplitude_m_s * (1.0 - jnp.cos(2.0 * jnp.pi * share)), 0.0)


def dryden_filter(sigma_m_s: float, scale_length_m: float, v_m_s: float, dt_s: float):
    """The vertical Dryden filter, exactly discretised at dt_s: (phi, drive, start, out).

    H_w(s) = sigma sqrt(L / (pi V)) (1 + sqrt(3) tau s) / (1 + tau s)^2, tau = L / V
    (MIL-F-8785C), as z_dot = F z + G eta, w = out z with F = [[0, 1], [-1/tau^2, -2/tau]],
    G = [0, 1], out = [1/tau^2, sqrt(3)/tau], driven by white noise of intensity sigma^2 tau
    (then var w = sigma^2). P solves F P + P F' + G G' sigma^2 tau = 0 (the stationary
    covariance); over one step z' = phi z + drive e, e ~ N(0, I), with phi = exp(F dt) and
    drive drive' = P - phi P phi' (exact for the sampled process). `start` draws z_0 from P,
    so the turbulence is stationary from the first step.
    """
    tau = scale_length_m / v_m_s
    f = np.array([[0.0, 1.0], [-1.0 / tau**2, -2.0 / tau]])
    g = np.array([[0.0], [1.0]])
    out = np.array([1.0 / tau**2, math.sqrt(3.0) / tau])
    # unit sigma, scaled after: the Cholesky factors scale linearly and sigma may be 0
    p_unit = scipy.linalg.solve_continuous_lyapunov(f, -(g @ g.T) * tau)
    phi = scipy.linalg.expm(f * dt_s)
    q_unit = p_unit - phi @ p_unit @ phi.T
    drive = np.linalg.cholesky((q_unit + q_unit.T) / 2.0) * sigma_m_s
    start = np.linalg.cholesky((p_unit + p_unit.T) / 2.0) * sigma_m_s
    return phi, drive, start, out


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DisturbanceParams:
    """Perturbations in core units (rad, s, m/s). Built by `make_disturbance_params`."""

    gust_column: jax.Array  # [6]: state change over one agent step per rad of alpha_g
    gust_output: jax.Array  # [7]: y change per rad of alpha_g (the load factor's lift term)
    noise_std: jax.Array  # [2]: q rad/s, theta rad
    cosine: jax.Array  # [3]: amplitude m/s, start s, duration s
    dryden_phi: jax.Array  # [2, 2]
    dryden_drive: jax.Array  # [2, 2]
    dryden_start: jax.Array  # [2, 2]
    dryden_out: jax.Array  # [2]
    v_trim_m_s: jax.Array
    gust: str = field(default="none", metadata=dict(static=True))
    noisy: bool = field(default=False, metadata=dict(static=True))
    sigma_drawn: bool = field(default=False, metadata=dict(static=True))
    turbulent_share: float = field(default=1.0, metadata=dict(static=True))

    @property
    def random(self) -> bool:
        """Draws random numbers (sensor noise or turbulence)."""
        return self.noisy or self.gust == "dryden"


def _zero_key() -> jax.Array:
    return jax.random.PRNGKey(0)


def _zero_filter() -> jax.Array:
    return jnp.zeros(2, jnp.result_type(float))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DisturbanceState:
    """The state's disturbance part: its key (see the module doc) and the Dryden filter's
    state (zero unless the gust is "dryden")."""

    key: jax.Array = field(default_factory=_zero_key)
    dryden: jax.Array = field(default_factory=_zero_filter)


def make_disturbance_params(
    p: Perturbations, a: np.ndarray, dt_s: float, substeps: int, as_array
) -> DisturbanceParams:
    """The core's disturbance parameters for the perturbed A (as_array: the core's dtype)."""
    v = model.TRIM.V_m_s
    _, gust_column = model.discretise(dt_s, substeps, a, gust_input_column(a))
    gust_output = np.zeros(len(model.OUTPUT_NAMES))
    gust_output[model.YN] = model.C[model.YN, model.IALPHA]
    phi, drive, start, out = dryden_filter(
        p.turbulence_sigma_m_s, p.turbulence_scale_length_m, v, dt_s
    )
    return DisturbanceParams(
        gust_column=as_array(gust_column[:, 0]),
        gust_output=as_array(gust_output),
        noise_std=as_array(np.deg2rad([p.q_noise_deg_s, p.theta_noise_deg])),
        cosine=as_array([p.gust_amplitude_m_s, p.gust_start_s, p.gust_length_m / v]),
        dryden_phi=as_array(phi),
        dryden_drive=as_array(drive),
        dryden_start=as_array(start),
        dryden_out=as_array(out),
        v_trim_m_s=as_array(v),
        gust=p.gust,
        noisy=p.noisy,
        sigma_drawn=p.turbulence_sigma_drawn,
        turbulent_share=float(p.turbulent_episode_share),
    )


def _draw(key: jax.Array, stream: int, step, like: jax.Array) -> jax.Array:
    """Two standard normals of a sub-stream at a step, in the dtype of `like`."""
    k = jax.random.fold_in(jax.random.fold_in(key, stream), step)
    return jax.random.normal(k, (2,), like.dtype)


def initial_state(key: jax.Array, p: DisturbanceParams) -> DisturbanceState:
    """The disturbance state at reset: the episode's key from the reset key, and the Dryden
    filter drawn from its stationary distribution."""
    episode = jax.random.fold_in(key, EPISODE)
    if p.gust != "dryden":
        return DisturbanceState(key=episode, dryden=jnp.zeros(2, p.dryden_out.dtype))
    start = p.dryden_start @ _draw(episode, _TURBULENCE_START, 0, p.dryden_out)
    return DisturbanceState(key=episode, dryden=start)


def intensity_share(ds: DisturbanceState, p: DisturbanceParams) -> jax.Array:
    """The episode's Dryden sigma over turbulence_sigma_m_s: 1, or its uniform draw in [0, 1)
    from the state key where the sigma is drawn (the same at every step of the episode), and
    0 in the calm episodes where only a share of them is turbulent."""
    if not p.sigma_drawn:
        return jnp.ones((), p.dryden_out.dtype)
    share = jax.random.uniform(jax.random.fold_in(ds.key, _INTENSITY), (), p.dryden_out.dtype)
    if p.turbulent_share == 1.0:
        return share
    turbulent = jax.random.uniform(jax.random.fold_in(ds.key, _TURBULENT_EPISODE), ())
    return jnp.where(turbulent < p.turbulent_share, share, jnp.zeros_like(share))


def _dryden_m_s(ds: DisturbanceState, p: DisturbanceParams) -> jax.Array:
    return intensity_share(ds, p) * (p.dryden_out @ ds.dryden)


def gust_m_s(ds: DisturbanceState, step, dt_s: float, p: DisturbanceParams) -> jax.Array:
    """The vertical gust (m/s, positive up) at the instant of agent step `step`."""
    if p.gust == "1-cosine":
        return one_minus_cosine_m_s(step * dt_s, *p.cosine)
    if p.gust == "dryden":
        return _dryden_m_s(ds, p)
    return jnp.zeros((), p.v_trim_m_s.dtype)


def advance(x, ds: DisturbanceState, step, dt_s: float, p: DisturbanceParams):
    """The gust's effect on x over agent step `step` and the next disturbance state: (x, ds)
    unchanged when there is no gust."""
    if p.gust == "none":
        return x, ds
    if p.gust == "1-cosine":
        w = one_minus_cosine_m_s((step + 0.5) * dt_s, *p.cosine)
        return x + p.gust_column * (w / p.v_trim_m_s), ds
    w = _dryden_m_s(ds, p)
    z = p.dryden_phi @ ds.dryden + p.dryden_drive @ _draw(ds.key, _TURBULENCE, step, ds.dryden)
    return x + p.gust_column * (w / p.v_trim_m_s), DisturbanceState(key=ds.key, dryden=z)


def with_gust_outputs(y, ds: DisturbanceState, step, dt_s: float, p: DisturbanceParams):
    """Outputs y (absolute or deviations) with the gust's lift on the load factor."""
    if p.gust == "none":
        return y
    return y + p.gust_output * (gust_m_s(ds, step, dt_s, p) / p.v_trim_m_s)


def sensor_noise(ds: DisturbanceState, step, p: DisturbanceParams) -> jax.Array:
    """[q rad/s, theta rad]: the sensor errors of the observation at agent step `step`."""
    return _draw(ds.key, _SENSOR, step, p.noise_std) * p.noise_std
