"""Verification of the aircraft model (thesis chapter 6): modes, trim and step responses."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xrlflight.common.plotting import save_figure
from xrlflight.envs import citation_model as model

STEP_TIME_S = 10.0  # thesis Fig. 6.2: the elevator step comes at t = 10 s
STEP_SIZE_DEG = 0.5  # ours: the thesis does not state the size


@dataclass(frozen=True)
class Response:
    """An absolute time history (t_s [n], y_abs [n, 7] in y units, delta_e_deg [n])."""

    title: str
    t_s: np.ndarray
    y_abs: np.ndarray
    delta_e_deg: np.ndarray


def trim_response(duration_s: float = 60.0, dt_s: float = 0.01) -> Response:
    n = int(round(duration_s / dt_s))
    _, y = model.simulate(np.zeros(n), dt_s=dt_s)
    t = np.arange(n + 1) * dt_s
    return Response(
        "Trim input", t, y + model.TRIM.output_offsets(), np.full(n + 1, model.TRIM.delta_e_deg)
    )


def step_response(
    duration_s: float = 120.0,
    step_deg: float = STEP_SIZE_DEG,
    step_time_s: float = STEP_TIME_S,
    dt_s: float = 0.01,
) -> Response:
    n = int(round(duration_s / dt_s))
    t = np.arange(n + 1) * dt_s
    u = np.where(t[:-1] >= step_time_s - 1e-9, np.deg2rad(step_deg), 0.0)
    _, y = model.simulate(u, dt_s=dt_s)
    de = model.TRIM.delta_e_deg + np.rad2deg(np.concatenate([u, u[-1:]]))
    return Response(
        f"Elevator step of {step_deg:+g} deg at t = {step_time_s:g} s",
        t,
        y + model.TRIM.output_offsets(),
        de,
    )


_PANELS = (
    ("q_deg_s", "q [deg/s]", model.YQ, True),
    ("V", "V [m/s]", model.YV, False),
    ("alpha", "alpha [deg]", model.YALPHA, True),
    ("theta", "theta [deg]", model.YTHETA, True),
    ("h", "h [m]", model.YH, False),
    ("n", "n [g]", model.YN, False),
    ("gamma", "gamma [deg]", model.YGAMMA, True),
)


def plot_response(resp: Response, path: Path) -> Path:
    from xrlflight.common.plotting import pyplot

    plt = pyplot()

    fig, axes = plt.subplots(4, 2, figsize=(10, 9), sharex=True)
    for ax, (_, label, idx, is_angle) in zip(axes.flat, _PANELS, strict=False):
        v = resp.y_abs[:, idx]
        ax.plot(resp.t_s, np.rad2deg(v) if is_angle else v, color="#0072B2", lw=1.2)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        # A flat line would autoscale to noise; show a sensible band around it instead.
        lo, hi = ax.get_ylim()
        if hi - lo < 1e-6:
            mid = (hi + lo) / 2
            ax.set_ylim(mid - 1, mid + 1)
    ax = axes.flat[-1]
    ax.plot(resp.t_s, resp.delta_e_deg, color="#D55E00", lw=1.2)
    ax.set_ylabel("delta_e [deg]")
    ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"Citation 500 linear model: {resp.title}")
    fig.tight_layout()
    return save_figure(fig, path)


def model_summary() -> dict:
    """Eigenmodes and discretisation facts, as plain data."""
    phi, _ = model.discretise()
    return {
        "modes": [m.to_dict() for m in model.modes()],
        "trim": {k: getattr(model.TRIM, k) for k in model.TRIM.__dataclass_fields__},
        "integration": {"method": "RK4", "rate_hz": 100, "agent_rate_hz": 20, "substeps": 5},
        "discrete_spectral_radius": float(max(abs(np.linalg.eigvals(phi)))),
    }


def format_modes(summary: dict) -> str:
    lines = [
        f"{'mode':<20} {'eigenvalue [1/s]':>26} {'wn [rad/s]':>11} {'zeta':>8} {'period [s]':>11}"
    ]
    for m in summary["modes"]:
        e = complex(m["eigenvalue"]["real"], m["eigenvalue"]["imag"])
        ev = (
            f"{e.real:.6g} {'+-' if e.imag else '  '} {abs(e.imag):.6g}j"
            if e.imag
            else f"{e.real:.6g}"
        )
        period = f"{m['period_s']:.2f}" if m["period_s"] else "-"
        lines.append(
            f"{m['name']:<20} {ev:>26} {m['natural_frequency_rad_s']:>11.4f} "
            f"{m['damping_ratio']:>8.3f} {period:>11}"
        )
    return "\n".join(lines)
