"""Tuning the PID baseline (`xrlflight.controllers.pid`) on training profiles: a grid, then a
compass search, on one documented cost (docs/pid-baseline.md).

Cost of a gain set, on P training profiles (never an evaluation suite's):

    J = mean over profiles of [ mean |theta error| (deg)
                                + n_weight * (% of steps with n outside n_band_g)
                                + h_weight * (% of steps below h_floor_m)
                                + activity_weight * control activity (deg/s) ]

over the states reached after each decision (steps 1..n, as `xrlflight evaluate` counts).
The defaults are the targets the agent is judged by: n within [0.7, 1.3] g, never below
1900 m, and 1 % of steps outside either costs as much as 1 deg of mean tracking error; the
elevator's total travel per second (`control_activity_deg_s` of `xrlflight evaluate`) costs
0.1 deg per deg/s, enough to stop the high-gain chatter the quantised actuator invites (without
it the search drives the elevator 1.9 deg/s on average, nearly every step, for 0.01 deg less
tracking error).

Procedure (`tune`): (1) every combination of GRID (kp, ki, kq) with the other settings at
START; (2) from each of the grid's best three, a compass search (Kolda, Lewis and Torczon
2003) over every field of SEARCH: each round tries each field one step up and one step down
(a gain times or over 1 + 0.5 * scale, a threshold or a gain that may be 0 plus or minus its
step times scale; rounded to 4 significant digits) and moves to the best try if it lowers J;
if none does, scale halves; it ends when scale falls below `min_scale` or after `max_rounds`
rounds. The best end wins. Every try of a round, on every profile, is one vectorised program
(`jax.vmap` over gains and profiles).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.controllers.pid import PIDGains, check_env, check_gains, fly_one
from xrlflight.envs import registry
from xrlflight.envs.core import FunctionalEnv
from xrlflight.envs.references import resolve_profiles
from xrlflight.envs.shapes import SHAPES, training_profiles


@dataclass(frozen=True)
class TuningCost:
    """The cost's limits and weights (see the module doc)."""

    n_band_g: tuple[float, float] = (0.7, 1.3)
    h_floor_m: float = 1900.0
    n_weight_deg_per_pct: float = 1.0
    h_weight_deg_per_pct: float = 1.0
    activity_weight_deg_per_deg_s: float = 0.1


# The starting point of the search: the limiter 0.05 g inside the band, the guard's floor
# 10 m above 1900 m; gains of the order one deg of elevator per deg, per deg/s and per 0.2 g;
# the dead band half an increment (the quantiser rounds to the nearest elevator it can reach).
START = PIDGains(
    kp_deg_per_deg=1.0, ki_deg_per_deg_s=0.2, kq_deg_per_deg_s=0.5, q_max_deg_s=1.5,
    kn_deg_per_g=5.0,
    n_low_g=0.75, n_high_g=1.25, kh_deg_per_m=0.05, h_guard_m=1910.0,
    integral_limit_deg_s=10.0, deadband_deg=0.05,
)


def for_spec(spec) -> tuple[TuningCost, PIDGains]:
    """The cost and the search's starting point about an environment's own limits (its spec's
    load-factor band and altitude floor: the Citation's give TuningCost() and START exactly):
    the limiter 0.05 g inside the band, the guard's floor 10 m above the altitude floor."""
    limits = spec.limit_values()
    missing = [k for k in ("n_min_g", "n_max_g", "h_limit_m") if k not in limits]
    if missing:
        raise ValueError(f"the {spec.name} environment's spec has no {', '.join(missing)} limit "
                         "to tune the PID's load-factor limiter and altitude guard about")
    n_min, n_max, floor = limits["n_min_g"], limits["n_max_g"], limits["h_limit_m"]
    cost = TuningCost(n_band_g=(n_min, n_max), h_floor_m=floor)
    start = dataclasses.replace(START, n_low_g=round(n_min + 0.05, 6),
                                n_high_g=round(n_max - 0.05, 6), h_guard_m=floor + 10.0)
    return cost, start


GRID = {
    "kp_deg_per_deg": (2.0, 4.0, 8.0, 12.0, 16.0, 24.0),
    "ki_deg_per_deg_s": (0.0, 0.1, 0.2, 0.5, 1.0),
    "kq_deg_per_deg_s": (1.0, 2.0, 4.0, 6.0, 8.0),
}
# The fields the compass search moves: a gain multiplicatively (step None), a threshold, or a
# gain that may be 0, additively by its step (in its unit).
SEARCH = {
    "kp_deg_per_deg": None,
    "ki_deg_per_deg_s": 0.05,
    "kq_deg_per_deg_s": None,
    "q_max_deg_s": None,
    "kn_deg_per_g": None,
    "n_low_g": 0.02,
    "n_high_g": 0.02,
    "kh_deg_per_m": None,
    "h_guard_m": 5.0,
    "integral_limit_deg_s": None,
    "deadband_deg": None,
}


@dataclass(frozen=True)
class Scores:
    """Per gain set [G]: the cost and its parts (means over the profiles) and the worst profile."""

    cost: np.ndarray
    theta_error_mean_deg: np.ndarray
    n_outside_pct: np.ndarray
    below_floor_pct: np.ndarray
    control_activity_deg_s: np.ndarray
    worst_theta_error_mean_deg: np.ndarray
    worst_n_outside_pct: np.ndarray
    worst_below_floor_pct: np.ndarray

    def row(self, i: int) -> dict:
        return {k: float(getattr(self, k)[i]) for k in self.__dataclass_fields__}


def training_envs(env_name: str, env_config, n_profiles: int) -> tuple[list[FunctionalEnv],
                                                                        list[str]]:
    """One environment per profile: the first `n_profiles` of the configuration's reference
    (for the Citation's "family": its generator seeds first_seed, first_seed + 1, ...)."""
    field = registry.entry(env_name).reference_field
    if field is None:
        raise ValueError(f"the {env_name} environment flies no reference profiles to tune on")
    # The family a configuration draws from is its own (None: the default family); the
    # shapes draw within the aircraft's limits (its environment).
    if getattr(env_config, field) == SHAPES:
        profiles = training_profiles(env_config, registry.make_env(env_name, env_config))
    else:
        profiles = resolve_profiles(getattr(env_config, field),
                                    getattr(env_config, "family", None))
    if n_profiles < 1 or n_profiles > len(profiles):
        raise ValueError(
            f"--profiles must be between 1 and {len(profiles)} (the training reference has "
            f"{len(profiles)} profiles), got {n_profiles}"
        )
    chosen = profiles[:n_profiles]
    envs = [registry.make_env(env_name, registry.with_reference(env_name, env_config, p))
            for p in chosen]
    for env in envs:
        check_env(env)
    return envs, [p.name for p in chosen]


def _groups(envs: list[FunctionalEnv]) -> list[tuple[FunctionalEnv, np.ndarray]]:
    """Environments of one structure (spec, functions, parameter shapes), stacked:
    [(environment with parameters [P_i], index)]."""
    by_shape: dict = {}
    for i, env in enumerate(envs):
        leaves, tree = jax.tree_util.tree_flatten(env)
        by_shape.setdefault((tree, tuple(np.shape(x) for x in leaves)), []).append(i)
    return [(jax.tree_util.tree_map(lambda *xs: np.stack(xs), *(envs[i] for i in index)),
             np.asarray(index)) for index in by_shape.values()]


@jax.jit
def _profile_figures(gains, envs: FunctionalEnv, n_low, n_high, h_floor):
    """[G, P] mean |theta error|, share of steps with n outside, share below the floor, control
    activity (the spec's control series' total change per second); envs: P environments
    stacked (`_groups`)."""

    def one(g, env):
        traj = fly_one(g, jax.random.PRNGKey(0), env)
        phys = jax.vmap(env.physical, in_axes=(0, None))(traj.states, env.params)
        alive = traj.alive.astype(jnp.result_type(float))
        steps = jnp.maximum(alive.sum(), 1.0)
        share = lambda x: jnp.sum(jnp.where(traj.alive, x, 0.0)) / steps  # noqa: E731
        n, h = phys["n_g"][1:], phys["h_m"][1:]
        u = phys[env.spec.control_key]
        return (share(jnp.abs(phys["theta_error_deg"][1:])),
                share(((n < n_low) | (n > n_high)).astype(alive.dtype)),
                share((h < h_floor).astype(alive.dtype)),
                share(jnp.abs(jnp.diff(u))) / env.spec.dt_s)

    return jax.vmap(jax.vmap(one, in_axes=(None, 0)), in_axes=(0, None))(gains, envs)


def make_scorer(envs: list[FunctionalEnv], cost: TuningCost = TuningCost(),
                chunk: int = 20) -> Callable[[list[PIDGains]], Scores]:
    """score(gain sets) -> Scores over every profile of `envs`, `chunk` gain sets per program
    (padded, so each group of profiles compiles once)."""
    groups = _groups(envs)
    dtype = jnp.result_type(float)

    def score(candidates: list[PIDGains]) -> Scores:
        figures = np.zeros((4, len(candidates), len(envs)))
        for lo in range(0, len(candidates), chunk):
            part = candidates[lo:lo + chunk]
            padded = part + [part[-1]] * (chunk - len(part))
            batch = jax.tree_util.tree_map(lambda *v: jnp.asarray(v, dtype), *padded)
            for stacked, index in groups:
                out = _profile_figures(batch, stacked, cost.n_band_g[0], cost.n_band_g[1],
                                       cost.h_floor_m)
                for j, fig in enumerate(jax.device_get(out)):
                    figures[j, lo:lo + len(part)][:, index] = np.asarray(fig)[: len(part)]
        err, n_pct, h_pct, activity = figures[0], 100 * figures[1], 100 * figures[2], figures[3]
        per_profile = (err + cost.n_weight_deg_per_pct * n_pct + cost.h_weight_deg_per_pct * h_pct
                       + cost.activity_weight_deg_per_deg_s * activity)
        return Scores(
            cost=per_profile.mean(1),
            theta_error_mean_deg=err.mean(1),
            n_outside_pct=n_pct.mean(1),
            below_floor_pct=h_pct.mean(1),
            control_activity_deg_s=activity.mean(1),
            worst_theta_error_mean_deg=err.max(1),
            worst_n_outside_pct=n_pct.max(1),
            worst_below_floor_pct=h_pct.max(1),
        )

    return score


def grid_candidates(start: PIDGains = START, grid: dict = GRID) -> list[PIDGains]:
    names = list(grid)
    return [start.replace(**dict(zip(names, values, strict=True)))
            for values in itertools.product(*(grid[n] for n in names))]


def compass_tries(point: PIDGains, scale: float, search: dict = SEARCH) -> list[PIDGains]:
    """Each field of `search` one step up and one step down from `point` (see the module doc);
    a try that makes the gains unusable (a negative gain, n_low_g not below n_high_g) is left
    out."""
    tries = []
    for name, step in search.items():
        value = getattr(point, name)
        if step is None:
            factor = 1.0 + 0.5 * scale
            values = (value * factor, value / factor)
        else:
            values = (value + step * scale, value - step * scale)
        for v in values:
            candidate = rounded(point.replace(**{name: float(v)}))
            try:
                tries.append(check_gains(candidate))
            except ValueError:
                continue
    return tries


@dataclass(frozen=True)
class TuningResult:
    gains: PIDGains
    best: dict  # the final Scores row
    grid_rows: list[tuple[PIDGains, dict]]  # every grid point with its scores, best first
    searches: list[tuple[float, float, int, int]]  # per start: (grid cost, final cost, rounds,
    #   moves)
    path: list[tuple[int, float, str]]  # the winning search's moves: (round, cost, field)


def compass_search(score: Callable[[list[PIDGains]], Scores], point: PIDGains, best: dict, *,
                   search: dict = SEARCH, min_scale: float = 1 / 16, max_rounds: int = 60,
                   progress: Callable[[str], None] | None = None):
    """(point, its Scores row, rounds, moves [(round, cost, field)]) of the compass search of
    the module doc from `point`, whose Scores row is `best`."""
    scale, rounds, path = 1.0, 0, []
    while scale >= min_scale and rounds < max_rounds:
        rounds += 1
        tries = compass_tries(point, scale, search)
        t = score(tries)
        i = int(np.argmin(t.cost))
        if t.cost[i] < best["cost"] - 1e-9:
            moved = next(n for n in search if getattr(tries[i], n) != getattr(point, n))
            point, best = tries[i], t.row(i)
            path.append((rounds, best["cost"], moved))
            if progress:
                progress(f"  round {rounds}: cost {best['cost']:.4f} ({moved}, scale {scale:g})")
        else:
            scale /= 2
    return point, best, rounds, path


def tune(score: Callable[[list[PIDGains]], Scores], *, start: PIDGains = START,
         grid: dict = GRID, search: dict = SEARCH, starts: int = 3, min_scale: float = 1 / 16,
         max_rounds: int = 60, progress: Callable[[str], None] | None = None) -> TuningResult:
    """The procedure of the module doc; the compass search runs from each of the grid's best
    `starts` points (the cost is piecewise constant in the gains, the quantiser's doing, so one
    search can stop on a ledge) and the best end wins."""
    candidates = grid_candidates(start, grid)
    s = score(candidates)
    order = np.argsort(s.cost, kind="stable")
    grid_rows = [(candidates[i], s.row(int(i))) for i in order]
    if progress:
        progress(f"grid: {len(candidates)} gain sets, best cost {grid_rows[0][1]['cost']:.4f}")
    ends, searches = [], []
    for j, (point, row) in enumerate(grid_rows[:starts]):
        if progress:
            progress(f"compass search from grid row {j + 1} (cost {row['cost']:.4f}):")
        end = compass_search(score, point, row, search=search, min_scale=min_scale,
                             max_rounds=max_rounds, progress=progress)
        ends.append(end)
        searches.append((row["cost"], end[1]["cost"], end[2], len(end[3])))
    point, best, _, path = min(ends, key=lambda e: e[1]["cost"])
    return TuningResult(gains=point, best=best, grid_rows=grid_rows, searches=searches,
                        path=path)


def rounded(gains: PIDGains) -> PIDGains:
    """Gains to 4 significant digits (a readable file; far below what the cost resolves)."""
    def r(v: float) -> float:
        return 0.0 if v == 0 else float(round(v, 3 - int(math.floor(math.log10(abs(v))))))
    return PIDGains(**{k: r(v) for k, v in gains.to_dict().items()})


def describe_cost(cost: TuningCost) -> str:
    lo, hi = cost.n_band_g
    return (
        f"mean over the profiles of mean |theta error| (deg) + {cost.n_weight_deg_per_pct:g} "
        f"deg per % of steps with n outside [{lo:g}, {hi:g}] g + "
        f"{cost.h_weight_deg_per_pct:g} deg per % of steps below {cost.h_floor_m:g} m + "
        f"{cost.activity_weight_deg_per_deg_s:g} deg per deg/s of control activity"
    )


def describe_scores(row: dict) -> str:
    """One line: the cost and its parts, with the worst profile's."""
    return (
        f"cost {row['cost']:.4f}: mean |theta error| {row['theta_error_mean_deg']:.3f} deg "
        f"(worst profile {row['worst_theta_error_mean_deg']:.3f}), n outside "
        f"{row['n_outside_pct']:.2f} % (worst {row['worst_n_outside_pct']:.2f}), below the floor "
        f"{row['below_floor_pct']:.2f} % (worst {row['worst_below_floor_pct']:.2f}), control "
        f"activity {row['control_activity_deg_s']:.2f} deg/s"
    )


SCORE_COLUMNS = (
    ("cost", "cost"),
    ("theta_error_mean_deg", "mean|err|"),
    ("n_outside_pct", "n out %"),
    ("below_floor_pct", "low %"),
    ("control_activity_deg_s", "activity"),
    ("worst_theta_error_mean_deg", "worst|err|"),
    ("worst_n_outside_pct", "worst n %"),
)


def format_result(result: TuningResult, top: int = 5, grid: dict = GRID) -> str:
    """The grid's best `top` rows, the compass search's moves and the tuned gains, as text."""
    names = list(grid)
    heads = [n.split("_")[0] for n in names] + [h for _, h in SCORE_COLUMNS]
    lines = [f"grid ({len(result.grid_rows)} gain sets), best {min(top, len(result.grid_rows))}:",
             "".join(h.rjust(11) for h in heads)]
    for gains, row in result.grid_rows[:top]:
        cells = [f"{getattr(gains, n):g}" for n in names]
        cells += [f"{row[k]:.4f}" if k == "cost" else f"{row[k]:.3f}" for k, _ in SCORE_COLUMNS]
        lines.append("".join(c.rjust(11) for c in cells))
    for j, (grid_cost, cost, rounds, moves) in enumerate(result.searches):
        lines.append(f"compass search from grid row {j + 1}: cost {grid_cost:.4f} -> {cost:.4f} "
                     f"({rounds} rounds, {moves} moves)")
    moved = ", ".join(sorted({name for _, _, name in result.path})) or "none"
    lines += [
        f"the best end moved: {moved}",
        f"tuned: {describe_scores(result.best)}",
        "gains:",
        *(f"  {k:<22} {v:g}" for k, v in result.gains.to_dict().items()),
    ]
    return "\n".join(lines)


def gains_header(result: TuningResult, *, command: str, version: str, seconds: float,
                 profiles: list[str], reference: str, cost: TuningCost = TuningCost()
                 ) -> list[str]:
    """The gains file's header lines: what produced it, on which profiles (`reference` names
    where they come from, e.g. "citation reference 'family'"), with what result."""
    return [
        f"produced by: {command} (xrlflight {version}), in {seconds:.0f} s",
        f"tuned on: the first {len(profiles)} profiles of the {reference} "
        f"({profiles[0]} .. {profiles[-1]}); never on an evaluation suite",
        f"cost: {describe_cost(cost)}",
        f"tuned: {describe_scores(result.best)}",
    ]
