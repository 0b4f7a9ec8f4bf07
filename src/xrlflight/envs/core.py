"""The functional environment interface every compiled loop flies on.

An environment is a bundle of pure functions over frozen, pytree-registered dataclasses, in
the manner of Gymnax:

    state, obs = reset(key, params)
    state, obs, reward, terminated, truncated = step(key, state, action, params)
    readout = physical(state, params)        # what a person reads, a dict of scalars

`reward` is a float32 vector with one entry per reward type (the MO-Gymnasium convention).
`terminated` marks a true end (no bootstrap); `truncated` marks a time limit (bootstrap).
Neither function resets automatically: the caller decides what happens at an end. What the
environment is (actions, reward types, limits, length) is its `spec`, read by every caller.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax

from xrlflight.common.checks import as_given, check_number
from xrlflight.envs.gym_face import GymFace
from xrlflight.envs.spec import EnvSpec

ResetFn = Callable[[jax.Array, Any], tuple[Any, jax.Array]]
StepFn = Callable[
    [jax.Array, Any, jax.Array, Any], tuple[Any, jax.Array, jax.Array, jax.Array, jax.Array]
]
PhysicalFn = Callable[[Any, Any], dict[str, jax.Array]]
SensedFn = Callable[[jax.Array, Any], dict[str, jax.Array]]


@dataclass(frozen=True)
class FunctionalEnv:
    """A functional environment: its spec, its pure functions and its parameters.

    A pytree whose one data field is `params`: the spec and the functions are static (part of
    the tree's structure, so they must be hashable), and `config` stays on the host (None
    inside compiled code). An environment is therefore an ordinary argument of a compiled
    function: one compilation serves every parameter set of one spec and set of functions,
    environments of one structure stack (`tree_map(lambda *x: np.stack(x), *envs)`) and
    `vmap` over their parameters.

    Attributes:
        spec: what the environment is (`xrlflight.envs.spec.EnvSpec`).
        reset: `reset(key, params) -> (state, obs)`.
        step: `step(key, state, action, params) -> (state, obs, reward[C], terminated, truncated)`.
        physical: `physical(state, params) -> {name: scalar}`, the readout a person reads.
        params: the environment parameters passed to the functions (a pytree).
        config: the configuration the environment was made from.
        sensed: optional `sensed(obs, params) -> {name: value}`, what an observation says in
            readout units (for controllers that read the agent's own sensors); None if the
            environment offers no such reading.
    """

    spec: EnvSpec
    reset: ResetFn
    step: StepFn
    physical: PhysicalFn
    params: Any
    config: Any = None
    sensed: SensedFn | None = None

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def obs_dim(self) -> int:
        return self.spec.obs_dim

    @property
    def num_actions(self) -> int:
        return self.spec.num_actions

    @property
    def reward_names(self) -> tuple[str, ...]:
        return self.spec.reward_names

    @property
    def num_rewards(self) -> int:
        return self.spec.num_rewards

    @property
    def max_steps(self) -> int:
        return self.spec.max_steps


def _flatten(env: FunctionalEnv):
    static = (env.spec, env.reset, env.step, env.physical, env.sensed)
    return ((jax.tree_util.GetAttrKey("params"), env.params),), static


def _unflatten(static: tuple, children) -> FunctionalEnv:
    spec, reset, step, physical, sensed = static
    return FunctionalEnv(spec, reset, step, physical, params=children[0], sensed=sensed)


# The configuration is left out of the tree: it need not be hashable, and environments made
# from different configurations with one spec share a compilation.
jax.tree_util.register_pytree_with_keys(FunctionalEnv, _flatten, _unflatten)


@dataclass(frozen=True)
class EnvEntry:
    """How to build one environment.

    Attributes:
        name: the registry name, e.g. "citation" (what `TrainConfig.env` holds).
        config_cls: the environment's configuration dataclass (defaults: the thesis task).
        make: `make(config) -> FunctionalEnv`.
        spec: `spec(config) -> EnvSpec`, cheap and free of file reads.
        reference_field: the config field that names the reference profiles to fly, for
            environments whose spec says `references=True`; None otherwise.
        continuations: for an environment whose observation does not determine its future
            (a reference ahead of the preview), `continuations(training_config)` gives
            `fn(env, states, k, seed)`: k futures of each decision's state that the agent
            trained with `training_config` cannot tell apart (e.g.
            `xrlflight.envs.citation_continuations`); None: the future is determined (the
            expected value of a flight is its realised value).
        gym: what its Gymnasium face adds to the generic wrapper (`xrlflight.envs.gym`):
            reset options, state checks, end reasons, extra info, text rendering
            (`gym_face.GymFace`); None: nothing.
        training_config: `training_config(config) -> config`, what the training loop flies
            (e.g. a family of turbulence intensities, `CitationConfig.
            training_turbulence_sigma_m_s`); every flight of the trained agent (evaluate,
            verify, explain, robustness) flies `config` itself. None: the same.
    """

    name: str
    config_cls: type
    make: Callable[[Any], FunctionalEnv]
    spec: Callable[[Any], EnvSpec]
    reference_field: str | None = None
    continuations: Callable[[Any], Callable] | None = None
    gym: GymFace | None = None
    training_config: Callable[[Any], Any] | None = None


# An episode is compiled and stored step by step: beyond this many steps a configuration is
# a slip (dt_s = 1e-9 would ask for hundreds of GiB), not a task.
MAX_EPISODE_STEPS = 100_000
MAX_SUBSTEPS = 1000


def check_task_numbers(config) -> None:
    """ValueError naming the setting (and the value as given) unless a pitch task's step,
    episode, actions and elevator travel are finite and its episode has at most
    MAX_EPISODE_STEPS steps; checked when a configuration is made, before any array is."""
    check_number("dt_s", config.dt_s, low=0.0, low_open=True)
    check_number("episode_s", config.episode_s, low=0.0, low_open=True)
    if getattr(config, "substeps", None) is not None:
        check_number("substeps", config.substeps, low=1, high=MAX_SUBSTEPS, integer=True)
    for name in ("action_deltas_deg", "elevator_limits_deg"):
        for i, v in enumerate(getattr(config, name)):
            check_number(f"{name}[{i}]", v)
    check_number("fine_error_deg", getattr(config, "fine_error_deg", 0.0), low=0.0)
    steps = config.episode_s / config.dt_s
    if steps > MAX_EPISODE_STEPS:
        raise ValueError(
            f"episode_s / dt_s = {as_given(config.episode_s)} / {as_given(config.dt_s)} is "
            f"{steps:,.0f} steps; an episode has at most {MAX_EPISODE_STEPS:,} (make dt_s "
            "larger or episode_s shorter)"
        )


def checked_options(options, known: tuple[str, ...] = ()) -> dict:
    """A Gymnasium `reset(options=...)`: None or a dict of the `known` keys only (a misspelt
    key or a non-dict is refused, never ignored)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError(f"reset(options=...) must be a dict or None, got {type(options).__name__}")
    unknown = [k for k in options if k not in known]
    if unknown:
        raise ValueError(f"reset(options=...): unknown option {unknown[0]!r} (known: "
                         f"{', '.join(map(repr, known)) or 'none'})")
    return options


def checked_config(config, cls: type):
    """A Gymnasium environment's `config=`: None (the defaults), an instance of `cls`, or a
    dict of its settings (checked as a configuration file's table, errors naming the key)."""
    if config is None:
        return cls()
    if isinstance(config, cls):
        return config
    if isinstance(config, dict):
        from xrlflight.common import config_io

        return config_io.from_dict(cls, config, prefix="config.")
    raise TypeError(f"config must be a {cls.__name__} or a dict of its settings, got "
                    f"{type(config).__name__}")
