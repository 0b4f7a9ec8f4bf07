"""The agent seam: what everything downstream of training calls, whatever learned the values.

An `Agent` is a type's pure functions (`AgentKind`, static) and its parameters (a pytree, so
an Agent passes through `jax.jit` and `vmap` as data):

    agent.act(obs [..., obs_dim])           -> actions [...]          (the greedy policy;
                                               or [..., action_dim]   a continuous one's)
    agent.q(obs [..., obs_dim], actions)    -> [..., candidates, C]   (decomposed values)

`q` gives each candidate action's decomposed value, one entry per Q type (the reward types,
or one "total" for an agent that learns their sum). `actions=None` asks for the agent's own
candidates: every action of a discrete space, in index order. Given candidates are action
indices [..., K] (discrete) or action vectors [..., K, action_dim] (a continuous space,
`EnvSpec.continuous_action`). Explanations (`xrlflight.explain`) take these arrays and never
ask how they were learned.

`AgentType` is what the training driver and the agent files need of a type besides that:
its `kind`, its per-seed `learner` for the compiled trainer (`Learner`), and the template of
its parameters for reading an agent file. `xrlflight.agents.types` maps `AgentConfig.method`
to a type.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax


@dataclass(frozen=True)
class AgentKind:
    """An agent type's inference, as pure functions of (params, obs, ...).

    q(params, obs, actions): [..., candidates, C] (see the module doc); act(params, obs):
    the greedy actions [...] (discrete) or action vectors [..., action_dim] (continuous: the
    policy's deterministic command); obs_dim(params): the observation size the parameters
    take; continuous: whether its actions are vectors of a continuous space (rollouts then
    fly `act`, not the best candidate of `q`); candidates(params, obs): a continuous type's
    own candidates [..., K, action_dim], those `q(params, obs)` values (the first its policy's
    command), named by candidate_names.
    """

    name: str
    q: Callable[[Any, jax.Array, Any], jax.Array]
    act: Callable[[Any, jax.Array], jax.Array]
    obs_dim: Callable[[Any], int]
    continuous: bool = False
    candidates: Callable | None = None
    candidate_names: tuple[str, ...] = ()


@partial(jax.tree_util.register_dataclass, data_fields=["params"], meta_fields=["kind"])
@dataclass(frozen=True)
class Agent:
    """A trained policy with decomposed values of candidate actions (module doc)."""

    kind: AgentKind
    params: Any

    def act(self, obs) -> jax.Array:
        return self.kind.act(self.params, obs)

    def q(self, obs, actions=None) -> jax.Array:
        return self.kind.q(self.params, obs, actions)

    @property
    def obs_dim(self) -> int:
        return self.kind.obs_dim(self.params)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TrainCarry:
    """Everything needed to continue training exactly (checkpointed as is: its field names are
    the keys of a checkpoint's arrays).

    params, target_params, opt_state: the type's learned trees, their targets and optimizer
    state; extra learned trees ride in manoeuvre_params / manoeuvre_opt_state (drDQN's
    manoeuvre heads, `agents/drdqn/manoeuvres.py`; None for an agent without them). With
    K > 1 seeds every leaf has a leading seed axis of size K.
    """

    params: Any
    target_params: Any
    opt_state: Any
    replay: Any  # agents/replay.Replay
    key: jax.Array
    global_step: jax.Array  # int32 environment steps so far
    episode: jax.Array  # int32 episodes completed
    manoeuvre_params: Any = None
    manoeuvre_opt_state: Any = None


@dataclass(frozen=True)
class Learner:
    """One seed's learning, as the compiled trainer (`agents/trainer.py`) calls it; every
    function is traced once per seed and `vmap`ped over seeds by the trainer.

    init(key) -> TrainCarry: the seed's fresh state (parameters, optimizer, replay, key);
    act(key, params, obs, eps, held_action, hold_left) -> (action, hold_left, info): the
      behaviour policy's next action (`info`: what the type keeps about the decision, passed
      back to `remember`);
    remember(buf, obs, action, reward, obs2, next_action, terminated, mask, episode_end,
      hold_left, info, next_info) -> buf: the transition into the replay;
    update(params, target_params, opt_state, manoeuvre_params, manoeuvre_opt_state, buf,
      key) -> (params, opt_state, manoeuvre_params, manoeuvre_opt_state, losses): one
      learning step (losses: name -> [n], summed over an episode's updates);
    loss_sizes: name -> n of those metrics (n = 0: the metric is not logged);
    optimizer, manoeuvre_optimizer: the optimizers of `params` and `manoeuvre_params` (None
    without them; anything with `init(params)`); a warm start re-initialises them;
    sync_target(params, target_params) -> target_params: the target sync every
      `target_update_steps` (None: a copy of `params`; SAC-D: Polyak averaging);
    target_of(params) -> target_params: a fresh target (None: a copy of `params`).
    """

    init: Callable
    act: Callable
    remember: Callable
    update: Callable
    loss_sizes: dict[str, int]
    optimizer: Any
    manoeuvre_optimizer: Any = None
    sync_target: Callable | None = None
    target_of: Callable | None = None


@dataclass(frozen=True)
class AgentType:
    """An agent type as the training driver and the agent files see it.

    kind: its inference (`AgentKind`); make_learner(env, cfg) -> Learner; template(key, cfg,
    obs_dim, num_actions, num_types, reward_ranges) -> fresh parameters (traced with
    `jax.eval_shape` for their shapes, to read a file); file_obs_dim(arrays) -> the
    observation size of the parameters stored in an agent file, or None when none fit;
    q_names(cfg, reward_names) and q_signs(cfg, reward_ranges): the names and the sign bound
    (-1 never positive, +1 never negative, 0 either) of its Q types; action_size(spec): the
    `num_actions` its template takes (None: the spec's discrete actions; a continuous type:
    its action dimension); extra_metrics(cfg): the names of the metrics its update logs
    besides one loss per Q type (`Learner.update`'s "extra" entry; a metrics column each).

    Learned manoeuvre values (None: the type has none): manoeuvre_template(key, mcfg,
    obs_dim, num_actions, num_types) -> fresh heads; manoeuvre_gaps(mcfg, steps, dt_s,
    m_params, params, obs, num_actions, num_types, commands) -> D_c(s, a, H) = V_c(s) -
    Q_c(s, a, H), [..., ensemble, horizons, candidates, C]: every action of a discrete type
    (commands None), or the commands [..., K, d] held by a continuous one.
    """

    name: str
    kind: AgentKind
    make_learner: Callable
    template: Callable
    file_obs_dim: Callable[[dict], int | None]
    q_names: Callable
    q_signs: Callable
    action_size: Callable | None = None
    extra_metrics: Callable = lambda cfg: ()
    manoeuvre_template: Callable | None = None
    manoeuvre_gaps: Callable | None = None
