"""Flight-control figures of a recorded flight: pure functions of a `Flight`.

Everything is read from the environment's spec and the flight's readout: the tracked signal and
its reference are the spec's series pair (`Series.follows`), the control signal is the readout
series the actions move (`EnvSpec.control_key`), and the limits are `EnvSpec.limits`. As in
`xrlflight.flights.evaluate`, the averages run over the states reached after each decision
(steps 1..n); steps and the control signal use every state.

theta_nmae
    the normalised mean absolute error of the flight-control RL work on the Citation (Dally &
    van Kampen 2022; Teirlinck & van Kampen 2024): mean |theta_ref - theta| over steps 1..n,
    divided by the range (max - min) of theta_ref over those steps; a number without unit
    (deg over deg). A constant reference (range below 1e-9 deg: a hold) has no range to divide
    by and divides by ``NMAE_FALLBACK_DEG`` = 1 deg instead, so that it reads as the mean
    error in deg; ``theta_nmae_basis`` says which: "reference range" or "fallback 1 deg".
control_activity_deg_s
    sum over the flight of |delta_e[k+1] - delta_e[k]| divided by the flight's duration
    t_n - t_0 (control units per second: deg/s for an elevator in deg): the mean |elevator
    rate| over the flight.
control_second_difference_deg_s2
    mean over k = 1..n-1 of |delta_e[k+1] - 2 delta_e[k] + delta_e[k-1]| / dt_s**2 (deg/s^2):
    how abruptly the elevator's rate changes. 0 for a held or steadily moving elevator; an
    elevator reversing a 0.1 deg increment every 0.05 s step reads 80 deg/s^2. Smaller is
    smoother; 0 for fewer than three states.
control_smoothness
    the share of the control signal's power at frequencies at or above ``HF_CUTOFF_HZ`` = 1 Hz:
    the signal over every state is detrended (least-squares line removed), its one-sided power
    spectrum (``numpy.fft.rfft``, DC bin excluded) is split at the cutoff. 0 for a constant or
    straight-line signal (no power left); 1 if all of it is fast. Smaller is smoother.
steps
    one entry per step of theta_ref: a change between consecutive states k-1 and k with the
    reference held on either side (equal at k-2 and k-1, where there is a k-2; equal at k and
    k+1, where there is a k+1), so that the samples of a ramp or a sinusoid, changing at
    every state, are no steps; the initial level is not a step either. t_s (time of the
    first state on the new level), from_deg, to_deg; overshoot_deg: the largest excursion of
    theta beyond to_deg in the direction of the step, from the step until the next step (or
    the end), 0 if none; overshoot_share = overshoot_deg / |step|;
    settling_time_s: the time from the step to the first state from which
    |theta - theta_ref| stays within the band max(``SETTLE_SHARE`` = 5 % of |step|,
    ``SETTLE_MIN_DEG`` = 0.2 deg) until the next step; None if the last state before the next
    step (or the end) is outside the band.
time_outside_limits_s
    {limit label: seconds beyond it} over steps 1..n (each state counts dt_s). A label with two
    or more limits on one series is a band: outside means strictly below its lowest or strictly
    above its highest value. A label with one limit is a floor: beyond means strictly below it.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from xrlflight.flights.flight import Flight

NMAE_FALLBACK_DEG = 1.0
HF_CUTOFF_HZ = 1.0
SETTLE_SHARE = 0.05
SETTLE_MIN_DEG = 0.2
CONTROL_KEYS = (
    "theta_nmae",
    "theta_nmae_basis",
    "control_activity_deg_s",
    "control_smoothness",
    "control_second_difference_deg_s2",
    "steps",
    "time_outside_limits_s",
)


def tracking_keys(flight: Flight) -> tuple[str, str] | None:
    """(tracked key, reference key) from the spec's series that follows another; None if none."""
    for s in flight.env.spec.series:
        if s.follows is not None:
            return s.follows, s.key
    return None


def control_key(flight: Flight) -> str | None:
    """The readout series the actions drive (`EnvSpec.control_key`), or None where the
    environment names none or the flight does not record it."""
    key = flight.env.spec.control_key
    return key if key is not None and key in flight.physical else None


def nmae(theta: np.ndarray, theta_ref: np.ndarray) -> tuple[float, str]:
    """(normalised mean absolute error, basis): see the module doc."""
    span = float(np.max(theta_ref) - np.min(theta_ref))
    mae = float(np.mean(np.abs(theta_ref - theta)))
    if span < 1e-9:
        return mae / NMAE_FALLBACK_DEG, f"fallback {NMAE_FALLBACK_DEG:g} deg"
    return mae / span, "reference range"


def control_activity(u: np.ndarray, t_s: np.ndarray) -> float:
    """Total |change| of the control signal per second of flight."""
    duration = float(t_s[-1] - t_s[0])
    return float(np.sum(np.abs(np.diff(u))) / duration) if duration > 0 else 0.0


def second_difference(u: np.ndarray, dt_s: float) -> float:
    """Mean |second difference| of the control signal over dt_s**2 (see the module doc)."""
    u = np.asarray(u, float)
    if u.size < 3:
        return 0.0
    return float(np.mean(np.abs(u[2:] - 2.0 * u[1:-1] + u[:-2])) / dt_s**2)


def high_frequency_share(u: np.ndarray, dt_s: float, cutoff_hz: float = HF_CUTOFF_HZ) -> float:
    """Share of the detrended signal's power (DC excluded) at frequencies >= cutoff_hz."""
    u = np.asarray(u, float)
    if u.size < 3:
        return 0.0
    k = np.arange(u.size, dtype=float)
    slope, intercept = np.polyfit(k, u, 1)
    power = np.abs(np.fft.rfft(u - (slope * k + intercept))) ** 2
    freqs = np.fft.rfftfreq(u.size, d=dt_s)
    power, freqs = power[1:], freqs[1:]
    total = float(power.sum())
    if total <= 1e-12 * max(1.0, float(np.sum(u**2))):
        return 0.0
    return float(power[freqs >= cutoff_hz].sum() / total)


def step_responses(t_s: np.ndarray, theta: np.ndarray, theta_ref: np.ndarray) -> list[dict]:
    """One dict per change of theta_ref (see the module doc), over every state."""
    moved = np.abs(np.diff(theta_ref)) > 1e-9  # moved[k - 1]: a change from k - 1 to k
    changes = np.flatnonzero(moved) + 1
    held_before = np.concatenate([[True], ~moved[:-1]])[changes - 1]
    held_after = np.concatenate([~moved[1:], [True]])[changes - 1]
    changes = changes[held_before & held_after]
    if not changes.size:
        return []
    ends = [*changes[1:], theta_ref.size]
    out = []
    for k, end in zip(changes, ends, strict=True):
        before, after = float(theta_ref[k - 1]), float(theta_ref[k])
        size = after - before
        direction = np.sign(size)
        window = slice(int(k), int(end))
        beyond = direction * (theta[window] - theta_ref[window])
        overshoot = max(0.0, float(beyond.max()))
        band = max(SETTLE_SHARE * abs(size), SETTLE_MIN_DEG)
        outside = np.flatnonzero(np.abs(theta[window] - theta_ref[window]) > band)
        if not outside.size:
            settling = 0.0
        elif outside[-1] == end - k - 1:
            settling = None
        else:
            settling = float(t_s[k + outside[-1] + 1] - t_s[k])
        out.append({
            "t_s": float(t_s[k]),
            "from_deg": before,
            "to_deg": after,
            "overshoot_deg": overshoot,
            "overshoot_share": overshoot / abs(size),
            "settling_time_s": settling,
        })
    return out


def time_outside_limits(flight: Flight) -> dict[str, float]:
    """{limit label: seconds outside it} over steps 1..n (see the module doc)."""
    groups: dict[tuple[str, str], list[float]] = defaultdict(list)
    for lim in flight.env.spec.limits:
        groups[(lim.label, lim.series)].append(float(lim.value))
    out: dict[str, float] = {}
    for (label, series), values in groups.items():
        if series not in flight.physical:
            raise ValueError(
                f"{flight.env.spec.name}: limit {label!r} is on {series}, which the readout "
                f"does not have"
            )
        x = flight.physical[series][1:]
        lo, hi = min(values), max(values)
        beyond = (x < lo) | (x > hi) if len(values) >= 2 else x < lo
        key = label if label not in out else f"{label} ({series})"
        out[key] = float(np.count_nonzero(beyond) * flight.dt_s)
    return out


def control_metrics(flight: Flight) -> dict:
    """The flight-control figures of the module doc, keyed as in CONTROL_KEYS (None where the
    environment has no tracked series or no control series)."""
    out: dict = dict.fromkeys(CONTROL_KEYS)
    out["steps"] = []
    pair = tracking_keys(flight)
    if pair is not None:
        theta, ref = flight.physical[pair[0]], flight.physical[pair[1]]
        out["theta_nmae"], out["theta_nmae_basis"] = nmae(theta[1:], ref[1:])
        out["steps"] = step_responses(flight.t_s, theta, ref)
    u_key = control_key(flight)
    if u_key is not None:
        u = flight.physical[u_key]
        out["control_activity_deg_s"] = control_activity(u, flight.t_s)
        out["control_smoothness"] = high_frequency_share(u, flight.dt_s)
        out["control_second_difference_deg_s2"] = second_difference(u, flight.dt_s)
    out["time_outside_limits_s"] = time_outside_limits(flight)
    return out
