"""An agent's pitch task moved to the JSBSim aircraft (nonlinear or linearised), and a suite
flown there: how an agent trained on one model does on another.

The task settings (step, actions, elevator travel, observation and its bounds, rewards,
references) are carried over by name from the agent's own environment configuration; the
aircraft is the JSBSim one (`jsbsim_sim.SimConfig`). Observations are defined about each
model's own trim, so an agent sees the same quantities on either.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from xrlflight.envs import jsbsim_linear, jsbsim_pitch, jsbsim_sim
from xrlflight.envs.core import carried_settings
from xrlflight.envs.references import ReferenceProfile
from xrlflight.flights.evaluate import flight_metrics
from xrlflight.flights.flight import Flight, fly
from xrlflight.runs.agent_file import TrainedAgent, save_agent

TARGETS = ("jsbsim", "jsbsim-linear")


def moved_agent(agent: TrainedAgent, target: str = "jsbsim",
                sim_config: jsbsim_sim.SimConfig | None = None) -> TrainedAgent:
    """`agent` with its task on the JSBSim aircraft: "jsbsim" (nonlinear) or "jsbsim-linear".
    sim_config: the aircraft and trim where the agent's own environment names none."""
    if target not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}, got {target!r}")
    if not agent.spec.references or agent.spec.control_key != "delta_e_deg":
        raise ValueError(f"the {agent.spec.name} agent flies no pitch task")
    sim_config = sim_config or jsbsim_sim.SimConfig()
    cls = jsbsim_pitch.JSBSimPitchConfig if target == "jsbsim" else jsbsim_linear.JSBSimLinearConfig
    source = agent.config.env_config
    env_config = carried_settings(source, cls, exclude=("sim",),
                                  sim=getattr(source, "sim", sim_config))
    return dataclasses.replace(agent, config=agent.config.replace(env=target,
                                                                  env_config=env_config))


# What an exported agent file's meta holds besides the training meta (save_agent writes these).
_FILE_KEYS = ("format", "config", "reward_names", "action_names")


def export_moved(agent: TrainedAgent, path, target: str = "jsbsim",
                 sim_config: jsbsim_sim.SimConfig | None = None) -> Path:
    """Write `agent` moved to `target` (see moved_agent) as an agent file at `path`: its
    weights, the moved task, its training meta (seed, episodes, ...) and `moved_from` (the
    environment it was trained on). `xrlflight explain|verify|report --agent path` fly it."""
    moved = moved_agent(agent, target, sim_config)
    meta = {k: v for k, v in agent.meta.items() if k not in _FILE_KEYS}
    return save_agent(path, moved.params, moved.config, meta | {"moved_from": agent.spec.name})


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
