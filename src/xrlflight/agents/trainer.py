"""The compiled training loop for functional environments (PureJaxRL style), for K seeds.

`make_trainer(env, cfg, chunk_episodes, num_seeds=K)` returns pure functions: `init(key)`
(K = 1) or `init(keys [K, 2])`, and `train_chunk(carry) -> (carry, metrics)`, which runs
`chunk_episodes` whole episodes of every seed (acting, replay, sampling, updates, target syncs,
epsilon per episode) inside one `lax.scan`. The host calls it repeatedly, carrying the state
between chunks, so that checkpoints, logs and progress happen between chunks without leaving
compiled code for a step.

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

from xrlflight.agents import drdqn, manoeuvres, networks, replay
from xrlflight.envs.core import FunctionalEnv


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TrainCarry:
    """Everything needed to continue training exactly (checkpointed as is).

    With K > 1 seeds every leaf has a leading seed axis of size K. The manoeuvre heads
    (`agents/manoeuvres.py`) and their optimizer state are None for an agent without them.
    """

    params: Any
    target_params: Any
    opt_state: Any
    replay: replay.Replay
    key: jax.Array
    global_step: jax.Array  # int32 environment steps so far
    episode: jax.Array  # int32 episodes completed
    manoeuvre_params: Any = None
    manoeuvre_opt_state: Any = None


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class EpisodeCarry:
    """The state of the episode under way (every leaf per seed, but eps)."""

    train: TrainCarry
    env_state: Any
    obs: jax.Array
    action: jax.Array  # the action to take next
    hold_left: jax.Array  # the steps `action` stays committed, this one included (1: free)
    value: Any  # (V(obs) [C] of a frozen policy or None, the action is the greedy one) with
    # manoeuvre heads, else None
    active: jax.Array  # bool: the episode has not ended
    eps: jax.Array  # epsilon of this episode (shared)
    ret: jax.Array  # [C] summed reward vector so far
    loss_sum: jax.Array  # [nets] summed losses of the updates
    manoeuvre_loss_sum: jax.Array  # [horizons] (empty without manoeuvre heads)
    manoeuvre_valid_sum: jax.Array  # [horizons] summed valid shares of the samples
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
    optimizer = drdqn.make_optimizer(cfg)
    n_types = env.num_rewards
    n_nets = drdqn.num_nets(cfg, n_types)
    mcfg = cfg.manoeuvres
    use_m = mcfg.enabled
    if use_m and not cfg.decomposed:
        raise ValueError("manoeuvre heads need a decomposed agent (drdqn or drdsarsa)")
    m_steps = manoeuvres.horizon_steps(mcfg, env.spec.dt_s)
    dt_s = float(env.spec.dt_s or 1.0)
    longest = max(m_steps, default=1)
    m_optimizer = manoeuvres.make_optimizer(mcfg) if use_m else None
    frozen = use_m and mcfg.freeze_policy
    lift = jax.vmap if num_seeds > 1 else (lambda f, **_: f)
    # Seeds share their control flow when there is one, or when no episode ends before the
    # time limit (the spec's fixed_length): then every seed steps, updates and syncs on the
    # same steps, the conds alone decide, and no mask is built.
    shared_flow = num_seeds == 1 or env.spec.fixed_length

    def init_one(key: jax.Array) -> TrainCarry:
        k_params, k_run = jax.random.split(key)
        params = drdqn.init_params(
            k_params, cfg, env.obs_dim, env.num_actions, n_types, env.spec.reward_ranges
        )
        m_params = m_opt = None
        if use_m:
            m_params = manoeuvres.init_params(
                jax.random.fold_in(k_params, 1), mcfg, env.obs_dim, env.num_actions, n_types
            )
            m_opt = m_optimizer.init(m_params)
        return TrainCarry(
            params=params,
            target_params=jax.tree_util.tree_map(jnp.copy, params),
            opt_state=optimizer.init(params),
            replay=replay.init_replay(cfg.buffer_size, env.obs_dim, n_types, holds=use_m,
                                      values=frozen, greedy=use_m and mcfg.plan_heads),
            key=k_run,
            global_step=jnp.zeros((), jnp.int32),
            episode=jnp.zeros((), jnp.int32),
            manoeuvre_params=m_params,
            manoeuvre_opt_state=m_opt,
        )

    # ---- one seed ------------------------------------------------------------------------

    def choose_one(k_act, params, obs, eps, hold_action, hold_left):
        """The behaviour policy: epsilon-greedy, and held manoeuvres where the agent learns
        their values (the extra key is folded off, so an agent without them draws as
        before). Returns (action, hold_left, V(obs) of a frozen policy or None)."""
        if not use_m:
            return drdqn.epsilon_greedy(k_act, params, obs, eps, env.num_actions), hold_left, None
        q = networks.q_values(params, obs)
        action = drdqn.epsilon_greedy_q(k_act, q, eps, env.num_actions)
        action, _, left = manoeuvres.behaviour(
            jax.random.fold_in(k_act, 1), action, hold_action, hold_left, mcfg, longest,
            env.num_actions,
        )
        best = jnp.argmax(q.sum(-1))
        value = jnp.take_along_axis(q, best[None, None], axis=0)[0]
        return action, left, (value if frozen else None, action == best)

    def begin_one(key, params, eps):
        key, k_reset, k_act = jax.random.split(key, 3)
        env_state, obs = env.reset(k_reset, env.params)
        action, left, value = choose_one(k_act, params, obs, eps, jnp.zeros((), jnp.int32),
                                         jnp.zeros((), jnp.int32))
        return key, env_state, obs, action, left, value

    def act_one(key, env_state, obs, action, hold_left, value, params, buf, eps, active):
        """Step the environment, pick the next action, store the transition (if active)."""
        key, k_env, k_act, k_sample = jax.random.split(key, 4)
        env_state2, obs2, reward, term, trunc = env.step(k_env, env_state, action, env.params)
        done = term | trunc
        # a hold never runs on into the next episode
        next_action, next_left, value2 = choose_one(
            k_act, params, obs2, eps, action, jnp.where(done, 0, hold_left)
        )
        # value: (V(obs) of a frozen policy or None, whether `action` was the greedy one)
        buf = replay.add(
            buf, obs, action, drdqn.agent_reward(reward, cfg), obs2, next_action, term,
            mask=active, episode_end=done, hold_left=hold_left if use_m else None,
            values=(value[0], value2[0]) if frozen else None,
            greedy=value[1] if use_m and mcfg.plan_heads else None,
        )
        return (key, k_sample, env_state2, obs2, next_action, next_left, value2, reward, done,
                buf)

    def learn_one(params, target_params, opt_state, m_params, m_opt, buf, k_sample, do_update):
        if frozen:  # the policy's heads stay as they are
            new_params, new_opt, loss = params, opt_state, jnp.zeros(n_nets)
        else:
            batch = replay.sample(buf, k_sample, cfg.batch_size, cfg.n_step, cfg.gamma)
            new_params, new_opt, loss = drdqn.update(
                params, target_params, opt_state, batch, cfg, optimizer
            )
        new_m, new_m_opt = m_params, m_opt
        m_loss = m_valid = jnp.zeros(len(m_steps))
        if use_m:
            batch = manoeuvres.sample_targets(
                buf, jax.random.fold_in(k_sample, 1), target_params, mcfg, m_steps, cfg.gamma,
                dt_s, env.num_actions,
            )
            new_m, new_m_opt, m_loss, m_valid = manoeuvres.update(
                m_params, m_opt, batch, m_optimizer,
                manoeuvres.num_outputs(mcfg, env.num_actions), n_types,
            )
        if shared_flow:  # the cond around this call is do_update itself
            return new_params, new_opt, new_m, new_m_opt, loss, m_loss, m_valid
        params, opt_state, m_params, m_opt = _where(
            do_update, (new_params, new_opt, new_m, new_m_opt), (params, opt_state, m_params, m_opt)
        )
        zero = lambda x: jnp.where(do_update, x, 0.0)  # noqa: E731
        return params, opt_state, m_params, m_opt, zero(loss), zero(m_loss), zero(m_valid)

    v_begin = lift(begin_one, in_axes=(0, 0, None))
    v_act = lift(act_one, in_axes=(0, 0, 0, 0, 0, 0, 0, 0, None, None if shared_flow else 0))
    v_learn = lift(learn_one)

    # ---- all seeds -----------------------------------------------------------------------

    def env_step(e: EpisodeCarry, _):
        def live(e: EpisodeCarry) -> EpisodeCarry:
            c = e.train
            seed_mask = None if shared_flow else e.active
            (key, k_sample, env_state2, obs2, next_action, next_left, value2, reward, done,
             buf) = v_act(
                c.key, e.env_state, e.obs, e.action, e.hold_left, e.value, c.params, c.replay,
                e.eps, seed_mask,
            )
            step = c.global_step + e.active
            do_update = (
                e.active & (buf.size >= cfg.learning_starts)
                & (step % cfg.train_every_steps == 0)
            )
            no_update = (
                c.params, c.opt_state, c.manoeuvre_params, c.manoeuvre_opt_state,
                jnp.zeros((*jnp.shape(e.active), n_nets)),
                jnp.zeros((*jnp.shape(e.active), len(m_steps))),
                jnp.zeros((*jnp.shape(e.active), len(m_steps))),
            )
            params, opt_state, m_params, m_opt, loss, m_loss, m_valid = jax.lax.cond(
                jnp.any(do_update),
                lambda: v_learn(c.params, c.target_params, c.opt_state, c.manoeuvre_params,
                                c.manoeuvre_opt_state, buf, k_sample, do_update),
                lambda: no_update,
            )
            sync = e.active & (step % cfg.target_update_steps == 0)
            if shared_flow:
                target = jax.lax.cond(jnp.any(sync), lambda: params, lambda: c.target_params)
            else:
                target = _where(sync, params, c.target_params)
            key, env_state, obs, action, hold_left, value, ret, length = _where(
                seed_mask,
                (key, env_state2, obs2, next_action, next_left, value2, e.ret + reward,
                 e.length + 1),
                (c.key, e.env_state, e.obs, e.action, e.hold_left, e.value, e.ret, e.length),
            )
            c = TrainCarry(params, target, opt_state, buf, key, step, c.episode, m_params, m_opt)
            return EpisodeCarry(
                train=c, env_state=env_state, obs=obs, action=action, hold_left=hold_left,
                value=value, active=e.active & ~done, eps=e.eps, ret=ret,
                loss_sum=e.loss_sum + loss,
                manoeuvre_loss_sum=e.manoeuvre_loss_sum + m_loss,
                manoeuvre_valid_sum=e.manoeuvre_valid_sum + m_valid,
                n_upd=e.n_upd + do_update, length=length,
            )

        return jax.lax.cond(jnp.any(e.active), live, lambda e: e, e), None

    seeds = () if num_seeds == 1 else (num_seeds,)

    def run_episode(c: TrainCarry, episode_index):
        eps = drdqn.epsilon_at(episode_index, cfg)
        key, env_state, obs, action, hold_left, value = v_begin(c.key, c.params, eps)
        e = EpisodeCarry(
            train=dataclasses.replace(c, key=key),
            env_state=env_state,
            obs=obs,
            action=action,
            hold_left=hold_left,
            value=value,
            active=jnp.ones(seeds, bool),
            eps=eps,
            ret=jnp.zeros((*seeds, n_types)),
            loss_sum=jnp.zeros((*seeds, n_nets)),
            manoeuvre_loss_sum=jnp.zeros((*seeds, len(m_steps))),
            manoeuvre_valid_sum=jnp.zeros((*seeds, len(m_steps))),
            n_upd=jnp.zeros(seeds, jnp.int32),
            length=jnp.zeros(seeds, jnp.int32),
        )
        e, _ = jax.lax.scan(env_step, e, None, length=env.max_steps)
        c = dataclasses.replace(e.train, episode=e.train.episode + 1)
        updates = jnp.maximum(e.n_upd, 1)[..., None]
        metrics = {
            "return": e.ret,
            "loss": e.loss_sum / updates,
            "updates": e.n_upd,
            "length": e.length,
            "epsilon": jnp.broadcast_to(eps, seeds),
        }
        if use_m:
            metrics["manoeuvre_loss"] = e.manoeuvre_loss_sum / updates
            metrics["manoeuvre_valid"] = e.manoeuvre_valid_sum / updates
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
        init=jax.jit(init_one if num_seeds == 1 else jax.vmap(init_one)),
        train_chunk=jax.jit(train_chunk, donate_argnums=0),
        optimizer=optimizer,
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
