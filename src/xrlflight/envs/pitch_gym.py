"""The pitch task's Gymnasium extras (a `gym_face.GymFace`), shared by its aircraft.

`pitch_face` gives a pitch environment `reset(options={"profile": i})` (start on reference
profile i, `profile_reset` over the task's `reset_to_profile`), an end reason and the "ansi"
line; an aircraft adds its own state check (`check_linear_state` for a linear model), end
reasons and info. It imports no task module, so the task modules can name it in their entries.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from xrlflight.envs import citation_model as model
from xrlflight.envs.gym_face import GymFace, ResetOption, StateError, profile_option

ENVELOPE_END = "terminated outside the model's envelope"


def citation_line(p: dict | None) -> str | None:
    """One line of a pitch readout (None before the first reset)."""
    if p is None:
        return None
    return (
        f"t={p['t_s']:5.2f}s theta={p['theta_deg']:6.2f} (ref {p['theta_ref_deg']:6.2f}) deg "
        f"q={p['q_deg_s']:6.2f} deg/s n={p['n_g']:5.3f} g h={p['h_m']:7.1f} m "
        f"de={p['delta_e_deg']:6.2f} deg"
    )


def jsbsim_line(p: dict | None) -> str | None:
    """The shorter line of a JSBSim aircraft's readout (None before the first reset)."""
    if p is None:
        return None
    return (f"t={p['t_s']:5.2f}s theta={p['theta_deg']:6.2f} (ref "
            f"{p['theta_ref_deg']:6.2f}) deg n={p['n_g']:5.3f} g h={p['h_m']:7.1f} m")


def profile_reset(
    reset_to_profile: Callable,
    count: Callable = lambda params: params.theta_ref_rad.shape[0],
    needs_key: Callable = lambda params: False,
) -> ResetOption:
    """The "profile" reset option: reset_to_profile(i, params, key or None) over the task's
    reference tables (count: how many profiles the params hold; needs_key: whether an
    episode draws random numbers, its disturbances)."""
    return profile_option(reset_to_profile, count, needs_key)


def pitch_face(*, profile: ResetOption, check_state=None,
               end_reason: Callable = lambda state: ENVELOPE_END, extra_info=None,
               render: Callable = citation_line) -> GymFace:
    """A pitch environment's face: the profile option and the aircraft's own check, end
    reason (default: the envelope's, for `terminate_outside_envelope`), info and line."""
    return GymFace(reset_options=(profile,), check_state=check_state, end_reason=end_reason,
                   extra_info=extra_info, render_ansi=render)


def check_linear_state(state, when: str = "") -> None:
    """Raise StateError naming the components if a linear aircraft's state (`plant.x`, the
    elevator) holds NaN or infinity."""
    x = np.asarray(state.plant.x)
    bad = [n for n, v in zip(model.STATE_NAMES, x, strict=True) if not np.isfinite(v)]
    if not np.isfinite(np.asarray(state.delta_e_rad)):
        bad.append("delta_e")
    if bad:
        where = f" {when}" if when else ""
        raise StateError(f"non-finite aircraft state{where} in {', '.join(bad)}: x = {x.tolist()}")
