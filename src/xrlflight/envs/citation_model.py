"""Cessna Citation 500 longitudinal linear model: matrices, trim point, discretisation, modes.

Everything here is deviation from trim, in SI units and radians (x = [q rad/s, V m/s,
alpha rad, theta rad, h m, x_e m], u = [delta_e rad], y = [q, V, alpha, theta, h, n g,
gamma rad]). This module is the single source of truth for the dynamics: the compiled training
path and the Gymnasium environment both call `discretise` and `outputs` from here.

Source: ../SPEC.md section 1 (thesis Table 4.1 and Eq. 11).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATE_NAMES = ("q", "V", "alpha", "theta", "h", "x_e")
STATE_UNITS = ("rad/s", "m/s", "rad", "rad", "m", "m")
OUTPUT_NAMES = ("q", "V", "alpha", "theta", "h", "n", "gamma")
OUTPUT_UNITS = ("rad/s", "m/s", "rad", "rad", "m", "g", "rad")
# Indices into x and y, named so that code reads as physics.
IQ, IV, IALPHA, ITHETA, IH, IXE = range(6)
YQ, YV, YALPHA, YTHETA, YH, YN, YGAMMA = range(7)

A = np.array(
    [
        [-2.029822, 0.001763, -8.118122, 0.0, -5.630001e-6, 0.0],
        [-0.250405, -0.018827, 4.171416, -9.800333, 6.543958e-5, 0.0],
        [0.969240, -0.002482, -1.417502, 8.982614e-16, 1.078785e-5, 0.0],
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 8.881784e-16, -89.998500, 89.998500, 0.0, 0.0],
        [0.0, 1.0, 0.0, -7.105427e-13, 0.0, 0.0],
    ],
    dtype=np.float64,
)
B = np.array([[-12.662334], [-0.452766], [-0.145891], [0.0], [0.0], [0.0]], dtype=np.float64)
C = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        [0.282295, 0.022776, 12.938837, 0.0, -9.931858e-5, 0.0],
        [0.0, 9.869867e-18, -1.0, 1.0, 0.0, 0.0],
    ],
    dtype=np.float64,
)
D = np.array([[0.0], [0.0], [0.0], [0.0], [0.0], [1.338912], [0.0]], dtype=np.float64)


@dataclass(frozen=True)
class Trim:
    """The trim point (thesis Table 4.1) in the units a person reads."""

    mass_kg: float = 4500.0
    h_m: float = 2000.0
    V_m_s: float = 90.0
    thrust_per_engine_N: float = 1551.738
    n_g: float = 0.995
    q_deg_s: float = 0.0
    alpha_deg: float = 3.222
    theta_deg: float = 3.222
    gamma_deg: float = 0.0
    delta_e_deg: float = -1.632

    def output_offsets(self) -> np.ndarray:
        """Trim values of y in y's units (rad, m/s, m, g): absolute y = offsets + y_dev."""
        return np.array(
            [
                np.deg2rad(self.q_deg_s),
                self.V_m_s,
                np.deg2rad(self.alpha_deg),
                np.deg2rad(self.theta_deg),
                self.h_m,
                self.n_g,
                np.deg2rad(self.gamma_deg),
            ]
        )


TRIM = Trim()


def rk4_step(x: np.ndarray, u: np.ndarray, h_s: float, a=A, b=B) -> np.ndarray:
    """One classical RK4 step of x_dot = a x + b u with u held over the step (reference form)."""
    f = lambda xx: a @ xx + b @ u  # noqa: E731
    k1 = f(x)
    k2 = f(x + 0.5 * h_s * k1)
    k3 = f(x + 0.5 * h_s * k2)
    k4 = f(x + h_s * k3)
    return x + h_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_linear_map(h_s: float, a=A, b=B) -> tuple[np.ndarray, np.ndarray]:
    """The exact linear map (M, N) of one RK4 step: rk4_step(x, u) == M x + N u.

    For a linear system RK4 is the 4th-order Taylor polynomial of exp(hA) and of its integral.
    """
    n = a.shape[0]
    ha = h_s * a
    eye = np.eye(n)
    m = eye + ha + ha @ ha / 2.0 + ha @ ha @ ha / 6.0 + ha @ ha @ ha @ ha / 24.0
    nmat = h_s * (eye + ha / 2.0 + ha @ ha / 6.0 + ha @ ha @ ha / 24.0) @ b
    return m, nmat


def discretise(dt_s: float = 0.05, substeps: int = 5, a=A, b=B) -> tuple[np.ndarray, np.ndarray]:
    """Compose `substeps` RK4 steps of length dt_s/substeps (input held) into x' = Phi x + Gamma u.

    Defaults: the agent acts at 20 Hz (dt_s = 0.05) over a 100 Hz RK4 integration.
    """
    if substeps < 1 or dt_s <= 0:
        raise ValueError(f"need dt_s > 0 and substeps >= 1, got dt_s={dt_s}, substeps={substeps}")
    m, nmat = rk4_linear_map(dt_s / substeps, a, b)
    phi = np.eye(a.shape[0])
    gamma = np.zeros_like(b)
    for _ in range(substeps):
        phi = m @ phi
        gamma = m @ gamma + nmat
    return phi, gamma


@dataclass(frozen=True)
class Mode:
    """One eigenmode of A: an eigenvalue (1/s) and what a person reads off it."""

    name: str
    eigenvalue: complex
    natural_frequency_rad_s: float
    damping_ratio: float
    period_s: float | None  # damped period 2 pi / |Im|; None for a real eigenvalue

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "eigenvalue": {"real": self.eigenvalue.real, "imag": self.eigenvalue.imag},
            "natural_frequency_rad_s": self.natural_frequency_rad_s,
            "damping_ratio": self.damping_ratio,
            "period_s": self.period_s,
        }


def modes(a=A) -> list[Mode]:
    """The eigenmodes of A: short period and phugoid (oscillatory pairs) and the real roots.

    The oscillatory pair with the larger natural frequency is the short period.
    """
    eig = np.linalg.eigvals(a)
    pairs = sorted((e for e in eig if e.imag > 1e-9), key=lambda e: -abs(e))
    reals = sorted((e for e in eig if abs(e.imag) <= 1e-9), key=lambda e: e.real)
    out = []
    for name, e in zip(("short period", "phugoid"), pairs, strict=False):
        wn = abs(e)
        out.append(
            Mode(name, complex(e), float(wn), float(-e.real / wn), float(2 * np.pi / e.imag))
        )
    for i, e in enumerate(reals):
        wn = abs(e.real)
        name = "integrator (range)" if wn < 1e-12 else f"real mode {i + 1}"
        damping = 1.0 if e.real < 0 else (-1.0 if e.real > 0 else 0.0)
        out.append(Mode(name, complex(e.real, 0.0), float(wn), damping, None))
    return out


def simulate(
    delta_e_rad: np.ndarray, x0: np.ndarray | None = None, dt_s: float = 0.01, substeps: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate the deviation model with the input held over each step of dt_s.

    delta_e_rad: [n] elevator deviation from trim applied over step k (rad).
    Returns (x [n+1, 6], y [n+1, 7]) deviations from trim; y[k] uses the input of step k
    (the last row repeats the last input).
    """
    phi, gam = discretise(dt_s, substeps)
    u = np.asarray(delta_e_rad, dtype=float).reshape(-1)
    x = np.zeros((u.size + 1, 6))
    x[0] = np.zeros(6) if x0 is None else np.asarray(x0, float)
    for k in range(u.size):
        x[k + 1] = phi @ x[k] + gam[:, 0] * u[k]
    u_y = np.concatenate([u, u[-1:]]) if u.size else np.zeros(1)
    y = x @ C.T + u_y[:, None] * D[:, 0]
    return x, y
