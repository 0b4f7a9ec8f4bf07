"""Verifying a whole 30 s flight at a manoeuvre horizon, on one core, beside the one-step
verification of the same flight in the same run.

Run: ./run python benchmarks/verify_manoeuvres.py [--agent NAME|PATH] [--horizon SECONDS]
The expected mode with K = 16 continuations (what `xrlflight verify` and the viewer judge
against) at the agent's default horizon (or --horizon), against the thesis's one-step
comparison; the numerical core is held to one thread (the target: under 30 s on one core).
"""

from __future__ import annotations

import os

# one core: XLA's thread pool held to one thread before JAX starts
os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                           + " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

import argparse
import time

import jax

from xrlflight.flights.flight import fly
from xrlflight.flights.manoeuvre_values import default_horizon, horizon_name, parse_horizon
from xrlflight.flights.verify import verify_flight
from xrlflight.runs.agent_file import load_agent


def timed(agent, flight, k, horizon):
    verify_flight(agent, flight, mode="expected", continuations=k, horizon_s=horizon)  # compile
    best = float("inf")
    for _ in range(2):
        t = time.perf_counter()
        verify_flight(agent, flight, mode="expected", continuations=k, horizon_s=horizon)
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--agent", help="agent (default: the shipped default agent)")
    ap.add_argument("--reference", default="scenario-2")
    ap.add_argument("--horizon", default=None, help="seconds, or 'step' (default: the agent's)")
    ap.add_argument("--continuations", type=int, default=16)
    args = ap.parse_args()
    agent = load_agent(args.agent)
    horizon = default_horizon(agent) if args.horizon is None else parse_horizon(args.horizon)
    flight = fly(agent, args.reference)
    k = args.continuations
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}, one thread; {flight.n_steps} "
          f"decisions of {flight.reference}, expected mode, K = {k}")
    step_s = timed(agent, flight, k, None)
    print(f"one-step comparison:           {step_s:7.2f} s")
    if horizon is None:
        print("the agent has no manoeuvre heads: nothing more to time")
        return
    man_s = timed(agent, flight, k, horizon)
    print(f"manoeuvres of {horizon_name(horizon, None):<16} {man_s:7.2f} s "
          f"({'meets' if man_s < 30 else 'misses'} the 30 s target)")
    print(f"ratio (manoeuvre / one-step): {man_s / step_s:7.2f}x")


if __name__ == "__main__":
    main()
