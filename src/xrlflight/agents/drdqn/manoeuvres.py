"""Learned decomposed values of manoeuvres: "hold action a for h seconds, then the policy".

At 20 Hz one elevator increment barely changes the future (Q = V + dt A + o(dt): the action
gap shrinks with the time step; Tallec, Blier & Ollivier 2019), so explanations compare
manoeuvres instead: at a decision in state s, the agent's plan (its greedy policy from s)
against holding each other action a for H = h / dt steps and then following the policy.
Beside its one-step heads the agent learns, per reward type c and horizon H of a small set,

    Q_c(s, a, H) = E[ sum_{j<H} gamma^j r_c,j  +  gamma^H V_c(s_H) | a held H steps ]

with V_c(s) = Q_c(s, a*(s)) the one-step heads' value of the policy (a* greedy on the total).
The target of a stored step is exactly that sum over the next H stored rewards plus the
bootstrap (from the target networks), and every step inside a held stretch of the replay is a
sample for every horizon that fits in what is left of the hold (TempoRL, Biedenkapp et al.
2021): a stored row knows how many steps its action stays committed (`hold_left`), so only
windows whose actions were all fixed before the window began (independent of what the agent
saw inside it) are used. The behaviour policy starts such holds (`hold_probability`).

Two forms (`form`, a lever of the ablation):
- "direct": the network outputs Q_c(s, a, H); the explanation's difference V_c(s) - Q_c(s, a,
  H) is then the difference of two separately learned values;
- "advantage" (default; the dt-scaled advantage form of Tallec et al. and Baird's advantage
  updating, with the policy's value as the reference point): the network outputs
  m_c(s, a, H) and D_c(s, a, H) = V_c(s) - Q_c(s, a, H) = (H dt) m_c(s, a, H), so the
  difference an explanation states is learned directly, not as a small difference of large
  values. Its target is V_c(s) - y_c from the same target networks.

An ensemble of `ensemble` networks learns the same targets from different initial weights;
its spread is the agent's own uncertainty of a manoeuvre value. The losses are mean squared
errors (the values are expectations over the futures the agent cannot tell apart; an absolute
or Huber loss would learn a median).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from xrlflight.agents import networks

FORMS = ("advantage", "direct")


@dataclass(frozen=True)
class ManoeuvreConfig:
    """The manoeuvre heads of an agent (no horizons: none; the thesis's agent and the first
    autopilot have none)."""

    horizons_s: tuple[float, ...] = ()  # h of each head, s; each a whole number of steps
    form: str = "advantage"  # advantage | direct (module doc)
    ensemble: int = 1  # networks per reward type and horizon set; the spread is uncertainty
    hidden: tuple[int, ...] = (128, 128)
    learning_rate: float = 3e-4
    batch_size: int = 64  # valid samples per update and horizon (before masking, see below)
    # candidates drawn per sample: rows are drawn uniformly and only windows inside a hold
    # are kept, so a draw of oversample x batch_size keeps about batch_size of them
    oversample: int = 4
    # behaviour: the chance, at a free decision, of starting a hold of a uniformly random
    # action for between the longest horizon and twice it (steps chosen uniformly)
    hold_probability: float = 0.05
    # train only the manoeuvre heads on top of a trained policy (its one-step heads frozen,
    # from `init_agent`): the values then belong to a policy that does not change under them
    freeze_policy: bool = False
    # the horizon an explanation uses when none is asked for (None: the longest); chosen by
    # the measurements of docs/manoeuvres.md
    default_horizon_s: float | None = None
    # plan heads (a lever): also learn the plan's own H-step value from stored stretches in
    # which every action was the greedy one, so that a gap is the difference of two H-step
    # values with the same kind of bootstrap, not of the held value and V(s)
    plan_heads: bool = False

    def __post_init__(self):
        bad = [h for h in self.horizons_s if not (h > 0 and h < 1e4)]
        if bad:
            raise ValueError(f"agent.manoeuvres.horizons_s must be positive seconds, got {bad}")
        if len(set(self.horizons_s)) != len(self.horizons_s):
            raise ValueError(f"agent.manoeuvres.horizons_s has repeats: {self.horizons_s}")
        if self.form not in FORMS:
            raise ValueError(
                f"agent.manoeuvres.form must be one of {', '.join(FORMS)}, got {self.form!r}"
            )
        checks = [
            ("ensemble", 1 <= self.ensemble <= 16),
            ("hidden", all(0 < h <= 4096 for h in self.hidden)),
            ("learning_rate", self.learning_rate > 0),
            ("batch_size", 0 < self.batch_size <= 65536),
            ("oversample", 1 <= self.oversample <= 64),
            ("hold_probability", 0 <= self.hold_probability <= 1),
        ]
        for name, ok in checks:
            if not ok:
                raise ValueError(
                    f"agent.manoeuvres.{name} has an invalid value: {getattr(self, name)!r}"
                )
        if self.default_horizon_s is not None and self.default_horizon_s not in self.horizons_s:
            raise ValueError(
                f"agent.manoeuvres.default_horizon_s ({self.default_horizon_s}) must be one of "
                f"horizons_s {list(self.horizons_s)}"
            )

    @property
    def enabled(self) -> bool:
        return bool(self.horizons_s)


def horizon_steps(cfg: ManoeuvreConfig, dt_s: float | None) -> tuple[int, ...]:
    """Each horizon in steps of `dt_s`; ValueError where one is not a whole number of steps."""
    if not cfg.enabled:
        return ()
    dt = 1.0 if dt_s is None else float(dt_s)
    steps = []
    for h in cfg.horizons_s:
        k = round(h / dt)
        if k < 1 or abs(k * dt - h) > 1e-6 * max(1.0, h):
            raise ValueError(
                f"agent.manoeuvres.horizons_s: {h} s is not a whole number of steps of "
                f"{dt} s"
            )
        steps.append(int(k))
    return tuple(steps)


def num_nets(cfg: ManoeuvreConfig, num_types: int) -> int:
    return cfg.ensemble * num_types


def num_outputs(cfg: ManoeuvreConfig, num_actions: int) -> int:
    """Outputs per horizon: one per held action, and the plan's with plan heads."""
    return num_actions + int(cfg.plan_heads)


def init_params(key, cfg: ManoeuvreConfig, obs_dim: int, num_actions: int, num_types: int):
    """The manoeuvre ensemble: ensemble x C MLPs, each with outputs [horizons x actions] (and
    the plan's value per horizon, with plan heads, as an extra last "action")."""
    sizes = (obs_dim, *cfg.hidden, len(cfg.horizons_s) * num_outputs(cfg, num_actions))
    return networks.init_ensemble(key, num_nets(cfg, num_types), sizes, init_std=None)


def raw_outputs(params, obs, num_actions: int, num_types: int) -> jax.Array:
    """obs [..., obs_dim] -> [..., ensemble, horizons, actions, C] network outputs."""
    out = networks.q_values(params, obs)  # [..., H * A, E * C]
    lead = out.shape[:-2]
    n_h = out.shape[-2] // num_actions
    n_e = out.shape[-1] // num_types
    out = out.reshape(*lead, n_h, num_actions, n_e, num_types)
    return jnp.moveaxis(out, -2, -4)


def policy_value(q_params, obs) -> jax.Array:
    """V_c(obs) = Q_c(obs, a*) of the one-step heads, a* greedy on the total: [..., C]."""
    q = networks.q_values(q_params, obs)
    greedy = jnp.argmax(q.sum(-1), axis=-1)
    return jnp.take_along_axis(q, greedy[..., None, None], axis=-2)[..., 0, :]


def plan_gaps(cfg: ManoeuvreConfig, steps: tuple[int, ...], dt_s: float, params, q_params,
              obs, num_actions: int, num_types: int) -> jax.Array:
    """D_c(s, a, H) = V_c(s) - Q_c(s, a, H) of every ensemble member:
    [..., ensemble, horizons, actions, C] (positive: the plan beats holding a, for type c)."""
    out = raw_outputs(params, obs, num_outputs(cfg, num_actions), num_types)
    if cfg.plan_heads:  # gaps between the plan's H-step value and each held action's
        held, plan = out[..., :num_actions, :], out[..., num_actions:, :]
        if cfg.form == "advantage":  # both outputs are (V(s) - value) / (H dt)
            scale = jnp.asarray([k * dt_s for k in steps], out.dtype)
            return (held - plan) * scale[:, None, None]
        return plan - held
    if cfg.form == "advantage":
        scale = jnp.asarray([k * dt_s for k in steps], out.dtype)
        return out * scale[:, None, None]
    return policy_value(q_params, obs)[..., None, None, None, :] - out


# ---- the behaviour policy's holds -----------------------------------------------------------


def behaviour(key, greedy_or_eps_action, hold_action, hold_left, cfg: ManoeuvreConfig,
              longest: int, num_actions: int):
    """The action of one decision and its commitment: (action, hold_action, hold_left).

    hold_left counts the steps, this one included, for which the returned action is fixed;
    a hold under way continues (hold_left - 1), a free decision starts a hold with
    `hold_probability` (a uniform action for a uniform number of steps in [longest,
    2 longest]) and otherwise takes the given (epsilon-greedy) action for one step.
    """
    k_start, k_action, k_len = jax.random.split(key, 3)
    holding = hold_left > 1
    start = ~holding & (jax.random.uniform(k_start) < cfg.hold_probability)
    new_action = jax.random.randint(k_action, (), 0, num_actions)
    new_len = jax.random.randint(k_len, (), longest, 2 * longest + 1)
    action = jnp.where(holding, hold_action, jnp.where(start, new_action, greedy_or_eps_action))
    left = jnp.where(holding, hold_left - 1, jnp.where(start, new_len, 1))
    return action.astype(jnp.int32), action.astype(jnp.int32), left.astype(jnp.int32)


# ---- learning ----------------------------------------------------------------------------


def windows(buf, idx, h: int, plan: bool = False):
    """Validity and sums of the H-step windows starting at rows idx of a replay `buf`.

    A window is valid when its first row's action stays committed for h steps (`hold_left`),
    or with `plan` when every action in it was the greedy one (`Replay.greedy`), it lies inside
    one episode (no episode end before its last row) and within the rows written. Returns
    (valid [B], the window's last row [B])."""
    cap = buf.capacity
    available = jnp.mod(buf.pos - 1 - idx, cap) + 1
    valid = (available >= h) & (idx < buf.size)
    if plan:
        for j in range(h):
            valid = valid & buf.greedy[jnp.mod(idx + j, cap)]
    else:
        valid = valid & (buf.hold_left[idx] >= h)
    for j in range(h - 1):
        valid = valid & ~buf.episode_end[jnp.mod(idx + j, cap)]
    return valid, jnp.mod(idx + h - 1, cap)


def targets(target_q, buf, idx, h: int, gamma: float, cfg: ManoeuvreConfig, dt_s: float,
            plan: bool = False):
    """(valid [B], target [B, C] in the network's output units) for horizon h at rows idx:
    y_c = sum_j gamma^j r_c,j + gamma^h (1 - done) V_c(s_h), and for the advantage form
    (V_c(s) - y_c) / (h dt). V comes from the buffer where it stores a frozen policy's values,
    else from the target networks `target_q`."""
    valid, last = windows(buf, idx, h, plan)
    cap = buf.capacity
    rows = jnp.mod(idx[:, None] + jnp.arange(h)[None, :], cap)  # [B, h]
    disc = gamma ** jnp.arange(h, dtype=buf.reward.dtype)
    ret = jnp.einsum("bhc,h->bc", buf.reward[rows], disc)
    not_done = 1.0 - buf.terminated[last].astype(ret.dtype)
    stored = buf.value_next is not None
    v_end = buf.value_next[last] if stored else policy_value(target_q, buf.next_obs[last])
    y = ret + (gamma**h) * not_done[:, None] * v_end
    if cfg.form == "advantage":
        v_start = buf.value_obs[idx] if stored else policy_value(target_q, buf.obs[idx])
        y = (v_start - y) / (h * dt_s)
    return valid, jax.lax.stop_gradient(y)


def draw_windows(buf, key, target_q, cfg: ManoeuvreConfig, steps, gamma, dt_s, plan: bool):
    """(rows idx [B], weight [H, B], target [H, B, C]): the first `batch_size` of
    `oversample x batch_size` uniform draws that start a valid window of the shortest
    horizon (valid ones first, in draw order), each horizon's targets and weights (1 where
    its own window is valid, else 0)."""
    n = cfg.batch_size * cfg.oversample
    idx = jax.random.randint(key, (n,), 0, jnp.maximum(buf.size, 1))
    valid, _ = windows(buf, idx, min(steps), plan)
    idx = idx[jnp.argsort(~valid, stable=True)[: cfg.batch_size]]
    weights, ys = [], []
    for h in steps:
        ok, y = targets(target_q, buf, idx, h, gamma, cfg, dt_s, plan)
        weights.append(ok.astype(y.dtype))
        ys.append(y)
    return idx, jnp.stack(weights), jnp.stack(ys)


def sample_targets(buf, key, target_q, cfg: ManoeuvreConfig, steps, gamma, dt_s,
                   num_actions: int = 0):
    """One minibatch for every horizon: the first `batch_size` rows of `oversample x
    batch_size` uniform draws that start a valid window of the shortest horizon (valid ones
    first, in draw order), with each horizon's targets and weights (1 where its own window
    is valid, else 0): a dict of obs [B, obs_dim], action [B], weight [H, B], target
    [H, B, C]. With plan heads a second minibatch of greedy stretches follows, with the plan's
    output index `num_actions` as its action."""
    def draw(k, plan: bool):
        idx, weight, target = draw_windows(buf, k, target_q, cfg, steps, gamma, dt_s, plan)
        # the plan's outputs follow the held actions' (num_outputs)
        action = jnp.full_like(buf.action[idx], num_actions) if plan else buf.action[idx]
        return {"obs": buf.obs[idx], "action": action, "weight": weight, "target": target}

    batch = draw(key, False)
    if not cfg.plan_heads:
        return batch
    plan = draw(jax.random.fold_in(key, 1), True)
    return {k: jnp.concatenate([batch[k], plan[k]], axis=-1 if k == "weight" else (
        1 if k == "target" else 0)) for k in batch}


def losses(params, batch, num_actions: int, num_types: int):
    """Mean squared error per horizon [H] over its valid samples, all ensemble members and
    types (every member learns from the same samples); num_actions: the outputs per horizon
    (num_outputs)."""
    out = raw_outputs(params, batch["obs"], num_actions, num_types)  # [B, E, H, A, C]
    a = batch["action"][:, None, None, None, None]
    pred = jnp.take_along_axis(out, a, axis=3)[:, :, :, 0]  # [B, E, H, C]
    err = 0.5 * (pred - jnp.moveaxis(batch["target"], 0, 1)[:, None]) ** 2
    w = batch["weight"]  # [H, B]
    per_h = jnp.einsum("behc,hb->h", err, w) / err.shape[1]
    return per_h / jnp.maximum(w.sum(-1), 1.0)


def make_optimizer(cfg: ManoeuvreConfig) -> optax.GradientTransformation:
    return optax.adam(cfg.learning_rate)


def gradient_step(params, opt_state, optimizer, horizon_losses):
    """One step on the summed horizon losses, `horizon_losses(params) -> [H]`, shared by every
    agent type's heads: (params, opt_state, losses [H])."""
    (_, per_h), grads = jax.value_and_grad(
        lambda p: (lambda v: (v.sum(), v))(horizon_losses(p)), has_aux=True)(params)
    updates, opt_state = optimizer.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, per_h


def update(params, opt_state, batch, optimizer, num_actions: int, num_types: int):
    """One gradient step on the summed horizon losses: (params, opt_state, losses [H],
    share of the minibatch valid for each horizon [H])."""
    params, opt_state, per_h = gradient_step(
        params, opt_state, optimizer, lambda p: losses(p, batch, num_actions, num_types))
    return params, opt_state, per_h, batch["weight"].mean(-1)
