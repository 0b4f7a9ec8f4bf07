"""Learned decomposed values of manoeuvres for a continuous command: "hold command u for h
seconds, then the policy", on a frozen SAC-D policy.

drDQN's manoeuvre heads (agents/drdqn/manoeuvres.py, whose module doc gives the why) learn
one output per discrete action; a continuous command is an input instead. Per reward type c
and horizon H of a small set the heads learn, for the deterministic policy pi that flies
(the actor's mean; its one-step critics frozen, `freeze_policy`),

    Q_c(s, u, H)  = E[ sum_{j<H} gamma^j r_c,j + gamma^H V_c(s_H) | u held H steps ]
    P_c(s, H)     = the same with the policy's own commands (plan heads)

with V_c(s) = Q_c(s, pi(s)) of the critic twin whose total is the lower (the seam's value
of the policy's command). The explanation's gap is D_c(s, u, H) = P_c(s, H) - Q_c(s, u, H)
with plan heads (two H-step values with the same kind of bootstrap, so the critic's own
error at s, which values the stochastic policy it was trained with, cancels), or
V_c(s) - Q_c(s, u, H) without. In the advantage form (default) the network outputs
(V_c(s) - value) / (H dt), as drDQN's.

The network takes (obs, u normalised to [-1, 1], plan flag) and gives [horizons] per
ensemble member and type; with the flag set, u is the policy's first command and the output
is P. Training samples, targets and windows are drDQN's (`draw_windows`): a stored
row knows how long its command stays committed (`hold_left`), and, since the behaviour is the
deterministic policy between holds, every stretch of free rows is a stretch of the plan.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from xrlflight.agents import networks
from xrlflight.agents.drdqn.manoeuvres import ManoeuvreConfig, draw_windows, gradient_step


def check(cfg: ManoeuvreConfig) -> None:
    """ValueError naming the setting SAC-D's manoeuvre heads cannot take."""
    if not cfg.freeze_policy:
        raise ValueError(
            "agent.manoeuvres on sacd: the heads learn the values of a frozen policy; give "
            "freeze_policy = true and the trained agent with --init-from"
        )


def init_params(key, cfg: ManoeuvreConfig, obs_dim: int, action_dim: int, num_types: int):
    """ensemble x C MLPs (obs, u, plan flag) -> [horizons]."""
    sizes = (obs_dim + action_dim + 1, *cfg.hidden, len(cfg.horizons_s))
    return networks.init_ensemble(key, cfg.ensemble * num_types, sizes, init_std=None)


def raw_outputs(m_params, obs, u, plan: bool, num_types: int) -> jax.Array:
    """obs [..., obs_dim], u [..., d] normalised -> [..., ensemble, horizons, C]."""
    flag = jnp.full((*obs.shape[:-1], 1), 1.0 if plan else 0.0, obs.dtype)
    out = networks.q_values(m_params, jnp.concatenate([obs, u.astype(obs.dtype), flag], -1))
    n_e = out.shape[-1] // num_types
    out = out.reshape(*out.shape[:-1], n_e, num_types)  # [..., H, E, C]
    return jnp.moveaxis(out, -2, -3)


def plan_gaps(cfg: ManoeuvreConfig, steps: tuple[int, ...], dt_s: float, m_params,
              policy_value, obs, plan_u, held_u, num_types: int) -> jax.Array:
    """D_c(s, u, H) (module doc): [..., ensemble, horizons, K, C] for the K held commands
    held_u [..., K, d] (normalised); plan_u [..., d] the policy's command, policy_value
    [..., C] the critics' V_c(s) (used without plan heads, direct form)."""
    obs_k = jnp.broadcast_to(obs[..., None, :], (*held_u.shape[:-1], obs.shape[-1]))
    held = jnp.moveaxis(raw_outputs(m_params, obs_k, held_u, False, num_types), -4, -2)
    scale = jnp.asarray([s * dt_s for s in steps], held.dtype)[:, None, None]
    if cfg.plan_heads:
        plan = raw_outputs(m_params, obs, plan_u, True, num_types)[..., None, :]
        plan = jnp.broadcast_to(plan, held.shape)
        return (held - plan) * scale if cfg.form == "advantage" else plan - held
    if cfg.form == "advantage":
        return held * scale
    return policy_value[..., None, None, None, :] - held


def behaviour(key, policy_command, hold_command, hold_left, cfg: ManoeuvreConfig, longest: int,
              low, high):
    """(command, hold_left, whether the command is the policy's): a hold under way
    continues; a free decision starts one with `hold_probability` (a uniform command within
    [low, high] for a uniform number of steps in [longest, 2 longest]) and otherwise takes
    the policy's command for one step."""
    k_start, k_u, k_len = jax.random.split(key, 3)
    holding = hold_left > 1
    start = ~holding & (jax.random.uniform(k_start) < cfg.hold_probability)
    new = jax.random.uniform(k_u, policy_command.shape, minval=low, maxval=high)
    new_len = jax.random.randint(k_len, (), longest, 2 * longest + 1)
    command = jnp.where(holding, hold_command, jnp.where(start, new, policy_command))
    left = jnp.where(holding, hold_left - 1, jnp.where(start, new_len, 1))
    return command, left.astype(jnp.int32), ~holding & ~start


def sample_batch(buf, key, cfg: ManoeuvreConfig, steps, gamma, dt_s, normalise):
    """Minibatches for the held heads and (plan heads) the plan's: dicts of obs [B, obs_dim],
    u [B, d] normalised, weight [H, B], target [H, B, C] (drDQN's sampling: the first
    `batch_size` of `oversample x batch_size` draws that start a valid window)."""
    def draw(k, plan: bool):  # the values V are the frozen policy's, stored in the replay
        idx, weight, target = draw_windows(buf, k, None, cfg, steps, gamma, dt_s, plan)
        return {"obs": buf.obs[idx], "u": normalise(buf.action[idx]), "weight": weight,
                "target": target}

    held = draw(key, False)
    return held, (draw(jax.random.fold_in(key, 1), True) if cfg.plan_heads else None)


def _loss(m_params, batch, plan: bool, num_types: int) -> jax.Array:
    pred = raw_outputs(m_params, batch["obs"], batch["u"], plan, num_types)  # [B, E, H, C]
    err = 0.5 * (pred - jnp.moveaxis(batch["target"], 0, 1)[:, None]) ** 2
    w = batch["weight"]  # [H, B]
    return jnp.einsum("behc,hb->h", err, w) / err.shape[1] / jnp.maximum(w.sum(-1), 1.0)


def losses(m_params, held, plan, num_types: int) -> jax.Array:
    """Mean squared error per horizon [H] over the valid samples (held and plan summed)."""
    out = _loss(m_params, held, False, num_types)
    return out if plan is None else out + _loss(m_params, plan, True, num_types)


def update(m_params, opt_state, held, plan, optimizer, num_types: int):
    """One gradient step: (m_params, opt_state, losses [H], valid share of the held batch)."""
    m_params, opt_state, per_h = gradient_step(
        m_params, opt_state, optimizer, lambda p: losses(p, held, plan, num_types))
    return m_params, opt_state, per_h, held["weight"].mean(-1)
