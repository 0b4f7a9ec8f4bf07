"""The training configuration: one typed dataclass, presets, and the environment it names."""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from typing import Any

from xrlflight.agents.drdqn import AgentConfig
from xrlflight.agents.drdqn.manoeuvres import ManoeuvreConfig
from xrlflight.agents.sacd import SACDConfig
from xrlflight.common.config_io import ConfigError, from_dict
from xrlflight.envs import citation_model, registry
from xrlflight.envs.citation import CitationConfig, RewardConfig
from xrlflight.envs.citation_disturbances import milspec_sigma_w_m_s
from xrlflight.envs.cliffworld import CliffWorldConfig
from xrlflight.envs.core import FunctionalEnv
from xrlflight.envs.pitch_task import on_aircraft
from xrlflight.envs.spec import EnvSpec

SEED_LIMIT = 2**31  # seeds are integers 0 <= seed < SEED_LIMIT (one 32-bit signed key word)


def check_seed(seed, name: str = "seed") -> None:
    """ConfigError unless 0 <= seed < SEED_LIMIT (an integer)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:
        raise ConfigError(
            f"{name} must be an integer with 0 <= {name} < 2**31 ({SEED_LIMIT}), got {seed!r}"
        )


# Up-front bounds on what a configuration asks the machine for (a typo such as
# hidden = [100000, 100000] would otherwise run out of memory, or never finish, mid-run).
MAX_NETWORK_PARAMETERS = 20_000_000  # all heads together; the optimiser keeps 3 more copies
MAX_BUFFER_BYTES = 16 * 2**30  # the replay buffer's float32 rows


def network_parameters(agent: AgentConfig, spec: EnvSpec) -> int:
    """Weights and biases of the agent's networks (one head per reward type if decomposed)."""
    sizes = (len(spec.obs_names), *agent.hidden, len(spec.action_names))
    heads = len(spec.reward_types) if agent.decomposed else 1
    return heads * sum((a + 1) * b for a, b in itertools.pairwise(sizes))


def check_sizes(agent: AgentConfig, spec: EnvSpec) -> None:
    """ConfigError naming the setting when the networks or the replay buffer would be larger
    than the bounds above (estimated before anything is built)."""
    n = network_parameters(agent, spec)
    if n > MAX_NETWORK_PARAMETERS:
        raise ConfigError(
            f"agent.hidden {list(agent.hidden)}: the networks would hold {n:,} parameters, "
            f"more than the {MAX_NETWORK_PARAMETERS:,} allowed; give smaller layers"
        )
    row = 2 * len(spec.obs_names) + len(spec.reward_types) + 4  # obs, next obs, rewards, ...
    need = agent.buffer_size * row * 4
    if need > MAX_BUFFER_BYTES:
        raise ConfigError(
            f"agent.buffer_size {agent.buffer_size}: the replay buffer would take about "
            f"{need / 2**30:,.0f} GiB, more than the {MAX_BUFFER_BYTES // 2**30} GiB allowed; "
            "give a smaller buffer"
        )


# The trainer counts a run's environment steps in 32 bits (agents.trainer's global_step).
STEP_LIMIT = 2**31


def check_steps(episodes: int, spec: EnvSpec) -> None:
    """ConfigError naming `episodes` when a run of that many full-length episodes could count
    more steps than the trainer's step counter holds (it would wrap, silently)."""
    if episodes * spec.max_steps >= STEP_LIMIT:
        most = (STEP_LIMIT - 1) // spec.max_steps
        raise ConfigError(
            f"episodes {episodes}: up to {episodes * spec.max_steps:,} environment steps, more "
            f"than the trainer counts (below 2**31); give at most {most:,} episodes of "
            f"{spec.max_steps} steps"
        )


@dataclass(frozen=True)
class TrainConfig:
    """A whole training run. Written beside its results as config.toml.

    `env` is a registry name (`xrlflight.envs.registry.names()`); `env_config` is that
    environment's own configuration dataclass (None: its defaults; in a file, its table of
    settings, checked against that class).
    """

    env: str = "citation"
    env_config: Any = None
    episodes: int = 7000
    seed: int = 0
    agent: AgentConfig = field(default_factory=AgentConfig)
    chunk_episodes: int = 10  # episodes per compiled call (progress/log granularity)
    checkpoint_every_episodes: int = 250  # rounded up to a multiple of chunk_episodes
    moving_average_episodes: int = 100  # window of the logged moving average
    # Start from a trained agent's weights instead of the seed's random ones (a shipped
    # agent's name, an agent file or its run folder; runs/warm_start.py), and that file's
    # sha256 (filled in when the run starts). "": a random start.
    init_agent: str = ""
    init_agent_sha256: str = ""

    def __post_init__(self):
        try:
            entry = registry.entry(self.env)
        except ValueError as err:
            raise ConfigError(f"env: {err}") from None
        ec = self.env_config
        if ec is None:
            ec = entry.config_cls()
        elif isinstance(ec, dict):
            ec = from_dict(entry.config_cls, ec, prefix="env_config.")
        elif not isinstance(ec, entry.config_cls):
            raise ConfigError(
                f"env_config: environment {self.env!r} takes a {entry.config_cls.__name__}, "
                f"got {type(ec).__name__}"
            )
        object.__setattr__(self, "env_config", ec)
        check_seed(self.seed)
        for name in (
            "episodes",
            "chunk_episodes",
            "checkpoint_every_episodes",
            "moving_average_episodes",
        ):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1, got {getattr(self, name)}")
        check_sizes(self.agent, self.spec)
        check_steps(self.episodes, self.spec)

    @classmethod
    def migrate_config_dict(cls, data: dict) -> dict:
        """Configurations of version 0.1 kept the environment's settings under its name
        (`[citation]`) and the reference at the top level; read them as `env_config`."""
        env = data.get("env", "citation")
        if "env_config" in data or not ({"reference", env} & set(data)):
            return data
        data = dict(data)
        env_config = dict(data.pop(env, None) or {})
        reference = data.pop("reference", None)
        field_name = registry.entry(env).reference_field if env in registry.names() else None
        if reference is not None and field_name is not None:
            env_config.setdefault(field_name, reference)
        # Other environments' tables (every 0.1 file had [citation]) described nothing.
        for other in registry.names():
            data.pop(other, None)
        data["env_config"] = env_config
        return data

    @property
    def checkpoint_every(self) -> int:
        c = self.chunk_episodes
        return max(c, -(-self.checkpoint_every_episodes // c) * c)

    @property
    def spec(self) -> EnvSpec:
        """The spec of the environment this run trains on (no files read)."""
        return registry.env_spec(self.env, self.env_config)

    def replace(self, **changes) -> TrainConfig:
        return dataclasses.replace(self, **changes)


def make_env(cfg: TrainConfig) -> FunctionalEnv:
    """The environment the run trains on (`registry.make_training_env`)."""
    return registry.make_training_env(cfg.env, cfg.env_config)


def _cliffworld(method: str) -> TrainConfig:
    # Thesis section 3.2 / SPEC section 6.
    agent = AgentConfig(
        method=method,
        hidden=(),
        init_std=None,
        learning_rate=0.01,
        gamma=0.99,
        buffer_size=100_000,
        batch_size=64,
        target_update_steps=100,
        epsilon_start=0.9,
        epsilon_end=0.1,
        epsilon_decay_episodes=1250,
        learning_starts=64,
    )
    return TrainConfig(
        env="cliffworld",
        env_config=CliffWorldConfig(),
        episodes=2000,
        agent=agent,
        chunk_episodes=25,
        checkpoint_every_episodes=250,
        moving_average_episodes=150,
    )


# The elevator-activity weight of the activity autopilot (docs/manoeuvres.md, "a policy that
# holds"): an increment (2 deg/s for one step) costs 0.004, what 0.12 deg of theta error costs
# a step, so working the elevator for 1 s costs about the median true gain of doing so (0.09).
ACTIVITY_PER_DEG_S = 0.002


def _autopilot(method: str = "drdqn", activity_per_deg_s: float = 0.0) -> TrainConfig:
    # An autopilot for any reference of the family (docs/autopilot.md): trained on the random
    # reference family, observing its flight plan, with rewards whose types mean what their
    # names say (gradual, no x10 above 1915 m), decomposed Double DQN and sign-bounded heads;
    # with activity_per_deg_s > 0 a fourth type prices the elevator's work.
    env_config = CitationConfig(
        reference="family",
        observation="tracking",
        reward=RewardConfig(shape="gradual", magnification=1.0,
                            activity_per_deg_s=activity_per_deg_s),
    )
    agent = AgentConfig(
        method=method,
        learning_rate=1e-4,
        double_q=True,
        bounded_heads=True,
        epsilon_start=0.5,
        epsilon_end=0.05,
        epsilon_decay_episodes=900,
    )
    return TrainConfig(env="citation", env_config=env_config, episodes=6000, agent=agent)


def _activity_finetune() -> TrainConfig:
    # The autopilot continued with the activity type added (`--init-from autopilot`: its three
    # networks, a fresh one for the new type; runs/warm_start.py): the policy learns what its
    # increments cost from the policy it was, at a tenth of the scratch run's steps.
    base = _autopilot(activity_per_deg_s=ACTIVITY_PER_DEG_S)
    agent = dataclasses.replace(base.agent, epsilon_start=0.1, epsilon_end=0.05,
                                epsilon_decay_episodes=300)
    return dataclasses.replace(base, agent=agent, episodes=1500)


def _manoeuvres(form: str = "advantage", ensemble: int = 1, episodes: int = 1000,
                freeze: bool = True, plan_heads: bool = False,
                activity_per_deg_s: float = 0.0) -> TrainConfig:
    # Learned manoeuvre values (docs/manoeuvres.md) for the autopilot's policy: its one-step
    # heads taken from the shipped autopilot (`--init-from autopilot`) and frozen, so that
    # the values belong to the policy that flies, and heads for holding each action 0.25,
    # 0.5 and 1 s learned from its own 20 Hz replay with held manoeuvres in the behaviour.
    base = _autopilot(activity_per_deg_s=activity_per_deg_s)
    manoeuvres = ManoeuvreConfig(
        horizons_s=(0.25, 0.5, 1.0), form=form, ensemble=ensemble, freeze_policy=freeze,
        hold_probability=0.03, oversample=8, default_horizon_s=1.0, plan_heads=plan_heads,
    )
    agent = dataclasses.replace(
        base.agent, epsilon_start=0.05, epsilon_end=0.05, epsilon_decay_episodes=1,
        manoeuvres=manoeuvres,
    )
    return dataclasses.replace(base, agent=agent, episodes=episodes)


def _ablation(levers: bool) -> TrainConfig:
    # The value levers' ablation (docs/ablation.md) at the budget this project's machine
    # affords for 3 seeds of 6 groups: the autopilot task and schedule, shortened to 300
    # episodes (epsilon decays from 0.5 to 0.05 over them), with no lever (the base) or all.
    base = _autopilot()
    reward = dataclasses.replace(base.env_config.reward, shape="gradual" if levers else "step")
    agent = dataclasses.replace(
        base.agent, double_q=levers, bounded_heads=levers, n_step=5 if levers else 1,
        epsilon_decay_episodes=300,
    )
    return dataclasses.replace(
        base, env_config=dataclasses.replace(base.env_config, reward=reward), agent=agent,
        episodes=300,
    )


def _jsbsim_autopilot(env: str, base: TrainConfig | None = None) -> TrainConfig:
    # The autopilot's task and agent (see _autopilot; or `base`'s) on another aircraft
    # (docs/jsbsim.md, docs/architecture.md): "jsbsim" flies the nonlinear T-37,
    # "jsbsim-linear" its linearisation at the trim, "c172p" and "c172p-linear" the Cessna 172.
    # The task (its `pitch_task.PitchTaskConfig` fields) stays, its altitude thresholds and
    # observation bounds about the aircraft's trim; the aircraft is the entry's default.
    base = base or _autopilot()
    env_config = on_aircraft(base.env_config, registry.entry(env).config_cls)
    return dataclasses.replace(base, env=env, env_config=env_config)


def _jsbsim_finetune() -> TrainConfig:
    # An agent trained on the linearised T-37 (jsbsim-linear-autopilot) continued on the
    # nonlinear aircraft: `train --preset jsbsim-finetune --init-from RUN`. Its weights
    # already fly, so exploration starts low (0.1 -> 0.05 over 150 episodes) for 300 episodes.
    base = _jsbsim_autopilot("jsbsim")
    agent = dataclasses.replace(base.agent, epsilon_start=0.1, epsilon_end=0.05,
                                epsilon_decay_episodes=150)
    return dataclasses.replace(base, agent=agent, episodes=300)


def _lunar_lander() -> TrainConfig:
    """drDQN on Lunar Lander's eight reward types (envs/lunar_lander.py, docs/foreign-envs.md):
    the usual DQN settings for it (two layers of 128, Adam 5e-4, an update every 4 steps,
    target sync every 1000), Double DQN, epsilon from 1 to 0.02 over 500 episodes."""
    agent = AgentConfig(
        hidden=(128, 128), init_std=None, learning_rate=5e-4, batch_size=64,
        buffer_size=100_000, target_update_steps=1000, epsilon_start=1.0, epsilon_end=0.02,
        epsilon_decay_episodes=500, learning_starts=1000, train_every_steps=4, double_q=True,
    )
    return TrainConfig(env="lunar-lander", episodes=1500, agent=agent,
                       checkpoint_every_episodes=50)


def _autopilot_sacd(activity_per_deg_s: float = 0.0) -> TrainConfig:
    # SAC-D (agents/sacd/, docs/sacd.md) on the autopilot's task and family with a continuous
    # elevator-rate command (within the 2 deg/s of the increments), optionally with the
    # elevator-activity reward type: twin critics and actor of 256-256 units, Adam 3e-4,
    # batch 64, Polyak rate 0.005 every step, one update per step after 5000 steps, sign-bounded
    # critics, the automatic temperature from 0.1, no epsilon (the policy samples). 256-256,
    # not 64-64: at 64-64 tracking stalled near 1.8 deg after 200 episodes; the wider networks
    # halved the training error by episode 200 (docs/sacd.md, the levers); reward scale, target
    # entropy and a finer pitch-error channel did not move it at 64-64.
    base = _autopilot()
    reward = dataclasses.replace(base.env_config.reward, activity_per_deg_s=activity_per_deg_s)
    env_config = dataclasses.replace(base.env_config, elevator_command="rate", reward=reward)
    agent = AgentConfig(
        method="sacd", hidden=(256, 256), init_std=None, learning_rate=3e-4, batch_size=64,
        learning_starts=5000, target_update_steps=1, bounded_heads=True, epsilon_start=0.0,
        epsilon_end=0.0, epsilon_decay_episodes=1, sacd=SACDConfig(initial_alpha=0.1),
    )
    return TrainConfig(env="citation", env_config=env_config, episodes=3000, agent=agent)


def _sacd_shapes(activity_per_deg_s: float = 0.0, fine_error_deg: float = 0.0,
                 n_step: int = 1) -> TrainConfig:
    # SAC-D for every shape (docs/sacd.md, "shapes"): the shapes training family (steps, ramps,
    # sinusoids, doublets, 3-2-1-1; envs/shapes.py) observed through the lookahead (theta_ref
    # 0.5, 1, 2 and 4 s ahead): the tracking flight plan sees a ramp's or a sinusoid's next
    # three 0.05 s changes only. 1000 episodes: the 256-256 presets were flat after 250 on the
    # family.
    base = _autopilot_sacd(activity_per_deg_s)
    # The levers against its lag (docs/sacd.md, "Lag"): a fine reading of the pitch error
    # and n-step targets.
    env_config = dataclasses.replace(base.env_config, reference="shapes",
                                     observation="lookahead", fine_error_deg=fine_error_deg)
    agent = dataclasses.replace(base.agent, n_step=n_step)
    return dataclasses.replace(base, env_config=env_config, agent=agent, episodes=1000)


def _sacd_turbulence(severity: str = "severe", share: float = 1.0,
                     learn_alpha: bool = True) -> TrainConfig:
    # The combined SAC-D policy (autopilot-sacd-shapes-fine-nstep) continued in Dryden
    # turbulence (`--init-from` that run; docs/sacd.md, "Turbulence"): each training episode
    # draws its sigma uniformly from calm air to MIL-F-8785C's `severity` level at the trim
    # altitude (severe 7.15 m/s, moderate 3.12 m/s), so the policy meets gusts it never met in
    # calm training; it is still evaluated in calm air. 300 episodes: a third of the run it
    # continues. With share < 1 only that share of the episodes is turbulent, so that the
    # calm-air tracking the policy had keeps most of the training signal. With learn_alpha
    # false the temperature stays the policy's own (in the first continuations it rose
    # tenfold as the gusts came). Neither kept the calm tracking (docs/sacd.md, "Turbulence").
    base = _sacd_shapes(fine_error_deg=0.5, n_step=4)
    top = round(milspec_sigma_w_m_s(severity, citation_model.TRIM.h_m), 2)
    env_config = dataclasses.replace(base.env_config, training_turbulence_sigma_m_s=top,
                                     training_turbulent_episode_share=share)
    sacd = dataclasses.replace(base.agent.sacd, learn_alpha=learn_alpha)
    return dataclasses.replace(base, env_config=env_config, episodes=300,
                               agent=dataclasses.replace(base.agent, sacd=sacd))


def _jsbsim_sacd() -> TrainConfig:
    # The combined SAC-D policy's preset (autopilot-sacd-shapes-fine-nstep) on the linearised
    # T-37, at half its episodes: on the Citation its training return was -5.2 at episode 500
    # and -4.9 at 1000 (docs/sacd.md, "Lag").
    base = _jsbsim_autopilot("jsbsim-linear", _sacd_shapes(fine_error_deg=0.5, n_step=4))
    return dataclasses.replace(base, episodes=500)


def _sacd_manoeuvres(activity_per_deg_s: float = 0.0, episodes: int = 1000,
                     fine_error_deg: float = 0.0, n_step: int = 1) -> TrainConfig:
    # Learned manoeuvre values for a SAC-D policy (agents/sacd/manoeuvres.py): `--init-from`
    # an autopilot-sacd-shapes run, its actor and critics frozen, heads for holding a command
    # 0.25, 0.5 and 1 s learned from its own replay, with plan heads: the critics value the
    # stochastic policy they were trained with, the plan heads the deterministic one that
    # flies.
    base = _sacd_shapes(activity_per_deg_s, fine_error_deg, n_step)
    manoeuvres = ManoeuvreConfig(
        horizons_s=(0.25, 0.5, 1.0), freeze_policy=True, hold_probability=0.03, oversample=8,
        default_horizon_s=1.0, plan_heads=True,
    )
    agent = dataclasses.replace(base.agent, manoeuvres=manoeuvres)
    return dataclasses.replace(base, agent=agent, episodes=episodes)


PRESETS = {
    # The thesis's drDQN (Table 2, SPEC section 4) on the two training tasks.
    "thesis": TrainConfig(),
    "thesis-dqn": TrainConfig(agent=AgentConfig(method="dqn")),
    "autopilot": _autopilot(),
    "autopilot-dqn": _autopilot("dqn"),
    # SAC-D with a continuous elevator (docs/sacd.md), without and with the activity type.
    "autopilot-sacd": _autopilot_sacd(),
    "autopilot-sacd-activity": _autopilot_sacd(activity_per_deg_s=0.01),
    "autopilot-sacd-shapes": _sacd_shapes(),
    "autopilot-sacd-shapes-activity": _sacd_shapes(activity_per_deg_s=ACTIVITY_PER_DEG_S),
    "autopilot-sacd-shapes-fine": _sacd_shapes(fine_error_deg=0.5),
    "autopilot-sacd-shapes-fine-nstep": _sacd_shapes(fine_error_deg=0.5, n_step=4),
    "autopilot-sacd-turbulence-finetune": _sacd_turbulence(),
    "autopilot-sacd-turbulence-moderate-finetune": _sacd_turbulence("moderate"),
    "autopilot-sacd-turbulence-quarter-finetune": _sacd_turbulence(share=0.25),
    "autopilot-sacd-turbulence-held-temperature-finetune": _sacd_turbulence(learn_alpha=False),
    "autopilot-sacd-shapes-manoeuvres": _sacd_manoeuvres(),
    "autopilot-sacd-shapes-activity-manoeuvres": _sacd_manoeuvres(ACTIVITY_PER_DEG_S),
    "autopilot-sacd-shapes-fine-nstep-manoeuvres": _sacd_manoeuvres(fine_error_deg=0.5,
                                                                    n_step=4),
    # the autopilot with an elevator-activity type, and its manoeuvre values (--init-from it)
    "autopilot-activity": _autopilot(activity_per_deg_s=ACTIVITY_PER_DEG_S),
    "autopilot-activity-manoeuvres": _manoeuvres(activity_per_deg_s=ACTIVITY_PER_DEG_S),
    "autopilot-activity-finetune": _activity_finetune(),
    "ablation-base": _ablation(levers=False),
    "ablation-all": _ablation(levers=True),
    "cliffworld-drdqn": _cliffworld("drdqn"),
    "cliffworld-drdsarsa": _cliffworld("drdsarsa"),
    # The autopilot on the JSBSim T-37 (docs/jsbsim.md): nonlinear and linearised.
    "jsbsim-autopilot": _jsbsim_autopilot("jsbsim"),
    "jsbsim-linear-autopilot": _jsbsim_autopilot("jsbsim-linear"),
    "jsbsim-finetune": _jsbsim_finetune(),
    # The combined SAC-D autopilot's task and agent on the linearised T-37 (docs/sacd.md,
    # "The T-37"); `xrlflight jsbsim` flies it on the nonlinear aircraft.
    "jsbsim-linear-sacd": _jsbsim_sacd(),
    # The autopilot on the JSBSim Cessna 172 (envs/c172p.py): nonlinear and linearised.
    "c172p-autopilot": _jsbsim_autopilot("c172p"),
    "c172p-linear-autopilot": _jsbsim_autopilot("c172p-linear"),
    # Manoeuvre values for the autopilot's policy (docs/manoeuvres.md): the shipped default
    # (advantage form), and the levers of its ablation at a shorter budget.
    "autopilot-manoeuvres": _manoeuvres(),
    "manoeuvres-direct": _manoeuvres("direct", episodes=300),
    "manoeuvres-advantage": _manoeuvres("advantage", episodes=300),
    "manoeuvres-ensemble": _manoeuvres("advantage", ensemble=3, episodes=300),
    "manoeuvres-plan": _manoeuvres("advantage", plan_heads=True, episodes=300),
    # The two levers that lowered the bound in the ablation, together at the full budget.
    "autopilot-manoeuvres-ensemble-plan": _manoeuvres("advantage", ensemble=3, plan_heads=True),
    # A foreign environment through the reward-vector bridge (envs/bridge.py).
    "lunar-lander": _lunar_lander(),
}
# Presets that continue another agent: they need its weights (`init_agent`, --init-from).
PRESETS_NEEDING_INIT = (
    "jsbsim-finetune", "autopilot-manoeuvres", "autopilot-activity-manoeuvres",
    "autopilot-activity-finetune", "autopilot-sacd-turbulence-finetune",
    "autopilot-sacd-turbulence-moderate-finetune", "autopilot-sacd-turbulence-quarter-finetune",
    "autopilot-sacd-turbulence-held-temperature-finetune",
    "manoeuvres-direct", "manoeuvres-advantage",
    "manoeuvres-ensemble", "manoeuvres-plan", "autopilot-manoeuvres-ensemble-plan",
)


def preset(name: str) -> TrainConfig:
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
    return PRESETS[name]
