"""Training steps per second on Lunar Lander: our drDQN (eight reward types, through the
reward-vector bridge and the compiled trainer) and DQN (C = 1) beside Stable-Baselines3's DQN
on the same Gymnasium environment, in one run.

Run: ./run python benchmarks/lunar_lander_throughput.py   (SB3 needs: pip install -e '.[bench]')

Every contender trains with the `lunar-lander` preset's settings: two layers of 128 (ReLU),
batch 64, Adam 5e-4, one update every 4 environment steps, target sync every 1000 steps,
buffer 1e5. Each is measured in its own process, on one thread, pinned to one core, after a
warm-up past learning_starts (so every timed step is a learning one): ours over whole
episodes (the compiled trainer runs episodes), SB3 over the same number of steps. Our steps
include the callback to the host's Box2D world and the bridge's check of the reward parts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time

SINGLE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def worker_ours(method: str, episodes: int) -> dict:
    import jax

    from xrlflight.agents import trainer
    from xrlflight.runs.config import make_env, preset

    run_cfg = preset("lunar-lander")
    cfg = dataclasses.replace(run_cfg.agent, method=method, learning_starts=500)
    env = make_env(run_cfg)
    tr = trainer.make_trainer(env, cfg, chunk_episodes=1)
    carry = tr.init(jax.random.PRNGKey(0))
    while int(carry.global_step) < 600:  # compilation, and the buffer past learning_starts
        carry, _ = tr.train_chunk(carry)
    jax.block_until_ready(carry.params)
    s0, t = int(carry.global_step), time.perf_counter()
    for _ in range(episodes):
        carry, _ = tr.train_chunk(carry)
    jax.block_until_ready(carry.params)
    steps = int(carry.global_step) - s0
    return {"steps_per_s": steps / (time.perf_counter() - t), "steps": steps}


def worker_sb3(steps: int) -> dict:
    import gymnasium as gym
    import torch
    from stable_baselines3 import DQN

    torch.set_num_threads(1)
    env = gym.make("LunarLander-v3")
    model = DQN(
        "MlpPolicy", env, learning_rate=5e-4, buffer_size=100_000, learning_starts=500,
        batch_size=64, gamma=0.99, train_freq=4, gradient_steps=1,
        target_update_interval=1000, exploration_initial_eps=1.0, exploration_final_eps=0.02,
        exploration_fraction=0.5, policy_kwargs={"net_arch": [128, 128]}, seed=0,
        device="cpu", verbose=0,
    )
    model.learn(total_timesteps=600)  # warm-up past learning_starts
    t = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return {"steps_per_s": steps / (time.perf_counter() - t), "steps": steps}


def run_worker(kind: str, amount: int, cpu: int) -> dict:
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " " + SINGLE_THREAD).strip()
    env["OMP_NUM_THREADS"] = "1"
    cmd = [sys.executable, __file__, "--worker", kind, "--amount", str(amount)]
    if hasattr(os, "sched_setaffinity"):
        cmd = ["taskset", "-c", str(cpu), *cmd]
    out = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"{kind} worker failed with exit code {out.returncode}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=10, help="timed episodes of ours")
    ap.add_argument("--cpu", type=int, default=0, help="the core every worker is pinned to")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--amount", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--skip-sb3", action="store_true")
    args = ap.parse_args()
    if args.worker:
        fig = (worker_sb3(args.amount) if args.worker == "sb3"
               else worker_ours(args.worker, args.amount))
        print(json.dumps(fig))
        return
    figures = {m: run_worker(m, args.episodes, args.cpu) for m in ("drdqn", "dqn")}
    if not args.skip_sb3:
        try:
            figures["sb3"] = run_worker("sb3", figures["drdqn"]["steps"], args.cpu)
        except RuntimeError as err:
            print(f"Stable-Baselines3 not measured ({err}); install it with "
                  "pip install -e '.[bench]'")
    labels = {"drdqn": "xrlflight drDQN (C=8), bridge + compiled trainer",
              "dqn": "xrlflight DQN (C=1), bridge + compiled trainer",
              "sb3": "Stable-Baselines3 DQN on LunarLander-v3"}
    print(f"one thread on core {args.cpu}; {args.episodes} timed episodes of ours")
    print(f"{'contender':<50} {'steps/s':>9} {'steps':>8}")
    for k, v in figures.items():
        print(f"{labels[k]:<50} {v['steps_per_s']:>9,.0f} {v['steps']:>8,}")
    if "sb3" in figures:
        for k in ("drdqn", "dqn"):
            ratio = figures[k]["steps_per_s"] / figures["sb3"]["steps_per_s"]
            print(f"{k} / SB3 DQN: {ratio:.2f}x")


if __name__ == "__main__":
    main()
