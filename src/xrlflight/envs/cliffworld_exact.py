"""Exact decomposed action values of CliffWorld by dynamic programming.

The transition model is read off the functional core itself (`cliffworld.step`, vmapped over
every cell and action), so it cannot drift from the environment. Then:

1. value iteration on the summed reward gives Q*(s, a) and the optimal policy pi;
2. policy evaluation per reward type gives Q_c(s, a) = r_c(s, a) + gamma * Q_c(s', pi(s')),
   with no bootstrap when s' is grey (terminal); sum_c Q_c = Q*.

Ties on the total (within `TIE_TOL`) are broken deterministically: first prefer the action
whose episode under pi ends in fewer steps, then the lower action index (Up < Down < Left <
Right). With gamma = 0.99 no white cell has a tie. With gamma = 1 the only tie is (1,2), where
Up, Down and Right are all worth 0; the rule picks Down (it ends the episode at once), as the
agents of Figure 3.9 did, and it is also the gamma -> 1 limit of the discounted optimum.

The 50-step time limit is ignored: it is a truncation, not part of the MDP (the learners
bootstrap through it), and the optimal policy ends every episode within 8 steps from any white
cell, far inside the limit, so the limit never binds on the optimal path.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs import cliffworld as cw

TIE_TOL = 1e-9


@jax.jit
def _all_transitions(params: cw.CliffWorldParams):
    rows, cols = params.terminal.shape
    cells = jnp.arange(rows * cols, dtype=jnp.int32)
    actions = jnp.arange(params.action_deltas.shape[0], dtype=jnp.int32)
    key = jax.random.key(0)

    def one(index, action):
        state = cw.CliffWorldState(row=index // cols, col=index % cols, t=jnp.int32(0))
        new, _, reward, terminated, _ = cw.step(key, state, action, params)
        return new.row * cols + new.col, reward, terminated

    return jax.vmap(jax.vmap(one, in_axes=(None, 0)), in_axes=(0, None))(cells, actions)


def transition_model(
    params: cw.CliffWorldParams | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Deterministic model from the core: next_index [S, A] int, reward [S, A, C], terminal [S, A].

    S = 20 cells (row-major), A = 4 actions, C = 6 reward types. Rows of grey cells are
    filled in too but never used.
    """
    params = params or cw.make_params()
    next_index, reward, terminal = jax.device_get(_all_transitions(params))
    return np.asarray(next_index), np.asarray(reward, np.float64), np.asarray(terminal)


Model = tuple[np.ndarray, np.ndarray, np.ndarray]


def _white_mask(params: cw.CliffWorldParams) -> np.ndarray:
    return ~np.asarray(params.terminal).reshape(-1)


def _optimal_total_q(gamma: float, model: Model, white: np.ndarray) -> np.ndarray:
    """Q*(s, a) of the summed reward [S, A] by value iteration (NaN rows for grey cells)."""
    next_index, reward, terminal = model
    total = reward.sum(axis=-1)
    cont = np.where(terminal, 0.0, gamma)
    v = np.zeros(len(white))
    for _ in range(100_000):
        q = total + cont * v[next_index]
        v_new = np.where(white, q.max(axis=1), 0.0)
        if np.max(np.abs(v_new - v)) < 1e-13:
            break
        v = v_new
    else:  # pragma: no cover - cannot happen for gamma <= 1 on this world
        raise RuntimeError("value iteration did not converge")
    q = total + cont * v_new[next_index]
    q[~white] = np.nan
    return q


def _policy_from_q(q_total: np.ndarray, model: Model, white: np.ndarray) -> np.ndarray:
    """Greedy policy [S] with the tie rule of the module docstring (-1 for grey cells)."""
    next_index, _, terminal = model
    best = np.nanmax(np.where(white[:, None], q_total, -np.inf), axis=1)
    optimal = white[:, None] & (q_total >= best[:, None] - TIE_TOL)
    # Fewest steps to the end among optimal actions (a shortest-path fixed point).
    steps = np.where(white, np.inf, 0.0)
    for _ in range(len(white) + 1):
        via = 1.0 + np.where(terminal, 0.0, steps[next_index])
        steps = np.where(white, np.where(optimal, via, np.inf).min(axis=1), 0.0)
    via = 1.0 + np.where(terminal, 0.0, steps[next_index])
    score = np.where(optimal, via, np.inf)
    policy = np.argmin(score, axis=1)  # argmin takes the lowest index among equals
    return np.where(white, policy, -1)


def _evaluate(policy: np.ndarray, gamma: float, model: Model, white: np.ndarray) -> np.ndarray:
    """Q_c(s, a) [S, A, C] of a deterministic proper policy by a linear solve per type."""
    next_index, reward, terminal = model
    n = len(white)
    idx = np.flatnonzero(white)
    pol = policy[idx]
    # V_c(s) = r_c(s, pi(s)) + gamma * [s' white] V_c(s') on white cells.
    p = np.zeros((len(idx), n))
    cont = ~terminal[idx, pol]
    p[np.arange(len(idx))[cont], next_index[idx, pol][cont]] = 1.0
    p = p[:, idx]
    r = reward[idx, pol]  # [W, C]
    v_white = np.linalg.solve(np.eye(len(idx)) - gamma * p, r)
    v = np.zeros((n, reward.shape[-1]))
    v[idx] = v_white
    q = reward + np.where(terminal, 0.0, gamma)[..., None] * v[next_index]
    q[~white] = np.nan
    return q


def _solve(gamma: float, params: cw.CliffWorldParams | None) -> tuple[np.ndarray, np.ndarray]:
    """(policy [S], Q_c [S, A, C]) for one discount."""
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1], got {gamma}")
    params = params or cw.make_params()
    model = transition_model(params)
    white = _white_mask(params)
    policy = _policy_from_q(_optimal_total_q(gamma, model, white), model, white)
    return policy, _evaluate(policy, gamma, model, white)


def exact_policy(gamma: float = 0.99, params: cw.CliffWorldParams | None = None) -> np.ndarray:
    """Optimal action per cell, int [4, 5] (-1 on grey cells), ties broken as documented."""
    shape = (params or cw.make_params()).terminal.shape
    return _solve(gamma, params)[0].reshape(shape)


def exact_q(gamma: float = 0.99, params: cw.CliffWorldParams | None = None) -> np.ndarray:
    """Decomposed Q_c(s, a) of the optimal policy, float64 [4, 5, 4 actions, 6 types].

    NaN on grey cells. Summing over the last axis gives the optimal Q* of the total reward.
    """
    shape = (params or cw.make_params()).terminal.shape
    q = _solve(gamma, params)[1]
    return q.reshape(*shape, *q.shape[1:])


def format_policy(policy: np.ndarray) -> str:
    """The policy grid as text; grey cells show as '#'."""
    lines = []
    for r, row in enumerate(policy):
        names = [cw.ACTION_NAMES[a] if a >= 0 else "#" for a in row]
        lines.append(f"row {r}: " + " ".join(f"{n:<5}" for n in names).rstrip())
    return "\n".join(lines)
