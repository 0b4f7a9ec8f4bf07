"""The agent's error bounds, measured against simulation on flights of its training family.

For every horizon the agent can explain (its learned manoeuvre horizons and the one-step
comparison), `measure_bounds` flies profiles of the agent's own training family (never an
evaluation profile), verifies them in the expected mode, and takes, over every comparison of
the plan with an alternative, the `quantile` of the absolute error of the learned difference
per reward type and of its total. An explanation whose difference is smaller than that bound
cannot be told from the agent's error and is marked uncertain
(flights/manoeuvre_values.py). `calibrate_agent` writes the bounds into the agent file's
metadata (atomically), so that every command that loads the agent reads them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from xrlflight.envs import registry
from xrlflight.envs.references import resolve_profiles
from xrlflight.flights.flight import fly
from xrlflight.flights.manoeuvre_values import ERROR_BOUNDS_KEY, horizon_key
from xrlflight.flights.truth_metrics import comparisons
from xrlflight.flights.verify import verify_flight
from xrlflight.runs import checkpoint
from xrlflight.runs.agent_file import TrainedAgent

MAX_PROFILES = 256  # a bound on the work asked for (each profile is one verified flight)


def training_profiles(agent: TrainedAgent, count: int):
    """The first `count` profiles of the agent's training references (its family)."""
    if not agent.spec.references:
        raise ValueError(f"the {agent.spec.name} environment flies no reference profiles")
    field = registry.entry(agent.config.env).reference_field
    cfg = agent.config.env_config
    profiles = resolve_profiles(getattr(cfg, field), getattr(cfg, "family", None))
    return profiles[: max(1, count)]


def measure_bounds(agent: TrainedAgent, *, profiles: int = 8, continuations: int = 8,
                   quantile: float = 0.9, seed: int = 0) -> dict:
    """The error bounds of every horizon of `agent` (module doc), as stored in its file."""
    if not 1 <= profiles <= MAX_PROFILES:
        raise ValueError(f"--profiles must be between 1 and {MAX_PROFILES}, got {profiles}")
    if not 0 < quantile < 1:
        raise ValueError(f"--quantile must lie strictly between 0 and 1, got {quantile}")
    # bounds first unset: the errors are those of the raw learned values
    raw = dataclasses.replace(
        agent, meta={k: v for k, v in agent.meta.items() if k != ERROR_BOUNDS_KEY}
    )
    flights = [fly(raw, p) for p in training_profiles(agent, profiles)]
    out = {}
    for horizon in (None, *agent.horizons_s):
        errors = []
        for flight in flights:
            v = verify_flight(raw, flight, mode="expected", continuations=continuations,
                              seed=seed, horizon_s=horizon)
            _, _, d_pred, _ = comparisons(v.predicted, v.greedy)
            _, _, d_real, _ = comparisons(v.realised, v.greedy)
            errors.append(np.concatenate([d_pred - d_real,
                                          (d_pred - d_real).sum(-1, keepdims=True)], -1))
        err = np.abs(np.concatenate(errors))
        bounds = np.quantile(err, quantile, axis=0)
        out[horizon_key(horizon)] = {
            "per_type": [float(b) for b in bounds[:-1]],
            "total": float(bounds[-1]),
            "comparisons": int(err.shape[0]),
        }
    return {
        "quantile": quantile,
        "profiles": [f.reference for f in flights],
        "continuations": continuations,
        "seed": seed,
        "q_names": list(agent.q_names),
        "horizons": out,
    }


def calibrate_agent(path: str | Path, bounds: dict) -> Path:
    """Rewrite the agent file at `path` with `bounds` in its metadata (arrays unchanged)."""
    path = Path(path)
    arrays, meta = checkpoint.read_npz(path, checkpoint.AGENT_FORMAT)
    meta = {**meta, ERROR_BOUNDS_KEY: bounds}
    return checkpoint.save_arrays(path, arrays, meta)
