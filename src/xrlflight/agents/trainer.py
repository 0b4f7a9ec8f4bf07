"""The compiled training loop for functional environments (PureJaxRL style), for K seeds.

`make_trainer(env, cfg, chunk_episodes, num_seeds=K)` returns pure functions: `init(key)`
(K = 1) or `init(keys [K, 2])`, and `train_chunk(carry) -> (carry, metrics)`, which runs
`chunk_episodes` whole episodes of every seed (acting, replay, sampling, updates, target syncs,
epsilon per episode) inside one `lax.scan`. What is the agent type's (its parameters, its
behaviour policy, its replay row and its update) comes from its `Learner`
(`agents/agent.py`), looked up by `cfg.method` (`agents/types.py`); this loop is the rest.
The host calls it repeatedly, carrying the state between chunks, so that checkpoints, logs
and progress happen between chunks without leaving compiled code for a step.

One step serves every K. The per-seed work (environment step, action, replay write, update)
is written once for one seed and `vmap`ped over seeds when K > 1. The control flow is shared:
a step runs while any seed's episode is running and an update runs when any seed updates on
this step, both on scalar predicates, so `vmap` never turns them into selects over both
branches (which would copy the replay buffer every step). A seed that does not take part in a
step (its episode ended, or it does not update yet) keeps its state through cheap masks on
small values, and its replay write moves neither position nor size (`replay.add`'s mask).
With K = 1, or K seeds on a task without terminal states (every seed then steps and updates
on the same steps), the conds alone decide and no mask is built: a lone seed runs the plain
single-seed loop (as fast as it, and bit for bit the same on the aircraft task), and seed i
of K computes what it computes alone (up to the rounding of batched matrix products).

All seeds of one trainer run their episodes side by side: episode e of every seed starts
together (epsilon is a function of the episode index), and a seed whose episode ends early
waits for the others.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

from xrlflight.agents import drdqn, types
from xrlflight.agents.agent import Learner, TrainCarry
from xrlflight.envs.core import FunctionalEnv

__all__ = ["EpisodeCarry", "TrainCarry", "Trainer", "make_trainer", "seed_keys", "select",
           "stack", "unstack"]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class EpisodeCarry:
    """The state of the episode under way (every leaf per seed, but eps)."""

    train: TrainCarry
    env_state: Any
    obs: jax.Array
    action: jax.Array  # the action to take next
    hold_left: jax.Array  # the steps `action` stays committed, this one included (1: free)
    info: Any  # what the agent type keeps about `action` (Learner.act), or None
    active: jax.Array  # bool: the episode has not ended
    eps: jax.Array  # epsilon of this episode (shared)
    ret: jax.Array  # [C] summed reward vector so far
    loss_sums: dict  # name -> [n] the summed loss metrics of the updates (Learner.loss_sizes)
    n_upd: jax.Array  # updates so far
    length: jax.Array  # steps so far


@dataclass(frozen=True)
class Trainer:
    env: FunctionalEnv
    cfg: drdqn.AgentConfig
    chunk_episodes: int
    num_seeds: int
    init: Callable[[jax.Array], TrainCarry]
    train_chunk: Callable[[TrainCarry], tuple[TrainCarry, dict]]
    optimizer: Any
    learner: Learner


def _where(mask, new, old):
    """Per-seed select on pytrees: mask [K] (or a scalar) broadcast over each leaf; None
    means "everywhere" (one seed, where the enclosing cond has already decided)."""
    if mask is None:
        return new

    def pick(n, o):
        m = jnp.reshape(mask, jnp.shape(mask) + (1,) * (jnp.ndim(n) - jnp.ndim(mask)))
        return jnp.where(m, n, o)

    return jax.tree_util.tree_map(pick, new, old)


def make_trainer(
    env: FunctionalEnv, cfg: drdqn.AgentConfig, chunk_episodes: int = 10, num_seeds: int = 1
) -> Trainer:
    """A trainer for `num_seeds` runs of one configuration in one compiled program."""
    if num_seeds < 1:
        raise ValueError(f"num_seeds must be at least 1, got {num_seeds}")
    if chunk_episodes < 1:
        raise ValueError(f"chunk_episodes must be at least 1, got {chunk_episodes}")
    learner = types.agent_type(cfg.method).make_learner(env, cfg)
    sizes = learner.loss_sizes
    lift = jax.vmap if num_seeds > 1 else (lambda f, **_: f)
    # Seeds share their control flow when there is one, or when no episode ends before the
    # time limit (the spec's fixed_length): then every seed steps, updates and syncs on the
    # same steps, the conds alone decide, and no mask is built.
    shared_flow = num_seeds == 1 or env.spec.fixed_length
    # The target sync: a copy (drDQN), or the type's own (SAC-D's Polyak averaging).
    synced = learner.sync_target or (lambda params, target: params)

    # ---- one seed ------------------------------------------------------------------------

    def begin_one(key, params, eps):
        key, k_reset, k_act = jax.random.split(key, 3)
        env_state, obs = env.reset(k_reset, env.params)
        action, left, info = learner.act(k_act, params, obs, eps, jnp.zeros((), jnp.int32),
                                         jnp.zeros((), jnp.int32))
        return key, env_state, obs, action, left, info

    def act_one(key, env_state, obs, action, hold_left, info, params, buf, eps, active):
        """Step the environment, pick the next action, store the transition (if active)."""
        key, k_env, k_act, k_sample = jax.random.split(key, 4)
        env_state2, obs2, reward, term, trunc = env.step(k_env, env_state, action, env.params)
        done = term | trunc
        # a hold never runs on into the next episode
        next_action, next_left, info2 = learner.act(
            k_act, params, obs2, eps, action, jnp.where(done, 0, hold_left)
        )
        buf = learner.remember(buf, obs, action, reward, obs2, next_action, term, active, done,
                               hold_left, info, info2)
        return (key, k_sample, env_state2, obs2, next_action, next_left, info2, reward, done,
                buf)

    def learn_one(params, target_params, opt_state, m_params, m_opt, buf, k_sample, do_update):
        new_params, new_opt, new_m, new_m_opt, losses = learner.update(
            params, target_params, opt_state, m_params, m_opt, buf, k_sample
        )
        if shared_flow:  # the cond around this call is do_update itself
            return new_params, new_opt, new_m, new_m_opt, losses
        params, opt_state, m_params, m_opt = _where(
            do_update, (new_params, new_opt, new_m, new_m_opt), (params, opt_state, m_params, m_opt)
        )
        zero = lambda x: jnp.where(do_update, x, 0.0)  # noqa: E731
        return params, opt_state, m_params, m_opt, {k: zero(v) for k, v in losses.items()}

    v_begin = lift(begin_one, in_axes=(0, 0, None))
    v_act = lift(act_one, in_axes=(0, 0, 0, 0, 0, 0, 0, 0, None, None if shared_flow else 0))
    v_learn = lift(learn_one)

    # ---- all seeds -----------------------------------------------------------------------

    def env_step(e: EpisodeCarry, _):
        def live(e: EpisodeCarry) -> EpisodeCarry:
            c = e.train
            seed_mask = None if shared_flow else e.active
            (key, k_sample, env_state2, obs2, next_action, next_left, info2, reward, done,
             buf) = v_act(
                c.key, e.env_state, e.obs, e.action, e.hold_left, e.info, c.params, c.replay,
                e.eps, seed_mask,
            )
            step = c.global_step + e.active
            do_update = (
                e.active & (buf.size >= cfg.learning_starts)
                & (step % cfg.train_every_steps == 0)
            )
            no_update = (
                c.params, c.opt_state, c.manoeuvre_params, c.manoeuvre_opt_state,
                {k: jnp.zeros((*jnp.shape(e.active), n)) for k, n in sizes.items()},
            )
            params, opt_state, m_params, m_opt, losses = jax.lax.cond(
                jnp.any(do_update),
                lambda: v_learn(c.params, c.target_params, c.opt_state, c.manoeuvre_params,
                                c.manoeuvre_opt_state, buf, k_sample, do_update),
                lambda: no_update,
            )
            sync = e.active & (step % cfg.target_update_steps == 0)
            if shared_flow:
                target = jax.lax.cond(jnp.any(sync), lambda: synced(params, c.target_params),
                                      lambda: c.target_params)
            else:
                target = _where(sync, synced(params, c.target_params), c.target_params)
            key, env_state, obs, action, hold_left, info, ret, length = _where(
                seed_mask,
                (key, env_state2, obs2, next_action, next_left, info2, e.ret + reward,
                 e.length + 1),
                (c.key, e.env_state, e.obs, e.action, e.hold_left, e.info, e.ret, e.length),
            )
            c = TrainCarry(params, target, opt_state, buf, key, step, c.episode, m_params, m_opt)
            return EpisodeCarry(
                train=c, env_state=env_state, obs=obs, action=action, hold_left=hold_left,
                info=info, active=e.active & ~done, eps=e.eps, ret=ret,
                loss_sums={k: e.loss_sums[k] + losses[k] for k in sizes},
                n_upd=e.n_upd + do_update, length=length,
            )

        return jax.lax.cond(jnp.any(e.active), live, lambda e: e, e), None

    seeds = () if num_seeds == 1 else (num_seeds,)

    def run_episode(c: TrainCarry, episode_index):
        eps = drdqn.epsilon_at(episode_index, cfg)
        key, env_state, obs, action, hold_left, info = v_begin(c.key, c.params, eps)
        e = EpisodeCarry(
            train=dataclasses.replace(c, key=key),
            env_state=env_state,
            obs=obs,
            action=action,
            hold_left=hold_left,
            info=info,
            active=jnp.ones(seeds, bool),
            eps=eps,
            ret=jnp.zeros((*seeds, env.num_rewards)),
            loss_sums={k: jnp.zeros((*seeds, n)) for k, n in sizes.items()},
            n_upd=jnp.zeros(seeds, jnp.int32),
            length=jnp.zeros(seeds, jnp.int32),
        )
        e, _ = jax.lax.scan(env_step, e, None, length=env.max_steps)
        c = dataclasses.replace(e.train, episode=e.train.episode + 1)
        updates = jnp.maximum(e.n_upd, 1)[..., None]
        metrics = {
            "return": e.ret,
            "updates": e.n_upd,
            "length": e.length,
            "epsilon": jnp.broadcast_to(eps, seeds),
        } | {k: e.loss_sums[k] / updates for k, n in sizes.items() if n > 0}
        return c, metrics

    def train_chunk(c: TrainCarry) -> tuple[TrainCarry, dict]:
        # Every seed is at the same episode (they run side by side from the start).
        first = c.episode if num_seeds == 1 else c.episode[0]
        c, m = jax.lax.scan(run_episode, c, first + jnp.arange(chunk_episodes))
        if num_seeds > 1:
            m = jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, 0, 1), m)  # [K, chunk, ...]
        return c, m

    return Trainer(
        env=env,
        cfg=cfg,
        chunk_episodes=chunk_episodes,
        num_seeds=num_seeds,
        init=jax.jit(learner.init if num_seeds == 1 else jax.vmap(learner.init)),
        train_chunk=jax.jit(train_chunk, donate_argnums=0),
        optimizer=learner.optimizer,
        learner=learner,
    )


def seed_keys(seeds: Sequence[int]) -> jax.Array:
    """The keys [K, 2] that a lone run of each seed starts from (PRNGKey(seed))."""
    return jnp.stack([jax.random.PRNGKey(int(s)) for s in seeds])


def stack(trees: Sequence):
    """Single-seed pytrees -> one pytree with a leading seed axis."""
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *trees)


def select(tree, i: int):
    """Seed i of a stacked pytree."""
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def unstack(tree, num_seeds: int) -> list:
    """One pytree with a leading seed axis -> a list of single-seed pytrees."""
    return [select(tree, i) for i in range(num_seeds)]
