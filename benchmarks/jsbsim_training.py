"""Training steps/s per seed on the nonlinear JSBSim T-37 beside its linearisation, one run.

Run: taskset -c 1 ./run python benchmarks/jsbsim_training.py [--ks 1,4,8] [--rounds 3]
     [--json FILE]

Both tasks train the same configuration (the autopilot's task and agent, presets
`jsbsim-autopilot` and `jsbsim-linear-autopilot`, learning from step 64 so that every timed
step includes an update), for K seeds in one compiled trainer (agents/trainer.py), in this one
process on one XLA thread. On the nonlinear task the K seeds share each JSBSim callback: one
host call steps the K aircraft (envs/jsbsim_pitch.py). The contenders are timed in interleaved
rounds of one episode (600 steps per seed, fewer where a nonlinear flight ends early: steps
are counted as taken) and the best round of each is kept: on a machine shared with other work
the fastest round is the one least disturbed, and interleaving makes the disturbance hit every
contender alike.

Printed per K: steps/s of all seeds together and per seed for the linear and the nonlinear
task, the ratio nonlinear / linear (wall clock, and per second of this process's CPU time,
which other work on the same core disturbs less), and the nonlinear task's mean steps per
episode and seed in the timed rounds (600: no flight ended early).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

SINGLE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--ks", default="1,4,8", help="seeds per trainer (default 1,4,8)")
    ap.add_argument("--rounds", type=int, default=3, help="timed rounds per contender")
    ap.add_argument("--buffer", type=int, default=100_000, help="replay capacity per seed")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args()

    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + SINGLE_THREAD).strip()
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax
    import numpy as np

    from xrlflight.agents import trainer
    from xrlflight.runs.config import PRESETS, make_env

    ks = [int(k) for k in args.ks.split(",") if k]
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    print(f"CPUs allowed: {affinity}; single XLA thread; {args.rounds} rounds of one episode "
          f"(600 steps per seed); buffer {args.buffer:,} per seed", flush=True)

    contenders = {}  # (task, K) -> [chunk function, carry]
    for task, preset in (("linear", "jsbsim-linear-autopilot"), ("nonlinear", "jsbsim-autopilot")):
        base = PRESETS[preset]
        agent = dataclasses.replace(base.agent, learning_starts=64, buffer_size=args.buffer)
        env = make_env(dataclasses.replace(base, agent=agent))
        for k in ks:
            tr = trainer.make_trainer(env, agent, chunk_episodes=1, num_seeds=k)
            keys = jax.random.PRNGKey(0) if k == 1 else trainer.seed_keys(range(k))
            contenders[task, k] = [tr.train_chunk, tr.init(keys)]
    for (task, k), entry in contenders.items():  # compile, fill the first steps
        t = time.perf_counter()
        entry[1], _ = entry[0](entry[1])
        jax.block_until_ready(entry[1].params)
        print(f"  {task}, K = {k}: compiled + first episode in {time.perf_counter() - t:.1f} s",
              flush=True)
    best = {name: 0.0 for name in contenders}  # steps/s of all seeds together, wall clock
    best_cpu = {name: 0.0 for name in contenders}  # ... per second of this process's CPU time
    lengths = {name: [] for name in contenders}
    for _ in range(args.rounds):
        for name, entry in contenders.items():
            t, c = time.perf_counter(), time.process_time()
            entry[1], m = entry[0](entry[1])
            jax.block_until_ready(entry[1].params)
            steps = float(np.sum(np.asarray(m["length"])))
            best[name] = max(best[name], steps / (time.perf_counter() - t))
            best_cpu[name] = max(best_cpu[name], steps / (time.process_time() - c))
            lengths[name].append(steps / name[1])
    rows = []
    print(f"\n{'K':>3} {'linear total':>13} {'per seed':>9} {'nonlinear total':>16} "
          f"{'per seed':>9} {'nonlinear / linear':>19} {'(CPU time)':>11} {'steps/episode':>14}")
    for k in ks:
        lin, nl = best["linear", k], best["nonlinear", k]
        cpu = best_cpu["nonlinear", k] / best_cpu["linear", k]
        length = float(np.mean(lengths["nonlinear", k]))
        rows.append({"seeds": k, "linear_steps_per_s": round(lin, 1),
                     "nonlinear_steps_per_s": round(nl, 1),
                     "linear_per_seed": round(lin / k, 1), "nonlinear_per_seed": round(nl / k, 1),
                     "ratio": round(nl / lin, 3), "ratio_cpu_time": round(cpu, 3),
                     "nonlinear_steps_per_episode": round(length, 1)})
        print(f"{k:>3} {lin:>13,.0f} {lin / k:>9,.0f} {nl:>16,.0f} {nl / k:>9,.0f} "
              f"{nl / lin:>18.0%} {cpu:>11.0%} {length:>14.0f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"affinity": affinity, "rounds": args.rounds, "buffer": args.buffer,
                       "rows": rows}, f, indent=2)
            f.write("\n")


if __name__ == "__main__":
    sys.exit(main())
