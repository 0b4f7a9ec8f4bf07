"""Verified explanations: predicted Q-values against what the environment then does.

For a decision in state s and an action a, the realised decomposed value of the agent's greedy
policy is measured by simulation from a copy of s: take a once, then act greedily to the end
of the episode, and add the discounted bootstrap of the agent's own Q at the time limit,
exactly as the training target treats a truncation (a true termination adds nothing):

    Qreal_c(s, a) = sum_{k=0}^{K-1} gamma^k r_c,k  +  gamma^K Q_c(s_K, a*(s_K)) [if truncated]

All rollouts of a flight (every step x every action) run at once: one compiled scan, vmapped
over the rollouts, with finished rollouts masked.

Two targets (`mode`):
- "realised": the flight's own future, as above. Right where the agent's observation
  determines the future; where it does not (a reference beyond its preview), one flight is
  one draw of the futures the agent cannot tell apart, and its realised value is a noisy
  target whose noise no agent can learn away.
- "expected": the same value averaged over K continuations of each decision's future that
  are consistent with everything the agent observed, drawn from its training distribution
  (the environment's `continuations`, e.g. `xrlflight.envs.citation_continuations`); every
  action of a decision rolls out on the same K continuations (common random numbers), so the
  comparisons between actions carry no noise of their own. What a Q-value claims is this
  expectation. An environment without `continuations` and without references has a
  determined future (its expected value is its realised value); one with references but no
  `continuations` is refused in this mode.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.agents import rollout
from xrlflight.envs import bridge, registry
from xrlflight.envs.core import FunctionalEnv

N_GROUPS = 8  # rollouts sorted by length into equal-size groups: one compiled shape
MODES = ("realised", "expected")
DEFAULT_CONTINUATIONS = 16
MAX_CONTINUATIONS = 1024  # as the command-line options (cli/common.py)


@partial(jax.jit, static_argnames=("sum_rewards", "hold_steps"))
def _realised(agent, env: FunctionalEnv, start_states, first_actions, gamma, horizon, *,
              sum_rewards, hold_steps=1):
    return rollout.discounted_returns(
        env, agent, start_states, first_actions, gamma, horizon, sum_rewards=sum_rewards,
        hold_steps=hold_steps,
    )


def realised_q(
    env: FunctionalEnv,
    agent,
    start_states,
    first_actions,
    gamma: float,
    horizon: int,
    *,
    decomposed: bool = True,
    group_by=None,
    hold_steps: int = 1,
) -> np.ndarray:
    """Realised Q [N, C] of the greedy policy after taking first_actions[i] in start_states[i]
    (held for `hold_steps` steps: the value of a manoeuvre). agent: the seam's Agent
    (`TrainedAgent.agent`; bare drDQN parameters are read as such).

    horizon: the most steps any rollout can need (e.g. the episode length). group_by: optional
    [N] remaining-steps bound per rollout; rollouts are then sorted by it and run in
    N_GROUPS equal-size groups, each stopping when its longest rollout ends (same results,
    less work for late starts, one compiled shape); more groups where the environment's
    spec bounds its batch (`max_batch`).
    """
    first_actions = jnp.asarray(first_actions)
    if not jnp.issubdtype(first_actions.dtype, jnp.floating):  # a continuous agent's commands
        first_actions = first_actions.astype(jnp.int32)
    n = first_actions.shape[0]

    def run(states, actions):
        total, alive = _realised(
            agent, env, states, actions, gamma, horizon, sum_rewards=not decomposed,
            hold_steps=int(hold_steps),
        )
        _check_finished(alive)
        return np.asarray(total)

    limit = env.spec.max_batch
    if (group_by is None or n <= N_GROUPS) and (limit is None or n <= limit):
        return run(start_states, first_actions)
    if group_by is None:
        group_by = np.zeros(n)
    # more groups where the environment bounds its batch (live simulators on the host)
    groups = max(N_GROUPS, -(-n // limit)) if limit is not None else N_GROUPS
    order = np.argsort(np.asarray(group_by), kind="stable")
    size = -(-n // groups)
    out = None
    for g in range(groups):
        idx = order[g * size : (g + 1) * size]
        if idx.size == 0:
            break
        padded = np.concatenate([idx, np.full(size - idx.size, idx[0])])  # one shape for all
        sub_states = jax.tree_util.tree_map(lambda a, p=padded: a[p], start_states)
        total = run(sub_states, first_actions[padded])[: idx.size]
        if out is None:
            out = np.zeros((n, total.shape[-1]), np.float32)
        out[idx] = total
    return out


def _check_finished(alive) -> None:
    if np.any(np.asarray(alive) > 0):
        raise ValueError("a rollout did not reach the end of its episode within the horizon")


@dataclass(frozen=True)
class FlightVerification:
    """Predicted and realised values over a flight: arrays indexed [step, action, type]."""

    predicted: np.ndarray  # [n, A, C]
    realised: np.ndarray  # [n, A, C]
    greedy: np.ndarray  # [n]
    t_s: np.ndarray  # [n]
    q_names: tuple[str, ...]
    mode: str = "realised"  # the target: "realised" (this flight) or "expected" (module doc)
    continuations: int = 1  # K of the expected mode (1: the flight itself)
    exact: np.ndarray | None = None  # [n] expected mode: continuations from consistent
    # training profiles (True) or spliced (False); None in realised mode
    signs: tuple[float, ...] | None = None  # per Q-type: -1 never positive, +1 never
    # negative, 0 either (from the reward ranges of the spec); None: unknown
    # The manoeuvre horizon compared (flights/manoeuvre_values.py): None is the thesis's
    # one-step comparison; else entry [k, a] of predicted and realised is, at the greedy
    # action, the plan's value and, at every other action a, that of holding a for
    # horizon_s and then following the plan
    horizon_s: float | None = None
    uncertain: np.ndarray | None = None  # [n, A] comparisons within the agent's uncertainty
    unresolved: np.ndarray | None = None  # [n, A, C] types whose difference lies within it


def _signs(agent) -> tuple[float, ...]:
    return agent.q_signs


def _check_request(mode: str, continuations) -> None:
    """The mode and the number of continuations of a verification, checked before any work."""
    if mode not in MODES:
        raise ValueError(f"verification mode must be one of {', '.join(MODES)}, got {mode!r}")
    if isinstance(continuations, bool) or not isinstance(continuations, int | np.integer) or not (
            1 <= continuations <= MAX_CONTINUATIONS):
        raise ValueError(
            f"continuations must be a whole number from 1 to {MAX_CONTINUATIONS} (the time "
            f"and memory grow with it), got {continuations!r}"
        )


def verify_flight(
    agent, flight, *, mode: str = "realised", continuations: int = DEFAULT_CONTINUATIONS,
    seed: int = 0, horizon_s: float | None = None, learned=None,
) -> FlightVerification:
    """Realised (or expected, `mode`) Q for every decision and action of a recorded flight.

    At the greedy action the rollout is the recorded flight itself, so those values follow
    from the flight's rewards by the backward recursion Qreal(s_t, a*) = r_t + gamma
    Qreal(s_t+1, a*), ending in the time-limit bootstrap; only the other actions are rolled out
    (from the recorded environment states). The expected mode rolls out every action on
    `continuations` futures drawn with `seed` (module doc). With `horizon_s` the other actions
    are held for that long before the policy takes over, and the predicted values are the
    agent's learned manoeuvre values (flights/manoeuvre_values.py; `learned`: those values
    where the caller has them already, `manoeuvre_values.learned(agent, flight, horizon_s)`).
    """
    _check_request(mode, continuations)
    from xrlflight.flights import manoeuvre_values

    if learned is None:
        learned = manoeuvre_values.learned(agent, flight, horizon_s)
    v = _verify(agent, flight, mode, continuations, seed, learned.horizon_steps,
                _candidates(flight, learned.commands))
    unc = manoeuvre_values.uncertainty(agent, learned)
    return dataclasses.replace(
        v, predicted=learned.q[: flight.n_steps], horizon_s=learned.horizon_s,
        uncertain=unc.comparison[: flight.n_steps], unresolved=unc.types[: flight.n_steps],
    )


def simulated_values(agent, flight, *, mode: str = "expected", continuations: int = 8,
                     seed: int = 0, hold_steps: int = 1) -> FlightVerification:
    """The simulated values alone, for any hold (not only a learned horizon): every other
    action held for `hold_steps` steps, then the policy; `predicted` is the flight's one-step
    Q. What a perfect critic could state at a horizon (docs/results/manoeuvres/true_gaps.py)."""
    _check_request(mode, continuations)
    if not 1 <= hold_steps <= flight.env.max_steps:
        raise ValueError(
            f"hold_steps must be from 1 to {flight.env.max_steps} steps, got {hold_steps}")
    if not agent.continuous:
        return _verify(agent, flight, mode, continuations, seed, int(hold_steps),
                       _candidates(flight, None))
    from xrlflight.flights import manoeuvre_values

    # its plan's command and the held alternatives, valued by its critics
    step = manoeuvre_values.learned(agent, flight, None)
    v = _verify(agent, flight, mode, continuations, seed, int(hold_steps),
                _candidates(flight, step.commands))
    return dataclasses.replace(v, predicted=step.q[: flight.n_steps])


@dataclass(frozen=True)
class _Candidates:
    """What a decision compares: the chosen candidate [n] and the number of candidates; a
    discrete agent's candidates are its actions (first actions are their indices), a
    continuous one's are command vectors [n, A, d] (the plan's first)."""

    chosen: np.ndarray
    count: int
    commands: np.ndarray | None = None

    def first_actions(self, steps, which):
        """The rollouts' first actions for decisions `steps` and candidates `which`."""
        if self.commands is None:
            return np.asarray(which)
        return self.commands[np.asarray(steps), np.asarray(which)].astype(np.float32)

    def others(self, decisions) -> np.ndarray:
        """[len(decisions), count - 1]: every candidate but the chosen one, in order."""
        return np.array([[a for a in range(self.count) if a != self.chosen[i]]
                         for i in decisions]).reshape(len(decisions), self.count - 1)


def _candidates(flight, commands) -> _Candidates:
    n = flight.n_steps
    if commands is None:
        return _Candidates(np.asarray(flight.action), flight.env.num_actions)
    return _Candidates(np.zeros(n, int), commands.shape[1], np.asarray(commands)[:n])


def check_replay(flight) -> None:
    """ValueError unless a flight on an environment whose states are re-simulated from the
    episode's seed and actions (a foreign Gymnasium one, `envs/bridge.py`; a Box2D world
    cannot be copied) replays exactly: else every value verified would be another episode's."""
    env = flight.env
    if not bridge.is_replayed(env):
        return
    seed = int(np.asarray(flight.states.seed)[0])
    at = bridge.replay_mismatch(env, seed, np.asarray(flight.action), np.asarray(flight.obs))
    if at is not None:
        raise ValueError(
            f"cannot verify on {env.spec.name}: re-simulating the episode from its seed "
            f"({seed}) and its {flight.n_steps} actions gives another observation at step "
            f"{at}; verification re-simulates the states it compares, so it needs an "
            "environment whose reset(seed=...) and actions determine its episode")


def _verify(agent, flight, mode, continuations, seed, hold: int,
            cands: _Candidates) -> FlightVerification:
    check_replay(flight)
    if mode == "expected":
        entry = registry.entry(agent.config.env)
        if entry.continuations is not None:
            return _verify_expected(agent, flight, entry, continuations, seed, hold, cands)
        if flight.env.spec.references:  # a reference ahead that nothing here can draw
            raise ValueError(
                f"the {flight.env.spec.name} environment draws no continuations of its "
                "reference, so its expected values cannot be computed; verify in the "
                "realised mode (--mode realised, --verify-mode realised)"
            )
    env = flight.env
    gamma = agent.config.agent.gamma
    n, n_act = flight.n_steps, cands.count
    greedy = cands.chosen
    steps = np.repeat(np.arange(n), n_act - 1)
    actions = cands.others(np.arange(n)).reshape(-1)
    states = jax.tree_util.tree_map(lambda a: jnp.asarray(np.asarray(a)[steps]), flight.states)
    others = realised_q(
        env,
        agent.agent,
        states,
        cands.first_actions(steps, actions),
        gamma,
        env.max_steps,
        decomposed=agent.decomposed,
        group_by=env.max_steps - steps,
        hold_steps=hold,
    )
    real = np.zeros((n, n_act, others.shape[-1]))
    real[steps, actions] = others
    rewards = flight.reward if agent.decomposed else flight.reward.sum(-1, keepdims=True)
    q_end = flight.q[n]
    # the bootstrap at the time limit (the policy's value); nothing after a true termination
    end = 0 if cands.commands is not None else q_end.sum(-1).argmax()
    value = np.zeros(q_end.shape[-1]) if flight.terminated else q_end[end]
    for t in range(n - 1, -1, -1):
        value = rewards[t] + gamma * value
        real[t, greedy[t]] = value
    return FlightVerification(
        predicted=flight.q[:n],
        realised=real,
        greedy=np.asarray(greedy),
        t_s=flight.t_s[:n],
        q_names=agent.q_names,
        signs=_signs(agent),
    )


def _verify_expected(agent, flight, entry, k: int, seed: int, hold: int,
                     cands: _Candidates) -> FlightVerification:
    env = flight.env
    n, n_act = flight.n_steps, cands.count
    decisions = jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], flight.states)
    cont = entry.continuations(agent.config.env_config)(env, decisions, k, seed)
    # The alternatives: each distinct (decision, continuation) rolled out once per action
    # other than the greedy one, averaged with the number of draws that chose it.
    pairs, first, counts = np.unique(
        np.stack([np.repeat(np.arange(n), k), cont.draw_id.reshape(-1)], 1), axis=0,
        return_index=True, return_counts=True,
    )
    greedy = cands.chosen
    js = first % k  # the first draw j of each pair (flat index i * k + j)
    alts = cands.others(pairs[:, 0])
    steps = np.repeat(pairs[:, 0], n_act - 1)
    draws = np.repeat(js, n_act - 1)
    env_k = dataclasses.replace(env, params=cont.params)

    def roll(steps, draws, actions, hold_steps=1):
        states = jax.tree_util.tree_map(lambda a: jnp.asarray(np.asarray(a)[steps, draws]),
                                        cont.states)
        return realised_q(
            env_k, agent.agent, states, cands.first_actions(steps, actions),
            agent.config.agent.gamma, env.max_steps,
            decomposed=agent.decomposed, group_by=env.max_steps - steps, hold_steps=hold_steps,
        )

    values = np.zeros((pairs.shape[0], n_act, flight.q.shape[-1]))
    values[np.repeat(np.arange(pairs.shape[0]), n_act - 1), alts.reshape(-1)] = roll(
        steps, draws, alts.reshape(-1), hold
    )
    values[np.arange(pairs.shape[0]), greedy[pairs[:, 0]]] = _greedy_on_continuations(
        flight, agent, pairs, js, roll, greedy
    )
    expected = np.zeros((n, n_act, values.shape[-1]))
    np.add.at(expected, pairs[:, 0], values * (counts / k)[:, None, None])
    return FlightVerification(
        predicted=flight.q[:n],
        realised=expected,
        greedy=np.asarray(greedy),
        t_s=flight.t_s[:n],
        q_names=agent.q_names,
        mode="expected",
        continuations=k,
        exact=np.asarray(cont.exact),
        signs=_signs(agent),
    )


def _greedy_on_continuations(flight, agent, pairs, js, roll, greedy) -> np.ndarray:
    """The greedy action's value for every (decision i, continuation c) pair [P, C].

    A continuation c drawn for decisions i0..i1 (consecutive) agrees with the flown reference
    as far as the agent saw at i1, so from s_i0 to s_i1 the agent sees what it saw in flight,
    acts as it did and earns the recorded rewards: one rollout from s_i1 under c gives
    V_c(s_i1), and V_c(s_i) = r_i + gamma V_c(s_i+1) back to i0 (as `verify_flight` does
    along the flight itself).
    """
    gamma = agent.config.agent.gamma
    rewards = flight.reward if agent.decomposed else flight.reward.sum(-1, keepdims=True)
    # runs of consecutive decisions sharing a continuation: pairs are sorted by (i, c)
    order = np.lexsort((pairs[:, 0], pairs[:, 1]))  # by c, then i
    runs = []
    start = 0
    for m in range(1, order.size + 1):
        if (m == order.size or pairs[order[m], 1] != pairs[order[m - 1], 1]
                or pairs[order[m], 0] != pairs[order[m - 1], 0] + 1):
            runs.append(order[start:m])
            start = m
    last = np.array([r[-1] for r in runs])
    ends = roll(pairs[last, 0], js[last], greedy[pairs[last, 0]])
    out = np.zeros((pairs.shape[0], ends.shape[-1]))
    for run, value in zip(runs, ends, strict=True):
        out[run[-1]] = value
        for m in run[-2::-1]:
            value = rewards[pairs[m, 0]] + gamma * value
            out[m] = value
    return out
