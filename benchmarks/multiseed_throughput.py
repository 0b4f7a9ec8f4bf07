"""Steps per second of one seed alone vs K seeds vmapped in one compiled run, single thread.

Run: taskset -c 1 .venv/bin/python benchmarks/multiseed_throughput.py [--methods drdqn,dqn]
     [--ks 2,4,8] [--rounds 5] [--json FILE]

Every contender trains the thesis's network (8-128-128-128-3 per net, batch 64, buffer 1e6,
one update per step, learning from step 64 so that every timed step includes an update) on
the aircraft task, in this one process on one XLA thread. The contenders are timed in
interleaved rounds of one episode (600 steps per seed) each, and the best round of each is
kept: on a machine shared with other work the fastest round is the one least disturbed, and
interleaving makes the disturbance hit every contender alike.

Printed per method: total environment steps per second (all seeds together), per seed, and
the speed-up of the total over one seed alone. "K seeds together" is the one trainer of
agents/trainer.py built for K seeds, as the study runner's --vectorize uses it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

SINGLE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--methods", default="drdqn,dqn")
    ap.add_argument("--ks", default="2,4,8", help="group sizes to time (default 2,4,8)")
    ap.add_argument("--rounds", type=int, default=5, help="timed rounds per contender")
    ap.add_argument("--buffer", type=int, default=1_000_000, help="replay capacity")
    ap.add_argument("--hidden", default="128x128x128", help="hidden layers, e.g. 16x16")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args()

    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + SINGLE_THREAD).strip()
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax

    from xrlflight.agents import drdqn, trainer
    from xrlflight.envs.citation import make_citation_env

    env = make_citation_env()
    ks = [int(k) for k in args.ks.split(",") if k]
    hidden = tuple(int(h) for h in args.hidden.split("x") if h)
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    print(
        f"CPUs allowed: {affinity}; single XLA thread; {args.rounds} rounds of one episode "
        f"(600 steps per seed); buffer {args.buffer:,}; hidden {hidden}",
        flush=True,
    )

    results = {}
    for method in args.methods.split(","):
        cfg = drdqn.AgentConfig(
            method=method, hidden=hidden, buffer_size=args.buffer, learning_starts=64
        )
        contenders = {}  # name -> (seeds, chunk function, carry)
        single = trainer.make_trainer(env, cfg, chunk_episodes=1)
        contenders["1 seed alone"] = [1, single.train_chunk, single.init(jax.random.PRNGKey(0))]
        for k in ks:
            mt = trainer.make_trainer(env, cfg, chunk_episodes=1, num_seeds=k)
            contenders[f"{k} seeds together"] = [
                k,
                mt.train_chunk,
                mt.init(trainer.seed_keys(range(k))),
            ]
        for name, entry in contenders.items():  # compile and warm up
            t = time.perf_counter()
            entry[2], _ = entry[1](entry[2])
            jax.block_until_ready(entry[2].params)
            print(
                f"  {method}: {name}: compiled + first episode in {time.perf_counter() - t:.1f} s",
                flush=True,
            )
        best = {name: float("inf") for name in contenders}
        for _ in range(args.rounds):
            for name, entry in contenders.items():
                t = time.perf_counter()
                entry[2], _ = entry[1](entry[2])
                jax.block_until_ready(entry[2].params)
                best[name] = min(best[name], time.perf_counter() - t)
        base = env.max_steps / best["1 seed alone"]
        rows = {}
        for name, entry in contenders.items():
            k = entry[0]
            total = k * env.max_steps / best[name]
            rows[name] = {
                "seeds": k,
                "total_steps_per_s": round(total, 1),
                "per_seed_steps_per_s": round(total / k, 1),
                "speedup_total": round(total / base, 3),
            }
        results[method] = rows
        print(f"\n{method} (C = {drdqn.num_nets(cfg, env.num_rewards)} networks)")
        print(f"{'contender':<22} {'total steps/s':>14} {'per seed':>10} {'total vs 1 seed':>16}")
        for name, r in rows.items():
            print(
                f"{name:<22} {r['total_steps_per_s']:>14,.0f} {r['per_seed_steps_per_s']:>10,.0f}"
                f" {r['speedup_total']:>15.2f}x"
            )
        print(flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "affinity": affinity,
                    "rounds": args.rounds,
                    "buffer": args.buffer,
                    "hidden": list(hidden),
                    "results": results,
                },
                f,
                indent=2,
            )
            f.write("\n")


if __name__ == "__main__":
    sys.exit(main())
