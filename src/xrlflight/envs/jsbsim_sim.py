"""The JSBSim side of the nonlinear pitch task: one aircraft trimmed, held and stepped on the host.

This module imports only numpy and `jsbsim` (no JAX), so that worker processes start cheaply.
`Simulator` loads a JSBSim aircraft, trims it at the configured condition
(`simulation/do_simple_trim`, full trim: throttle, pitch trim, aileron and rudder), then steps
JSBSim at its own rate (120 Hz) under the agent's 20 Hz: each agent step sets the elevator
command for the commanded deflection and runs `substeps` JSBSim steps. The throttle stays at its
trim value; the lateral axis is held wings level by a proportional-derivative law on the
aileron (bank angle and roll rate), the rudder at its trim value.

JSBSim's `FGFDMExec` cannot be copied (`copy.deepcopy` fails), and re-initialising an instance
does not restore everything (the fuel burnt stays burnt). A state is therefore named by its
history, the elevator commands since the trim: `SimCache` keeps live simulators keyed by that
history and re-simulates a history it does not hold from a fresh, freshly trimmed instance
(deterministic: the same history gives bit-identical readouts, checked by the tests).
"""

from __future__ import annotations

import json
import math
import os
from collections import OrderedDict
from dataclasses import asdict, dataclass

import numpy as np

FT = 0.3048  # m per ft
G0_M_S2 = 9.80665
# The readout, in this order (absolute values, units in the names).
READOUT_KEYS = (
    "theta_deg", "q_deg_s", "V_m_s", "alpha_deg", "h_m", "n_g", "gamma_deg", "delta_e_deg",
    "phi_deg", "h_agl_m",
)
R_THETA, R_Q, R_V, R_ALPHA, R_H, R_N, R_GAMMA, R_DE, R_PHI, R_AGL = range(len(READOUT_KEYS))
# Why a flight ended (0: it did not). The index is what the environment state carries.
END_REASONS = (
    "",
    "non-finite state (NaN or infinity) in the JSBSim simulation",
    "ground contact (height above ground below the clearance)",
    "stall (angle of attack outside the aircraft's usable range)",
)
FLYING, NON_FINITE, GROUND, STALL = range(len(END_REASONS))


class JSBSimError(ValueError):
    """A JSBSim aircraft or condition that cannot be used; the message names the cause."""


class TrimError(JSBSimError):
    """The aircraft cannot be trimmed at the requested condition."""


@dataclass(frozen=True)
class SimConfig:
    """The simulated aircraft, its trim condition and what is held (units in the names).

    aircraft: a JSBSim aircraft shipped with the `jsbsim` package (its folder name, e.g. "T37").
    The trim: wings level, straight (gamma_deg) at h_m and V_m_s (true airspeed), flaps and
    gear as given (0 = up/retracted); JSBSim's full trim sets throttle, pitch trim, aileron and
    rudder. substeps: JSBSim steps per agent step (120 Hz x 0.05 s = 6).
    """

    aircraft: str = "T37"
    h_m: float = 2000.0
    V_m_s: float = 90.0
    gamma_deg: float = 0.0
    flaps_norm: float = 0.0
    gear_norm: float = 0.0
    jsbsim_rate_hz: float = 120.0
    substeps: int = 6
    # Wings level: aileron command (normalised) = trim - phi_gain * phi - p_gain * p (per rad,
    # per rad/s). The rudder stays at its trim command; the throttle at its trim setting.
    roll_hold_phi_gain: float = 1.0
    roll_hold_p_gain: float = 0.4
    # When a flight ends: the angle of attack outside [alpha_min_deg, stall_alpha_deg] (the
    # T-37's lift table peaks at 0.26 rad = 14.9 deg and starts at -0.2 rad = -11.5 deg), or the
    # height above ground below ground_clearance_m.
    stall_alpha_deg: float = 14.9
    alpha_min_deg: float = -11.5
    ground_clearance_m: float = 3.0

    def key(self) -> str:
        """A string that names this configuration (any process rebuilds it with from_key)."""
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_key(cls, key: str) -> SimConfig:
        return cls(**json.loads(key))


def _jsbsim():
    import jsbsim

    jsbsim.FGJSBBase().debug_lvl = 0  # no banner, no model summary on stdout
    return jsbsim


def aircraft_names() -> tuple[str, ...]:
    """The aircraft shipped with the installed jsbsim package."""
    root = os.path.join(_jsbsim().get_default_root_dir(), "aircraft")
    return tuple(sorted(
        n for n in os.listdir(root) if os.path.isfile(os.path.join(root, n, f"{n}.xml"))
    ))


def check_config(c: SimConfig) -> None:
    """JSBSimError naming the setting, for a configuration that cannot be simulated (without
    running JSBSim; an untrimmable condition is found when the simulator trims)."""
    names = aircraft_names()
    if c.aircraft not in names:
        raise JSBSimError(
            f"unknown JSBSim aircraft {c.aircraft!r}; the jsbsim package ships: {', '.join(names)}"
        )
    if not (math.isfinite(c.h_m) and math.isfinite(c.V_m_s) and c.V_m_s > 0):
        raise JSBSimError(f"trim needs a finite altitude and a positive airspeed, got "
                          f"h_m={c.h_m}, V_m_s={c.V_m_s}")
    if c.h_m < 100.0:
        raise JSBSimError(f"trim altitude h_m={c.h_m:g} m is too low: trim above 100 m")
    if c.substeps < 1 or c.jsbsim_rate_hz <= 0:
        raise JSBSimError("need substeps >= 1 and jsbsim_rate_hz > 0")
    for name in ("flaps_norm", "gear_norm"):
        if not 0.0 <= getattr(c, name) <= 1.0:
            raise JSBSimError(f"{name} must be within [0, 1], got {getattr(c, name)}")
    if not c.alpha_min_deg < c.stall_alpha_deg:
        raise JSBSimError("need alpha_min_deg < stall_alpha_deg")


class Simulator:
    """One JSBSim aircraft, trimmed at the configured condition and stepped by elevator commands.

    `readout()` is the absolute readout (READOUT_KEYS order); `step(delta_e_deg)` runs one agent
    step with the elevator at delta_e_deg (absolute) and returns (readout, end reason index).
    """

    def __init__(self, config: SimConfig, elevator_map: tuple[np.ndarray, np.ndarray] | None
                 = None):
        self.config = config
        self.fdm = _trimmed(config)
        self.trim_controls = {
            k: float(self.fdm[k])
            for k in ("fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm")
        }
        self.elevator_map = elevator_map if elevator_map is not None else probe_elevator(config)
        self.status = FLYING
        self._last = self.readout()

    def readout(self) -> np.ndarray:
        f = self.fdm
        return np.array([
            f["attitude/theta-deg"],
            math.degrees(f["velocities/q-rad_sec"]),
            f["velocities/vt-fps"] * FT,
            f["aero/alpha-deg"],
            f["position/h-sl-meters"],
            f["accelerations/Nz"],
            f["flight-path/gamma-deg"],
            f["fcs/elevator-pos-deg"],
            f["attitude/phi-deg"],
            f["position/h-agl-ft"] * FT,
        ])

    def elevator_command(self, delta_e_deg: float) -> float:
        """The normalised elevator command that puts the elevator at delta_e_deg (absolute),
        from the flight control system's map measured by `probe_elevator`."""
        pos, cmd = self.elevator_map
        return float(np.interp(delta_e_deg, pos, cmd))

    def step(self, delta_e_deg: float) -> tuple[np.ndarray, int]:
        if self.status != FLYING:  # an ended flight stays where it ended
            return self._last, self.status
        f = self.fdm
        c = self.config
        f["fcs/elevator-cmd-norm"] = self.elevator_command(delta_e_deg)
        ail0 = self.trim_controls["fcs/aileron-cmd-norm"]
        for _ in range(c.substeps):
            phi = f["attitude/phi-rad"]
            p = f["velocities/p-rad_sec"]
            ail = ail0 - c.roll_hold_phi_gain * phi - c.roll_hold_p_gain * p
            f["fcs/aileron-cmd-norm"] = min(1.0, max(-1.0, ail))
            f.run()
        out = self.readout()
        self.status = end_reason(out, c)
        self._last = out
        return out, self.status


def end_reason(readout: np.ndarray, c: SimConfig) -> int:
    """The END_REASONS index for a readout: NaN, ground contact, stall, or 0 (flying)."""
    if not np.all(np.isfinite(readout)):
        return NON_FINITE
    if readout[R_AGL] < c.ground_clearance_m:
        return GROUND
    if not c.alpha_min_deg <= readout[R_ALPHA] <= c.stall_alpha_deg:
        return STALL
    return FLYING


def _loaded(config: SimConfig):
    check_config(config)
    jsbsim = _jsbsim()
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    if not fdm.load_model(config.aircraft):
        raise JSBSimError(f"JSBSim could not load the aircraft {config.aircraft!r}")
    fdm.set_dt(1.0 / config.jsbsim_rate_hz)
    return fdm


def _trimmed(config: SimConfig):
    """A fresh JSBSim instance at the trim condition (the same every time: deterministic)."""
    fdm = _loaded(config)
    fdm["ic/h-sl-ft"] = config.h_m / FT
    fdm["ic/vt-fps"] = config.V_m_s / FT
    fdm["ic/gamma-deg"] = config.gamma_deg
    fdm["ic/phi-deg"] = 0.0
    fdm["ic/beta-deg"] = 0.0
    fdm["ic/psi-true-deg"] = 0.0
    fdm["fcs/flap-cmd-norm"] = config.flaps_norm
    fdm["gear/gear-cmd-norm"] = config.gear_norm
    fdm["propulsion/set-running"] = -1  # all engines running
    fdm.run_ic()
    # Flaps and gear at their commanded positions before the trim (their actuators move in time).
    fdm["fcs/flap-pos-norm"] = config.flaps_norm
    fdm["gear/gear-pos-norm"] = config.gear_norm
    try:
        fdm["simulation/do_simple_trim"] = 1  # full trim
    except Exception as err:  # jsbsim raises its own TrimFailureError
        raise TrimError(
            f"JSBSim cannot trim the {config.aircraft} at h = {config.h_m:g} m, "
            f"V = {config.V_m_s:g} m/s, gamma = {config.gamma_deg:g} deg, flaps "
            f"{config.flaps_norm:g}, gear {config.gear_norm:g} ({err}); choose another "
            "condition (a speed further above the stall, for one)"
        ) from None
    out = np.array([fdm["aero/alpha-deg"], fdm["velocities/vt-fps"]])
    if not np.all(np.isfinite(out)) or not config.alpha_min_deg < out[0] < config.stall_alpha_deg:
        raise TrimError(
            f"the {config.aircraft} trims at alpha = {out[0]:.2f} deg at h = {config.h_m:g} m, "
            f"V = {config.V_m_s:g} m/s, outside its usable range [{config.alpha_min_deg:g}, "
            f"{config.stall_alpha_deg:g}] deg: no trim there"
        )
    return fdm


_MAPS: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def probe_elevator(config: SimConfig, points: int = 401) -> tuple[np.ndarray, np.ndarray]:
    """(elevator deflection deg [P], command [P]), increasing: the flight control system's map
    from `fcs/elevator-cmd-norm` to `fcs/elevator-pos-deg` with the pitch trim at its trim
    value, measured on a separate trimmed instance with the integration suspended (dt = 0, so
    only the flight control system responds). Flat stretches (saturation) are dropped."""
    key = config.key()
    if key in _MAPS:
        return _MAPS[key]
    fdm = _trimmed(config)
    fdm.suspend_integration()
    # The grid, plus the commands where the usual map bends: where command + pitch trim is 0
    # (zero-centred surface scales) and +-1 (the summer's clip).
    trim = float(fdm["fcs/pitch-trim-cmd-norm"])
    bends = np.array([-trim, -1.0 - trim, 1.0 - trim])
    cmds = np.unique(np.concatenate([np.linspace(-1.0, 1.0, points),
                                     bends[np.abs(bends) <= 1.0]]))
    pos = []
    for c in cmds:
        fdm["fcs/elevator-cmd-norm"] = float(c)
        fdm.run()
        pos.append(fdm["fcs/elevator-pos-deg"])
    pos = np.asarray(pos)
    keep = np.concatenate([[True], np.diff(pos) > 1e-9])
    if keep.sum() < 2:
        raise JSBSimError(f"the {config.aircraft}'s elevator does not respond to "
                          "fcs/elevator-cmd-norm")
    _MAPS[key] = (pos[keep], cmds[keep])
    return _MAPS[key]


def elevator_range_deg(config: SimConfig) -> tuple[float, float]:
    pos, _ = probe_elevator(config)
    return float(pos[0]), float(pos[-1])


# Live simulators one host process keeps (about 0.33 MB each): a batch of rollouts up to this
# size per process steps without re-simulating (EnvSpec.max_batch).
CACHE_CAPACITY = 1024


class SimCache:
    """Live simulators keyed by their history (the elevator commands since the trim).

    `advance(history, delta_e_deg)` returns the readout and end reason after the step that
    follows `history` with the elevator at delta_e_deg: from the simulator that holds exactly
    that history if there is one (it then moves on to the longer history), else by
    re-simulating the history from a fresh trimmed instance. At most `capacity` simulators
    stay alive (least recently used go first). `replayed_steps` counts re-simulated steps.
    """

    def __init__(self, config: SimConfig, capacity: int = CACHE_CAPACITY):
        self.config = config
        self.capacity = capacity
        self._live: OrderedDict[bytes, Simulator] = OrderedDict()
        self.replayed_steps = 0
        self.fresh = 0
        self.trim_readout = Simulator(config).readout()

    def _fresh(self) -> Simulator:
        self.fresh += 1
        return Simulator(self.config, probe_elevator(self.config))

    def advance(self, history: np.ndarray, delta_e_deg: float) -> tuple[np.ndarray, int]:
        history = np.asarray(history, np.float32)
        sim = self._live.pop(history.tobytes(), None)
        if sim is None:
            sim = self._fresh()
            for d in history:
                sim.step(float(d))
            self.replayed_steps += history.size
        d = np.float32(delta_e_deg)
        out, status = sim.step(float(d))
        self._live[history.tobytes() + d.tobytes()] = sim  # the history after this step
        while len(self._live) > self.capacity:
            self._live.popitem(last=False)
        return out, status


def _worker(conn, key: str, capacity: int) -> None:
    cache = SimCache(SimConfig.from_key(key), capacity)
    while True:
        items = conn.recv()
        if items is None:
            return
        conn.send([cache.advance(h, d) for h, d in items])


class SimPool:
    """`workers` processes, each with its own SimCache: the steps of a batch go to worker
    i % workers (batch index i), so that a rollout keeps meeting its own simulator."""

    def __init__(self, config: SimConfig, workers: int, capacity: int = CACHE_CAPACITY):
        import multiprocessing as mp

        if workers < 2:
            raise ValueError(f"a pool needs at least 2 workers, got {workers}")
        ctx = mp.get_context("spawn")  # no fork of a process that runs JAX threads
        self._conns, self._procs = [], []
        for _ in range(workers):
            here, there = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(there, config.key(), capacity), daemon=True)
            p.start()
            self._conns.append(here)
            self._procs.append(p)

    @property
    def workers(self) -> int:
        return len(self._conns)

    def advance(self, items: list[tuple[int, np.ndarray, float]]) -> list[tuple[np.ndarray, int]]:
        """items: (batch index, history, elevator) -> the (readout, end) of each, in order."""
        parts = [[] for _ in self._conns]
        where = []
        for i, h, d in items:
            w = i % self.workers
            where.append((w, len(parts[w])))
            parts[w].append((h, d))
        for conn, part in zip(self._conns, parts, strict=True):
            if part:
                conn.send(part)
        answers = [conn.recv() if part else [] for conn, part in zip(self._conns, parts,
                                                                      strict=True)]
        return [answers[w][j] for w, j in where]

    def close(self) -> None:
        for conn in self._conns:
            try:
                conn.send(None)
            except OSError:
                pass
        for p in self._procs:
            p.join(timeout=5)
        self._conns, self._procs = [], []
