"""What an environment is, as data: its actions, reward types, limits and the series to draw.

Every environment provides an :class:`EnvSpec`; everything downstream (training, flights,
verification, reports, the viewer) reads it and never asks for an environment by name. The spec
is plain data (JSON-able with :meth:`EnvSpec.to_dict`) and is built from the environment's
configuration alone, so it never needs a reference file or the simulation itself.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class RewardType:
    """One reward type: the thing one Q-function of a decomposed agent learns.

    Attributes:
        name: the display name, e.g. "theta tracking" (also the Q-component name).
        colour: the display colour everywhere (figures, viewer), "#RRGGBB".
        low, high: the range of the reward one step can pay. `high <= 0` means the type is a
            penalty that is never positive, so a correct Q-value of it is never positive.
        description: what it rewards, in a person's words.
    """

    name: str
    colour: str
    low: float
    high: float
    description: str = ""

    def __post_init__(self):
        if not self.low <= self.high:
            raise ValueError(f"reward type {self.name!r}: low {self.low} above high {self.high}")

    @property
    def never_positive(self) -> bool:
        return self.high <= 0.0

    @property
    def never_negative(self) -> bool:
        return self.low >= 0.0


@dataclass(frozen=True)
class Series:
    """A physical quantity of the readout that reports draw over time.

    key: the key in the physical readout (e.g. "theta_deg"); label and unit for axes;
    reward_type: the reward type that watches it (its line takes that type's colour), or None;
    follows: for a reference, the key of the series it is a reference for (drawn over it).
    """

    key: str
    label: str
    unit: str
    reward_type: str | None = None
    follows: str | None = None


@dataclass(frozen=True)
class Limit:
    """A limit a reward type watches, drawn as a line on its series.

    key: a name with its unit (e.g. "n_min_g"); series: the Series key it applies to;
    value in the series' unit; label in a person's words; reward_type as for Series.
    """

    key: str
    series: str
    value: float
    label: str
    reward_type: str | None = None


@dataclass(frozen=True)
class Bound:
    """One bound of an environment's envelope: where its model is trusted, on a readout key.

    key: the key in the physical readout (e.g. "alpha_deg"); low, high: the closed range of
    values inside the envelope, in the readout's unit; unit and label for people (label says
    what the bound is and why, e.g. "angle of attack within 5 deg of trim (linear lift)").
    A readout value outside [low, high], or not finite, is outside the envelope.
    """

    key: str
    low: float
    high: float
    unit: str = ""
    label: str = ""

    def __post_init__(self):
        if not (np.isfinite(self.low) and np.isfinite(self.high) and self.low < self.high):
            raise ValueError(
                f"envelope bound {self.key!r}: need finite low < high, got {self.low}, {self.high}"
            )


@dataclass(frozen=True)
class ContinuousAction:
    """A continuous action space: a float vector, one entry per name, each in [low, high].

    names: one per dimension with its meaning (e.g. "elevator rate"); low, high: the bounds of
    each, in `unit` (e.g. "deg/s"). An agent that acts on it gives action vectors [..., dim].
    """

    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    unit: str = ""

    def __post_init__(self):
        if not self.names:
            raise ValueError("a continuous action needs at least one dimension")
        if not len(self.low) == len(self.high) == len(self.names):
            raise ValueError(
                f"continuous action: one low and one high per name ({len(self.names)}), got "
                f"{len(self.low)} and {len(self.high)}"
            )
        for name, lo, hi in zip(self.names, self.low, self.high, strict=True):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(
                    f"continuous action {name!r}: need finite low < high, got {lo}, {hi}"
                )

    @property
    def dim(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class EnvSpec:
    """Everything a caller needs to know about an environment, without running it.

    Attributes:
        name: the registry name (`xrlflight.envs.registry`), e.g. "citation".
        title: one line for people, e.g. "pitch tracking on the Cessna Citation 500".
        action_names: one display name per discrete action, with its unit (e.g. "+0.1 deg");
            () for an environment whose actions are continuous only.
        action_values: the physical value of each action (e.g. the elevator increment) or None.
        action_unit: the unit of action_values, e.g. "deg".
        obs_names: one name per observation component.
        reward_types: in reward-vector order.
        max_steps: the episode time limit in agent steps.
        fixed_length: True when no episode ends before the time limit (no terminal state).
        dt_s: the agent step in seconds, or None for an environment without time.
        series, limits: what reports draw (see Series, Limit).
        state_keys: the readout keys an explanation reports about a decision's state.
        references: True when the environment flies reference profiles (a flight is chosen by
            naming one; see `xrlflight.envs.registry.with_reference`).
        control_key: the readout key of the quantity the actions move (e.g. "delta_e_deg", the
            elevator that each action increments), for control-effort figures; None if none.
        envelope: the bounds on readout keys inside which the environment's model is trusted
            (see Bound); () when it declares none. Leaving it changes nothing by itself unless
            the environment is configured to terminate there.
        max_batch: the most states one vectorised step should hold (an environment that
            keeps live simulators on the host keeps this many; a larger batch re-simulates
            its states every step); None: no limit. Batched rollouts (verification) split
            into batches of at most this size.
        obs_range: the closed range (low, high) every observation component lies in (the
            Gymnasium observation space); (-1, 1) for observations normalised onto it.
        continuous_action: the continuous action space (see ContinuousAction), or None for an
            environment with discrete actions only; an environment may offer both.
        aircraft: the aircraft model flown, for people (e.g. "Cessna Citation 500 (linear
            model)"); every output about a flight names it; "" for an environment without one.
    """

    name: str
    title: str
    action_names: tuple[str, ...]
    obs_names: tuple[str, ...]
    reward_types: tuple[RewardType, ...]
    max_steps: int
    fixed_length: bool
    dt_s: float | None = None
    action_values: tuple[float, ...] | None = None
    action_unit: str | None = None
    series: tuple[Series, ...] = ()
    limits: tuple[Limit, ...] = ()
    state_keys: tuple[str, ...] = ()
    references: bool = False
    control_key: str | None = None
    envelope: tuple[Bound, ...] = ()
    max_batch: int | None = None
    continuous_action: ContinuousAction | None = None
    aircraft: str = ""
    obs_range: tuple[float, float] = (-1.0, 1.0)

    def __post_init__(self):
        if len(self.action_names) < 2 and not (self.continuous_action and not self.action_names):
            raise ValueError(f"{self.name}: need at least two actions (or continuous ones only)")
        if not self.reward_types:
            raise ValueError(f"{self.name}: need at least one reward type")
        names = self.reward_names
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: reward type names must differ, got {names}")
        if self.action_values is not None and len(self.action_values) != len(self.action_names):
            raise ValueError(f"{self.name}: one action value per action name")
        known = set(names)
        keys = {s.key for s in self.series}
        for s in self.series:
            if s.follows is not None and (s.follows not in keys or s.follows == s.key):
                raise ValueError(f"{self.name}: series {s.key} follows unknown {s.follows!r}")
        for item in (*self.series, *self.limits):
            if item.reward_type is not None and item.reward_type not in known:
                raise ValueError(f"{self.name}: {item.key} names unknown reward type")
        if self.max_steps < 1:
            raise ValueError(f"{self.name}: max_steps must be at least 1")
        if self.max_batch is not None and self.max_batch < 1:
            raise ValueError(f"{self.name}: max_batch must be at least 1 (or None)")
        if not self.obs_range[0] < self.obs_range[1]:
            raise ValueError(f"{self.name}: obs_range needs low < high, got {self.obs_range}")

    @property
    def num_actions(self) -> int:
        """The number of discrete actions (0 for continuous actions only)."""
        return len(self.action_names)

    @property
    def discrete(self) -> bool:
        return bool(self.action_names)

    @property
    def obs_dim(self) -> int:
        return len(self.obs_names)

    @property
    def reward_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.reward_types)

    @property
    def num_rewards(self) -> int:
        return len(self.reward_types)

    @property
    def reward_ranges(self) -> tuple[tuple[float, float], ...]:
        """(low, high) of each reward type's per-step reward."""
        return tuple((r.low, r.high) for r in self.reward_types)

    @property
    def reward_colours(self) -> tuple[str, ...]:
        return tuple(r.colour for r in self.reward_types)

    def reward_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low [C], high [C]) float32: the per-step range of each reward type."""
        low = np.array([r.low for r in self.reward_types], np.float32)
        high = np.array([r.high for r in self.reward_types], np.float32)
        return low, high

    def reward_type(self, name: str) -> RewardType:
        for r in self.reward_types:
            if r.name == name:
                return r
        raise KeyError(f"{self.name} has no reward type {name!r}; it has {self.reward_names}")

    def colour_of(self, reward_type: str | None, default: str) -> str:
        """The colour of a reward type (default when None or unknown)."""
        for r in self.reward_types:
            if r.name == reward_type:
                return r.colour
        return default

    def limit_values(self) -> dict[str, float]:
        """{limit key: value}, in the spec's order (the `limits` of an explain report)."""
        return {lim.key: float(lim.value) for lim in self.limits}

    def to_dict(self) -> dict:
        d = asdict(self)
        d["reward_types"] = [asdict(r) for r in self.reward_types]
        return d
