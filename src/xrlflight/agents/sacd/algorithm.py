"""SAC-D (MacGlashan et al. 2022): soft actor-critic with one value per reward type, top to
bottom.

Twin critics, each one network with C + 1 outputs: Q_c(s, a) of every reward type c and
Q_H(s, a), the value of the entropy bonus the policy will collect (alpha times its future
entropy), so that each reward type's value is its expected return alone and the soft value
SAC needs is their sum, Q_soft = sum_c Q_c + Q_H. An actor, a tanh-squashed Gaussian on the
action normalised to [-1, 1]; an automatic temperature alpha; target critics by Polyak
averaging. For a minibatch (s, a, r[C], s', done), a' ~ pi(.|s'):

    j      = argmin_i sum_k Qhat_i,k(s', a')         the twin with the lower total
    y_c    = r_c + gamma (1 - done) Qhat_j,c(s', a')             every type from that twin
    y_H    = gamma (1 - done) (Qhat_j,H(s', a') - alpha log pi(a'|s'))
    L_crit = sum_i sum_k mean_b 1/2 (Q_i,k(s, a) - y_k)^2        k over the C types and H
    L_act  = mean_b [alpha log pi(a~|s) - min_i sum_k Q_i,k(s, a~)],  a~ ~ pi(.|s) (reparam.)
    L_alph = mean_b [-log alpha (log pi(a~|s) + H_target)],       H_target = -action_dim

Taking the clipped target on the total (Haarnoja et al.'s min over twins, of the sum) and
every type's target from that one twin keeps the types' targets summing to the soft target
SAC would use. With n-step targets (`n_step = n`, from the replay's n-step rows: Sutton and
Barto 2018, section 7.1, uncorrected, as drDQN's) r_c is the discounted sum of the next m <= n
rewards and gamma becomes gamma^m; the entropy of the m - 1 actions in between is left out of
y_H (their bonus is alpha times a bounded entropy, about 1e-3 per step here, and y_H is no
reward type: no explanation reads it). The critic steps first, the actor on the new critics,
then the temperature. One Adam per part. `done` is true termination only (a time limit bootstraps).

Parameters (one dict): "actor" and "critic" (stacked MLPs, `agents/networks.py`),
"log_alpha", "action_low" and "action_high" (the spec's bounds: the physical action is
low + (a + 1) / 2 (high - low) of the normalised a) and "signs" [C + 1] (each output's sign
bound, `bounded_heads`; 0: none), and "reward_scale" where `sacd.reward_scale` is not 1 (the
critics learn scale x the rewards; the seam divides by it; absent at 1, so that files made
before it load as they were). Constants ride in the parameters so that every caller, and an
agent file, evaluates the same function; no optimiser touches them.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import optax

from xrlflight.agents import networks

# ---- parameters ------------------------------------------------------------------------------


def output_signs(cfg, reward_ranges, num_rewards: int) -> np.ndarray:
    """The sign bound of each critic output [C + 1]: the reward types' (from their per-step
    ranges) with `bounded_heads`, else 0; the entropy output is never bounded."""
    signs = np.zeros(num_rewards + 1, np.float32)
    if cfg.bounded_heads:
        if reward_ranges is None:
            raise ValueError("bounded heads need the reward types' ranges")
        for c, (lo, hi) in enumerate(reward_ranges):
            signs[c] = -1.0 if hi <= 0 else (1.0 if lo >= 0 else 0.0)
    return signs


def init_params(key, cfg, obs_dim: int, action_dim: int, num_rewards: int, reward_ranges=None,
                action_low=None, action_high=None) -> dict:
    """Fresh parameters: an actor obs -> hidden -> [mean, log_std] x action_dim, and two critics
    (obs, a) -> hidden -> C + 1; bounds default to [-1, 1] (the file's replace them)."""
    k_actor, k_critic = jax.random.split(key)
    hidden = tuple(cfg.hidden)
    low = np.full(action_dim, -1.0) if action_low is None else np.asarray(action_low)
    high = np.full(action_dim, 1.0) if action_high is None else np.asarray(action_high)
    params = {
        "actor": networks.init_ensemble(k_actor, 1, (obs_dim, *hidden, 2 * action_dim),
                                        cfg.init_std),
        "critic": networks.init_ensemble(k_critic, 2, (obs_dim + action_dim, *hidden,
                                                       num_rewards + 1), cfg.init_std),
        "log_alpha": jnp.asarray(np.log(cfg.sacd.initial_alpha), jnp.float32),
        "action_low": jnp.asarray(low, jnp.float32),
        "action_high": jnp.asarray(high, jnp.float32),
        "signs": jnp.asarray(output_signs(cfg, reward_ranges, num_rewards)),
    }
    if cfg.sacd.reward_scale != 1.0:
        params["reward_scale"] = jnp.asarray(cfg.sacd.reward_scale, jnp.float32)
    return params



def target_entropy(cfg, action_dim: int) -> float:
    t = cfg.sacd.target_entropy
    return -float(action_dim) if t is None else float(t)


# ---- the actor -------------------------------------------------------------------------------


def actor_head(params: dict, obs, log_std_min: float = -5.0, log_std_max: float = 2.0):
    """(mean [..., d], log_std [..., d]) of the Gaussian before the tanh; log_std squashed
    into [log_std_min, log_std_max] (as CleanRL's SAC)."""
    out = networks.q_values(params["actor"], obs)[..., 0]  # [..., 2d]
    d = out.shape[-1] // 2
    mean, raw = out[..., :d], out[..., d:]
    log_std = log_std_min + 0.5 * (log_std_max - log_std_min) * (jnp.tanh(raw) + 1.0)
    return mean, log_std


def squashed_sample(mean, log_std, noise):
    """(a = tanh(u) in (-1, 1), log pi(a)) for u = mean + std * noise: the Gaussian density
    of u times the tanh's Jacobian, log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))."""
    u = mean + jnp.exp(log_std) * noise
    gauss = -0.5 * noise**2 - log_std - 0.5 * jnp.log(2.0 * jnp.pi)
    jacobian = 2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u))
    return jnp.tanh(u), jnp.sum(gauss - jacobian, axis=-1)


def sample(key, params: dict, obs, cfg):
    """A sampled normalised action [..., d] and its log-probability [...]."""
    mean, log_std = actor_head(params, obs, cfg.sacd.log_std_min, cfg.sacd.log_std_max)
    return squashed_sample(mean, log_std, jax.random.normal(key, mean.shape))


def mean_action(params: dict, obs) -> jax.Array:
    """The deterministic command tanh(mean), normalised [..., d] (the log_std bounds do not
    change the mean)."""
    return jnp.tanh(actor_head(params, obs)[0])


def to_physical(a, params: dict):
    low, high = params["action_low"], params["action_high"]
    return low + 0.5 * (a + 1.0) * (high - low)


def to_normalised(action, params: dict):
    low, high = params["action_low"], params["action_high"]
    return 2.0 * (action - low) / (high - low) - 1.0


# ---- the critics -----------------------------------------------------------------------------


def critic_values(critic, signs, obs, a) -> jax.Array:
    """[..., 2, C + 1]: both twins' values of the normalised actions a [..., d] at obs."""
    x = jnp.concatenate([obs, a.astype(obs.dtype)], axis=-1)
    q = jnp.swapaxes(networks.q_values(critic, x), -1, -2)  # [..., twins, outputs]
    sign = jax.lax.stop_gradient(signs)
    return jnp.where(sign == 0, q, sign * jax.nn.softplus(sign * q))


def lower_total(q) -> jax.Array:
    """[..., C + 1] of the twin whose summed value is the lower (q: [..., 2, C + 1])."""
    j = jnp.argmin(q.sum(-1), axis=-1)
    return jnp.take_along_axis(q, j[..., None, None], axis=-2)[..., 0, :]


def td_targets(params: dict, target_critic, batch: dict, key, cfg) -> jax.Array:
    """y [B, C + 1] (module doc): the reward types' and the entropy bonus's targets, the
    rewards times `reward_scale` (the critics' units)."""
    a2, logp2 = sample(key, params, batch["next_obs"], cfg)
    q2 = lower_total(critic_values(target_critic, params["signs"], batch["next_obs"], a2))
    alpha = jnp.exp(params["log_alpha"])
    bonus = jnp.concatenate([jnp.zeros_like(batch["reward"]), (-alpha * logp2)[:, None]], -1)
    r = batch["reward"] if "reward_scale" not in params else batch["reward"] * params[
        "reward_scale"]
    reward = jnp.concatenate([r, jnp.zeros_like(logp2)[:, None]], -1)
    not_done = 1.0 - batch["terminated"].astype(q2.dtype)
    discount = batch.get("discount", jnp.asarray(cfg.gamma, q2.dtype))  # gamma^m for n-step
    return reward + (discount * not_done)[..., None] * (q2 + bonus)


def critic_losses(critic, params: dict, y, batch: dict) -> jax.Array:
    """[C + 1]: each output's loss, summed over the twins (mean over the batch)."""
    a = to_normalised(batch["action"], params)
    q = critic_values(critic, params["signs"], batch["obs"], a)  # [B, 2, C + 1]
    return (0.5 * (q - y[:, None, :]) ** 2).mean(0).sum(0)


def actor_loss(actor, params: dict, critic, obs, key, cfg):
    """(L_act, log pi [B]) at fresh reparameterised actions (module doc)."""
    a, logp = sample(key, params | {"actor": actor}, obs, cfg)
    q = critic_values(critic, params["signs"], obs, a).sum(-1)  # [B, 2]
    alpha = jax.lax.stop_gradient(jnp.exp(params["log_alpha"]))
    return jnp.mean(alpha * logp - q.min(-1)), logp


def alpha_loss(log_alpha, logp, entropy_target: float):
    """L_alph: its gradient raises alpha while the policy's entropy (-log pi) is below the
    target, and lowers it above."""
    return -jnp.mean(log_alpha * (jax.lax.stop_gradient(logp) + entropy_target))


# ---- the update ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Optimizers:
    """One Adam per part; `init(params)` is what a warm start asks of an optimizer."""

    actor: optax.GradientTransformation
    critic: optax.GradientTransformation
    alpha: optax.GradientTransformation

    def init(self, params: dict) -> dict:
        return {"actor": self.actor.init(params["actor"]),
                "critic": self.critic.init(params["critic"]),
                "alpha": self.alpha.init(params["log_alpha"])}


def make_optimizers(cfg) -> Optimizers:
    s = cfg.sacd
    adam = lambda lr: optax.adam(cfg.learning_rate if lr is None else lr,  # noqa: E731
                                 eps=cfg.adam_eps)
    return Optimizers(actor=adam(s.actor_learning_rate), critic=adam(None),
                      alpha=adam(s.alpha_learning_rate))


def update(params: dict, target_critic, opt_state: dict, batch: dict, key, cfg,
           optimizers: Optimizers):
    """One step of the critics, the actor and the temperature. Returns (params, opt_state,
    losses [C] of the reward types, extra [4]: the entropy critic's loss, the actor's loss,
    alpha, the policy's entropy estimate -mean log pi)."""
    k_target, k_actor = jax.random.split(key)
    y = jax.lax.stop_gradient(td_targets(params, target_critic, batch, k_target, cfg))
    (_, per_output), g_critic = jax.value_and_grad(
        lambda c: (lambda v: (v.sum(), v))(critic_losses(c, params, y, batch)), has_aux=True
    )(params["critic"])
    upd, s_critic = optimizers.critic.update(g_critic, opt_state["critic"], params["critic"])
    critic = optax.apply_updates(params["critic"], upd)

    frozen = jax.lax.stop_gradient(critic)
    (l_act, logp), g_actor = jax.value_and_grad(actor_loss, has_aux=True)(
        params["actor"], params, frozen, batch["obs"], k_actor, cfg)
    upd, s_actor = optimizers.actor.update(g_actor, opt_state["actor"], params["actor"])
    actor = optax.apply_updates(params["actor"], upd)

    log_alpha, s_alpha = params["log_alpha"], opt_state["alpha"]
    if cfg.sacd.learn_alpha:
        d = params["action_low"].shape[-1]
        g_alpha = jax.grad(alpha_loss)(log_alpha, logp, target_entropy(cfg, d))
        upd, s_alpha = optimizers.alpha.update(g_alpha, s_alpha, log_alpha)
        log_alpha = optax.apply_updates(log_alpha, upd)

    new = params | {"actor": actor, "critic": critic, "log_alpha": log_alpha}
    state = {"actor": s_actor, "critic": s_critic, "alpha": s_alpha}
    extra = jnp.stack([per_output[-1], l_act, jnp.exp(log_alpha), -jnp.mean(logp)])
    return new, state, per_output[:-1], extra


def polyak(params: dict, target_critic, tau: float):
    """target <- tau * online + (1 - tau) * target, the critics only."""
    return jax.tree_util.tree_map(lambda p, t: tau * p + (1.0 - tau) * t, params["critic"],
                                  target_critic)
