"""Agent steps per second of the compiled, batched aircraft step vs a plain numpy loop.

Run: ./run python benchmarks/env_throughput.py
Prints steps/s for 1 and 4096 aircraft with the compiled batched step (lax.scan over 600
steps, vmapped), the same model stepped one aircraft at a time in plain numpy, and the ratios.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.envs import citation
from xrlflight.envs import citation_model as model


def compiled_rollout(n_aircraft: int, n_steps: int):
    params = citation.make_params(reference="training")

    @jax.jit
    def rollout(key):
        keys = jax.random.split(key, n_aircraft)
        states, _ = citation.batched_reset(keys, params)

        def body(carry, k):
            states, acc = carry
            actions = jax.random.randint(k, (n_aircraft,), 0, 3)
            states, obs, reward, _, _ = citation.batched_step(keys, states, actions, params)
            return (states, acc + reward.sum() + obs.sum()), None

        (states, acc), _ = jax.lax.scan(
            body, (states, jnp.zeros(())), jax.random.split(key, n_steps)
        )
        return acc

    rollout(jax.random.PRNGKey(0)).block_until_ready()  # compile
    best = np.inf
    for r in range(3):
        t = time.perf_counter()
        rollout(jax.random.PRNGKey(r + 1)).block_until_ready()
        best = min(best, time.perf_counter() - t)
    return n_aircraft * n_steps / best


def numpy_loop(n_steps: int) -> float:
    """The same model and rewards, one aircraft, a plain Python/numpy loop."""
    phi, gam = model.discretise()
    gam = gam[:, 0]
    c, d = model.C, model.D[:, 0]
    y0 = model.TRIM.output_offsets()
    ref = np.asarray(citation.make_params(reference="scenario-1").theta_ref_rad[0], float)
    rng = np.random.default_rng(0)
    deltas = np.deg2rad([-0.1, 0.0, 0.1])
    best = np.inf
    for _ in range(3):
        x = np.zeros(6)
        de = 0.0
        t = time.perf_counter()
        acc = 0.0
        for k in range(n_steps):
            de = np.clip(
                de + deltas[rng.integers(3)], np.deg2rad(-15 + 1.632), np.deg2rad(15 + 1.632)
            )
            x = phi @ x + gam * de
            y = y0 + c @ x + d * de
            err = ref[min(k + 1, ref.size - 1)] + y0[3] - y[3]
            r = np.array(
                [
                    min(max(-abs(err / np.deg2rad(30)), -1), 0),
                    0.0 if 0.7 <= y[5] <= 1.3 else -0.3,
                    0.0 if y[4] >= 1900 else -0.6,
                ]
            )
            if y[4] >= 1915:
                r = r * 10
            acc += r.sum()
        best = min(best, time.perf_counter() - t)
    return n_steps / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=600)
    args = ap.parse_args()
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; {args.steps} steps per aircraft")
    ref = numpy_loop(args.steps * 5)
    print(f"numpy loop, 1 aircraft:        {ref:12,.0f} steps/s  (reference)")
    for n in (1, 4096):
        sps = compiled_rollout(n, args.steps)
        print(f"compiled batched, {n:5d} aircraft: {sps:12,.0f} steps/s  ({sps / ref:8.1f}x numpy)")


if __name__ == "__main__":
    main()
