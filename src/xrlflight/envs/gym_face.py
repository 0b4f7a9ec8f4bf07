"""What an environment adds to its Gymnasium face, as data (`EnvEntry.gym`).

The one Gymnasium wrapper (`xrlflight.envs.gym`) reads an environment's spec and functions;
what it cannot read from them is given here, by the environment's own module: reset options
(a reference profile to start on), a check of the state before and after each step, why an
episode was terminated, extra `info` entries and the "ansi" text. Every field is optional.
This module imports neither Gymnasium nor an environment, so every environment module can
use it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

# start(params, value, draw_key) -> (state, obs): draw_key() gives a fresh JAX key from the
# wrapper's generator; call it only where a key is needed (each call moves the generator on).
StartFn = Callable[[Any, Any, Callable[[], Any]], tuple[Any, Any]]


class StateError(ValueError):
    """The simulation reached a NaN or infinite state."""


@dataclass(frozen=True)
class ResetOption:
    """One key of `reset(options={name: value})`: `start` begins the episode from `value`."""

    name: str
    start: StartFn


@dataclass(frozen=True)
class GymFace:
    """An environment's Gymnasium extras (all optional).

    Attributes:
        reset_options: the keys `reset(options=...)` takes (any other key is refused).
        check_state: `check_state(state, when)` raises StateError for a state that must not be
            stepped or returned (`when`: "" before a step, "after the step").
        end_reason: `end_reason(state) -> str`, why an episode was terminated, in words.
        extra_info: `extra_info(state, readout) -> dict`, entries added to (or replacing
            those of) the readout in `info`.
        render_ansi: `render_ansi(readout or None) -> str or None`: the "ansi" text (None
            before the first reset); None here: a line of the spec's state keys.
        render_fps: frames per second for Gymnasium's metadata (default: 1 / spec.dt_s).
        close: `close(env)` gives up what the environment holds (a simulator).
    """

    reset_options: tuple[ResetOption, ...] = ()
    check_state: Callable[[Any, str], None] | None = None
    end_reason: Callable[[Any], str] | None = None
    extra_info: Callable[[Any, dict], dict] | None = None
    render_ansi: Callable[[dict | None], str | None] | None = None
    render_fps: float | None = None
    close: Callable[[Any], None] | None = None


def profile_index(value) -> int:
    """A profile index from `reset(options={"profile": ...})`: an integer, not a bool, a float
    or a string (1.7 or "1" is refused rather than read as 1)."""
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iu":
        value = value.item()
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ValueError(
            f"options['profile'] must be an integer profile index, got {value!r} "
            f"({type(value).__name__})"
        )
    return int(value)


def profile_option(
    reset_to_profile: Callable[[Any, Any, Any], tuple[Any, Any]],
    count: Callable[[Any], int],
    needs_key: Callable[[Any], bool] = lambda params: False,
) -> ResetOption:
    """`reset(options={"profile": i})`: start on reference profile i of the params.

    reset_to_profile(i, params, key or None) -> (state, obs); count(params): the profiles;
    needs_key(params): draw a key for the episode (its disturbances), else pass None (so the
    generator, and the profiles later resets draw, stay as they were)."""
    compiled = jax.jit(reset_to_profile)

    def start(params, value, draw_key):
        i = profile_index(value)
        n = int(count(params))
        if not 0 <= i < n:
            raise ValueError(f"profile index {i} out of range [0, {n})")
        return compiled(i, params, draw_key() if needs_key(params) else None)

    return ResetOption("profile", start)
