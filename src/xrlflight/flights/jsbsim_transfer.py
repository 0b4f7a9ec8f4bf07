"""An agent's pitch task moved to the JSBSim aircraft (nonlinear or linearised), and a suite
flown there: how an agent trained on one model does on another.

The task (`pitch_task.PitchTaskConfig`: step, actions, elevator travel, observation and its
bounds, rewards, references) stays the agent's own; the aircraft is the target environment's
(`pitch_task.on_aircraft`). Observations are defined about each model's own trim, so an agent
sees the same quantities on either.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from xrlflight.envs import jsbsim_sim, registry
from xrlflight.envs.pitch_task import PitchTaskConfig, on_aircraft
from xrlflight.envs.references import ReferenceProfile
from xrlflight.flights.evaluate import flight_metrics
from xrlflight.flights.flight import Flight, fly
from xrlflight.runs.agent_file import TrainedAgent, save_agent


def targets() -> tuple[str, ...]:
    """The registered environments a pitch agent can move to: the pitch task on an aircraft."""
    return tuple(n for n in registry.names()
                 if issubclass(registry.entry(n).config_cls, PitchTaskConfig))


def moved_agent(agent: TrainedAgent, target: str = "jsbsim",
                sim_config: jsbsim_sim.SimConfig | None = None) -> TrainedAgent:
    """`agent` with its task on the aircraft of environment `target` (`targets()`: e.g.
    "jsbsim", the nonlinear T-37, or "jsbsim-linear"). sim_config: the JSBSim aircraft and
    trim (default: the agent's own where it flew the target's aircraft, else the target's)."""
    names = targets()
    if target not in names:
        raise ValueError(f"target must be one of {', '.join(names)}, got {target!r}")
    source = agent.config.env_config
    if not isinstance(source, PitchTaskConfig):
        raise ValueError(f"the {agent.spec.name} agent flies no pitch task")
    cls = registry.entry(target).config_cls
    aircraft = {}
    default_sim = getattr(cls(), "sim", None)
    if default_sim is not None:
        own = getattr(source, "sim", None)
        same = own is not None and own.aircraft == default_sim.aircraft
        aircraft["sim"] = sim_config or (own if same else default_sim)
    env_config = on_aircraft(source, cls, **aircraft)
    return dataclasses.replace(agent, config=agent.config.replace(env=target,
                                                                  env_config=env_config))


def aircraft_targets(aircraft: str) -> tuple[str, str] | None:
    """The registered (linearised, nonlinear) environments of JSBSim aircraft `aircraft`
    (e.g. ("c172p-linear", "c172p")), or None where the registry has no pair for it."""
    from xrlflight.envs.jsbsim_linear import JSBSimLinearConfig

    linear = nonlinear = None
    for name in targets():
        cls = registry.entry(name).config_cls
        sim = getattr(cls(), "sim", None)
        if sim is None or sim.aircraft != aircraft:
            continue
        if issubclass(cls, JSBSimLinearConfig):
            linear = linear or name
        else:
            nonlinear = nonlinear or name
    return (linear, nonlinear) if linear and nonlinear else None


# What an exported agent file's meta holds besides the training meta (save_agent writes these).
_FILE_KEYS = ("format", "config", "reward_names", "action_names")


def export_moved(agent: TrainedAgent, path, target: str = "jsbsim",
                 sim_config: jsbsim_sim.SimConfig | None = None) -> Path:
    """Write `agent` moved to `target` (see moved_agent) as an agent file at `path`: its
    weights, the moved task, its training meta (seed, episodes, ...) and `moved_from` (the
    environment it was trained on), with its manoeuvre heads where it has them (their error
    bounds are its own aircraft's until `xrlflight calibrate` measures them on the new one).
    `xrlflight explain|verify|report --agent path` fly it."""
    moved = moved_agent(agent, target, sim_config)
    meta = {k: v for k, v in agent.meta.items() if k not in _FILE_KEYS}
    return save_agent(path, moved.params, moved.config, meta | {"moved_from": agent.spec.name},
                      manoeuvre_params=moved.manoeuvre_params)


def flight_row(f: Flight) -> dict:
    """The flight metrics of one flight, plus whether and why it ended early and how long it
    flew (`flown_s`)."""
    m = flight_metrics(f)
    end = f.physical.get("end_reason")
    code = int(end[-1]) if end is not None and np.isfinite(end[-1]) else 0
    m["profile"] = f.reference
    m["terminated"] = f.terminated
    m["end_reason"] = jsbsim_sim.END_REASONS[code] if f.terminated else ""
    m["flown_s"] = float(f.t_s[-1])
    return m


def fly_profiles(agent: TrainedAgent, profiles: list[ReferenceProfile]) -> list[dict]:
    """One row per profile (`flight_row`)."""
    return [flight_row(fly(agent, p)) | {"profile": p.name} for p in profiles]


SUMMARY_KEYS = ("theta_error_mean_deg", "theta_error_max_deg", "load_factor_min_g",
                "load_factor_max_g", "altitude_min_m")


def summarise(rows: list[dict]) -> dict:
    out = {"profiles": len(rows)}
    for k in SUMMARY_KEYS:
        v = np.array([r[k] for r in rows], float)
        out[f"{k}_mean"] = float(v.mean())
        worst = v.min() if k.endswith("_min_g") or k.startswith("altitude") else v.max()
        out[f"{k}_worst"] = float(worst)
    out["outside_envelope_count"] = sum(1 for r in rows if r.get("outside_envelope"))
    out["terminated_count"] = sum(1 for r in rows if r["terminated"])
    out["end_reasons"] = sorted({r["end_reason"] for r in rows if r["end_reason"]})
    return out


def format_summary(name: str, s: dict) -> str:
    return (
        f"{name:<16} |theta err| mean {s['theta_error_mean_deg_mean']:.3f} deg (worst flight "
        f"{s['theta_error_mean_deg_worst']:.3f}), max {s['theta_error_max_deg_worst']:.2f} deg; "
        f"n {s['load_factor_min_g_worst']:.2f} .. {s['load_factor_max_g_worst']:.2f} g; "
        f"h min {s['altitude_min_m_worst']:.1f} m; outside envelope "
        f"{s['outside_envelope_count']}/{s['profiles']}; ended early {s['terminated_count']}"
        + (f" ({'; '.join(s['end_reasons'])})" if s["end_reasons"] else "")
    )
