"""The aircraft model against SPEC section 1 and an independent simulation (scipy expm)."""

import numpy as np
import pytest
import scipy.linalg as sl

from xrlflight.envs import citation_model as m

DT = 0.05
N = 600  # 30 s at 20 Hz


def zoh_reference(u: np.ndarray, x0: np.ndarray, dt: float = DT) -> np.ndarray:
    """Exact zero-order-hold simulation via the matrix exponential of [[A, B], [0, 0]]."""
    aug = np.zeros((7, 7))
    aug[:6, :6], aug[:6, 6:] = m.A * dt, m.B * dt
    e = sl.expm(aug)
    x = np.zeros((u.size + 1, 6))
    x[0] = x0
    for k in range(u.size):
        x[k + 1] = e[:6, :6] @ x[k] + e[:6, 6] * u[k]
    return x


def rel_err(a: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-component max abs difference relative to the component's largest magnitude."""
    scale = np.abs(ref).max(axis=0)
    scale[scale == 0] = 1.0
    return np.abs(a - ref).max(axis=0) / scale


def test_matrices_as_spec():
    assert m.A.shape == (6, 6) and m.B.shape == (6, 1)
    assert m.C.shape == (7, 6) and m.D.shape == (7, 1)
    assert m.A[0, 2] == -8.118122 and m.A[1, 3] == -9.800333 and m.A[4, 2] == -89.9985
    assert m.B[0, 0] == -12.662334 and m.B[2, 0] == -0.145891
    assert m.C[m.YN, m.IALPHA] == 12.938837 and m.D[m.YN, 0] == 1.338912
    assert np.array_equal(m.C[:5], np.eye(6)[:5])
    assert m.C[m.YGAMMA, m.IALPHA] == -1 and m.C[m.YGAMMA, m.ITHETA] == 1
    assert m.TRIM.delta_e_deg == -1.632 and m.TRIM.h_m == 2000 and m.TRIM.n_g == 0.995


def test_rk4_map_equals_rk4_stepping():
    rng = np.random.default_rng(0)
    h = 0.01
    mm, nn = m.rk4_linear_map(h)
    for _ in range(5):
        x = rng.normal(size=6)
        u = rng.normal(size=1) * 0.01
        np.testing.assert_allclose(mm @ x + nn @ u, m.rk4_step(x, u, h), rtol=1e-13, atol=1e-15)


def test_composed_substeps_equal_stepping_rk4_to_roundoff():
    phi, gam = m.discretise(DT, 5)
    rng = np.random.default_rng(1)
    x = rng.normal(size=6)
    u = np.array([0.01])
    stepped = x.copy()
    for _ in range(5):  # 100 Hz RK4 substeps with the input held
        stepped = m.rk4_step(stepped, u, DT / 5)
    np.testing.assert_allclose(phi @ x + gam @ u, stepped, rtol=1e-12, atol=1e-14)


def test_discretisation_close_to_exact_zoh():
    phi, gam = m.discretise()
    aug = np.zeros((7, 7))
    aug[:6, :6], aug[:6, 6:] = m.A * DT, m.B * DT
    e = sl.expm(aug)
    assert np.abs(phi - e[:6, :6]).max() < 1e-7
    assert np.abs(gam - e[:6, 6:]).max() < 1e-7


@pytest.mark.parametrize("case", ["elevator_step", "initial_disturbance"])
def test_30s_trajectories_match_independent_simulation(case):
    if case == "elevator_step":
        u = np.full(N, np.deg2rad(0.5))
        x0 = np.zeros(6)
    else:
        u = np.zeros(N)
        x0 = np.array([np.deg2rad(2.0), 3.0, np.deg2rad(1.0), np.deg2rad(-1.0), 10.0, 0.0])
    x_ours, _ = m.simulate(u, x0, dt_s=DT, substeps=5)
    x_ref = zoh_reference(u, x0)
    assert rel_err(x_ours, x_ref).max() < 1e-6


def test_trim_input_stays_at_trim_for_30s():
    x, y = m.simulate(np.zeros(N), dt_s=DT, substeps=5)
    assert np.abs(x).max() == 0.0
    assert np.abs(y).max() == 0.0


def test_positive_elevator_step_gives_negative_pitch_rate_at_once():
    x, _ = m.simulate(np.full(3, np.deg2rad(0.5)), dt_s=0.01)
    assert x[1, m.IQ] < 0  # after the very first 100 Hz step
    assert np.all(x[1:, m.IQ] < 0)


def test_eigenmodes_match_thesis():
    modes = {mo.name: mo for mo in m.modes()}
    sp, ph = modes["short period"], modes["phugoid"]
    assert sp.natural_frequency_rad_s == pytest.approx(3.278, abs=5e-4)
    assert sp.damping_ratio == pytest.approx(0.526, abs=5e-4)
    assert sp.period_s == pytest.approx(2.25, abs=5e-3)
    assert sp.eigenvalue.real == pytest.approx(-1.7253, abs=1e-4)
    assert sp.eigenvalue.imag == pytest.approx(2.7876, abs=1e-4)
    assert ph.period_s == pytest.approx(43.0, abs=0.05)
    assert ph.damping_ratio == pytest.approx(0.053, abs=5e-4)
    assert ph.eigenvalue.real == pytest.approx(-0.007707, abs=1e-6)
    reals = sorted(mo.eigenvalue.real for mo in m.modes() if mo.period_s is None)
    assert reals[0] == pytest.approx(-1.348e-4, rel=1e-3)
    assert reals[1] == pytest.approx(0.0, abs=1e-12)


def test_outputs_load_factor_and_gamma():
    x = np.array([0.01, 1.0, 0.02, 0.03, 5.0, 0.0])
    u = 0.005
    y = m.C @ x + m.D[:, 0] * u
    assert y[m.YN] == pytest.approx(
        0.282295 * 0.01 + 0.022776 + 12.938837 * 0.02 - 9.931858e-5 * 5 + 1.338912 * 0.005
    )
    assert y[m.YGAMMA] == pytest.approx(0.03 - 0.02)
