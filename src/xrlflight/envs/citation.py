"""The Cessna Citation 500 as an aircraft of the pitch task: its linear model and its envelope.

The task itself (actions, observation, rewards, references, reset and step) is
`pitch_task`'s, on the linear aircraft of `linear_aircraft` with the Citation's matrices and
trim (`citation_model`, thesis Table 4.1); the task's names are re-exported here, as they
were before the task was written apart from the aircraft. The Citation's own configuration
adds its RK4 substeps, the optional end outside its envelope and the robustness cases
(`citation_disturbances`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import jax
import numpy as np

from xrlflight.common.checks import check_number
from xrlflight.envs import citation_disturbances as disturbances
from xrlflight.envs import citation_model as model
from xrlflight.envs import linear_aircraft, pitch_gym, pitch_task
from xrlflight.envs.citation_continuations import make_continuations
from xrlflight.envs.citation_rewards import (  # noqa: F401
    REWARD_SHAPES,
    RewardConfig,
    RewardParams,
    altitude_text,
    check_reward_config,
    load_text,
    reward_vector,
)
from xrlflight.envs.core import EnvEntry, FunctionalEnv
from xrlflight.envs.pitch_task import (  # noqa: F401 the task's names, as they were here
    ACTION_DELTAS_DEG,
    OBS_NAMES,
    OBSERVATIONS,
    PREVIEW_STEP_SCALE_DEG,
    REWARD_COLOURS,
    REWARD_KEYS,
    REWARD_NAMES,
    ObservationBounds,
    PitchParams,
    PitchState,
    PitchTaskConfig,
    action_names,
    batched_reset,
    batched_step,
    check_task,
    decode_observation,
    envelope_violations,
    flight_plan,
    flight_plan_names,
    observe,
    physical,
    reset,
    reset_to_profile,
    step,
    theta_ref_at,
)
from xrlflight.envs.references import ReferenceProfile
from xrlflight.envs.spec import EnvSpec

ACTION_NAMES = ("-0.1 deg", "0 deg", "+0.1 deg")
AIRCRAFT_NAME = "Cessna Citation 500 (linear longitudinal model)"
_T = model.TRIM
# The envelope (ours; docs/model-and-environment.md): where the linear model is trusted, on
# absolute readout values. The first three keep the terms the linearisation drops small: sin
# and cos of the pitch deviation (1 - cos 15 deg = 3.4%; the same 15 deg bounds theta_ref),
# the lift curve below the stall (3.2 + 5 = 8.2 deg), dynamic pressure ~ V^2 ((dV/V)^2 <= 4%).
# Altitude: ISA density within about 10% of trim. Load factor: the least limit manoeuvring loads
# FAR 25.337 allows a transport airframe (+2.5 g, -1 g); beyond them it is not the same aircraft.
ENVELOPE = linear_aircraft.linear_envelope(
    {"theta_deg": _T.theta_deg, "alpha_deg": _T.alpha_deg, "V_m_s": _T.V_m_s, "h_m": _T.h_m})
ENVELOPE_KEYS = tuple(b.key for b in ENVELOPE)


@dataclass(frozen=True)
class CitationConfig(PitchTaskConfig):
    """The pitch task (`pitch_task.PitchTaskConfig`: step, actions, elevator travel,
    observation, rewards, references) on the Citation 500, plus what is the Citation's own:
    its RK4 substeps, whether leaving ENVELOPE ends an episode, and the robustness cases."""

    substeps: int = 5  # RK4 substeps per agent step (100 Hz)
    # End an episode (terminated, no bootstrap) at the first state outside ENVELOPE. The thesis
    # task has no terminal state (False): leaving the envelope is then only reported.
    terminate_outside_envelope: bool = False
    # Robustness cases (citation_disturbances; docs/robustness.md): the defaults change nothing.
    perturbations: disturbances.Perturbations = field(default_factory=disturbances.Perturbations)
    # Training in turbulence (docs/robustness.md): above 0, the training loop flies vertical
    # Dryden turbulence whose sigma (m/s) each episode draws uniformly in [0, this]; every
    # flight of the trained agent flies `perturbations` (the calm aircraft by default; a
    # robustness case's gust there is the flight's air, this one the training's).
    training_turbulence_sigma_m_s: float = 0.0
    # The share of training episodes flown in that turbulence (the others in calm air).
    training_turbulent_episode_share: float = 1.0

    def __post_init__(self):
        super().__post_init__()
        low, high, _ = disturbances.PERTURBATION_RANGES["turbulence_sigma_m_s"]
        check_number("training_turbulence_sigma_m_s", self.training_turbulence_sigma_m_s,
                     low=low, high=high)
        low, high, low_open = disturbances.PERTURBATION_RANGES["turbulent_episode_share"]
        check_number("training_turbulent_episode_share", self.training_turbulent_episode_share,
                     low=low, high=high, low_open=low_open)
        if self.training_turbulent_episode_share != 1.0 and self.training_turbulence_sigma_m_s == 0:
            raise ValueError("training_turbulent_episode_share is the share of training episodes "
                             "in turbulence: it needs training_turbulence_sigma_m_s above 0")


CitationParams = PitchParams  # the Citation's parameters are the task's on a linear aircraft
CitationState = PitchState


def make_params(
    config: CitationConfig | None = None,
    reference: str | ReferenceProfile | list | None = None,
) -> PitchParams:
    """Build the core's parameters from a configuration (and a reference other than its own)."""
    config = config or CitationConfig()
    _check_config(config)
    a_mat, b_mat, d_mat = disturbances.perturbed_matrices(config.perturbations)
    return linear_aircraft.make_params(
        config, a_mat, b_mat, model.C, d_mat[:, 0], model.TRIM.output_offsets(),
        float(np.deg2rad(model.TRIM.delta_e_deg)), ENVELOPE, substeps=config.substeps,
        perturbations=config.perturbations, reference=reference,
        terminate_outside_envelope=config.terminate_outside_envelope,
    )


def training_config(config: CitationConfig) -> CitationConfig:
    """What the training loop flies: `config`, in drawn Dryden turbulence where
    `training_turbulence_sigma_m_s` is above 0, in `training_turbulent_episode_share` of the
    episodes (in place of any gust of its `perturbations`; their other settings unchanged)."""
    sigma = config.training_turbulence_sigma_m_s
    if sigma == 0.0:
        return config
    turbulence = dataclasses.replace(
        config.perturbations, gust="dryden", turbulence_sigma_m_s=sigma,
        turbulence_sigma_drawn=True,
        turbulent_episode_share=config.training_turbulent_episode_share)
    return dataclasses.replace(config, perturbations=turbulence, training_turbulence_sigma_m_s=0.0,
                               training_turbulent_episode_share=1.0)


def _check_config(config: CitationConfig) -> None:
    if config.substeps < 1:
        raise ValueError("need dt_s > 0, substeps >= 1 and episode_s >= dt_s")
    check_task(config)
    if not isinstance(config.terminate_outside_envelope, bool | np.bool_):
        raise ValueError(
            "terminate_outside_envelope must be true or false, got "
            f"{config.terminate_outside_envelope!r}"
        )


def outputs(x: jax.Array, delta_e_rad: jax.Array, params: PitchParams) -> jax.Array:
    """Absolute outputs y = y_trim + C x + D u: [q rad/s, V m/s, alpha, theta, h m, n g, gamma]."""
    return params.y_trim + params.aircraft.c @ x + params.aircraft.d * delta_e_rad


def make_spec(config: CitationConfig | None = None) -> EnvSpec:
    """The pitch task's spec on the Citation; the reward ranges follow from its RewardConfig."""
    config = config or CitationConfig()
    return pitch_task.make_spec(
        config, name="citation",
        title="pitch tracking on the Cessna Citation 500 (linear longitudinal model)",
        envelope=ENVELOPE, fixed_length=not config.terminate_outside_envelope,
        aircraft=AIRCRAFT_NAME,
    )


def make_citation_env(
    config: CitationConfig | None = None, reference: str | ReferenceProfile | list | None = None
) -> FunctionalEnv:
    """The pitch task as a FunctionalEnv bundle (reference: default the config's own)."""
    config = pitch_task.with_reference(config or CitationConfig(), reference)
    return FunctionalEnv(
        spec=make_spec(config),
        reset=reset,
        step=step,
        physical=physical,
        params=make_params(config),
        config=config,
        sensed=decode_observation,
    )


ENTRY = EnvEntry(
    name="citation",
    config_cls=CitationConfig,
    make=make_citation_env,
    spec=make_spec,
    reference_field="reference",
    continuations=make_continuations,
    training_config=training_config,
    # Gymnasium: the profile option (a key drawn only for random disturbances), the state check.
    gym=pitch_gym.pitch_face(
        profile=pitch_gym.profile_reset(
            reset_to_profile, needs_key=lambda params: params.aircraft.disturbance.random),
        check_state=pitch_gym.check_linear_state),
)
