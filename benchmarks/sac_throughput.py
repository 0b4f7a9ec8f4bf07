"""Training steps per second: our compiled SAC-D against Stable-Baselines3's SAC, in one run.

Run: ./run python benchmarks/sac_throughput.py   (SB3 needs: pip install -e '.[bench]'; a CPU
build of PyTorch is enough)

Both train on the same task, the `autopilot-sacd` preset's (the Citation on the random
reference family, the flight-plan observation, gradual rewards, the continuous elevator-rate
command within 2 deg/s), with the same networks (two hidden layers of the preset's width,
ReLU; twin critics; the actor a tanh-squashed Gaussian), batch, Adam rate, buffer, Polyak
rate and automatic temperature, one update per environment step. SB3 sees the Gymnasium face
of the same environment (`xrlflight.envs.gym.make`, the summed reward: SB3's SAC takes one),
ours learns one value per reward type besides. Each contender runs in its own process pinned
to one core (one thread), after a warm-up that fills the buffer past the learning start;
the timed steps all include an update. Prints each figure and the ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

SINGLE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
PRESET = "autopilot-sacd"
WARMUP_STEPS = 600  # one episode: compilation, and the buffer past the learning start


def _preset(learning_starts: int):
    import dataclasses

    from xrlflight.runs.config import preset

    cfg = preset(PRESET)
    return dataclasses.replace(cfg, agent=dataclasses.replace(cfg.agent,
                                                              learning_starts=learning_starts))


def worker_ours(episodes: int) -> float:
    # the same timing as the drDQN benchmark's (compile and warm up one chunk, then time)
    from train_throughput import trained_steps_per_s

    from xrlflight.runs.config import make_env

    cfg = _preset(learning_starts=256)
    return trained_steps_per_s(make_env(cfg), cfg.agent, episodes)


def worker_sb3(episodes: int) -> float:
    import torch
    from stable_baselines3 import SAC

    from xrlflight.envs.gym import make

    torch.set_num_threads(1)
    cfg = _preset(learning_starts=256)
    a, s = cfg.agent, cfg.agent.sacd
    env = make(cfg.env, config=cfg.env_config, reward="sum")
    model = SAC(
        "MlpPolicy", env, learning_rate=a.learning_rate, buffer_size=a.buffer_size,
        learning_starts=256, batch_size=a.batch_size, tau=s.tau, gamma=a.gamma, train_freq=1,
        gradient_steps=1, ent_coef=f"auto_{s.initial_alpha:g}",
        policy_kwargs={"net_arch": list(a.hidden), "activation_fn": torch.nn.ReLU},
        seed=0, device="cpu", verbose=0,
    )
    model.learn(total_timesteps=WARMUP_STEPS)
    t = time.perf_counter()
    model.learn(total_timesteps=episodes * 600, reset_num_timesteps=False)
    return episodes * 600 / (time.perf_counter() - t)


def run_worker(kind: str, episodes: int, cpu: int | None) -> float:
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " " + SINGLE_THREAD).strip()
    env["OMP_NUM_THREADS"] = "1"
    cmd = [sys.executable, __file__, "--worker", kind, "--episodes", str(episodes)]
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        cmd = ["taskset", "-c", str(cpu), *cmd]
    proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"the {kind} worker failed with exit code {proc.returncode}")
    return json.loads(proc.stdout.strip().splitlines()[-1])["steps_per_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=2, help="timed episodes per contender")
    ap.add_argument("--cpu", type=int, default=0, help="the core both contenders run on")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        run = worker_sb3 if args.worker == "sb3" else worker_ours
        print(json.dumps({"steps_per_s": run(args.episodes)}))
        return
    print(f"preset {PRESET}; {args.episodes} timed episodes (x 600 steps) each, core {args.cpu}")
    ours = run_worker("ours", args.episodes, args.cpu)
    print(f"{'xrlflight SAC-D (compiled), 1 thread':<40} {ours:>10,.0f} steps/s")
    try:
        sb3 = run_worker("sb3", args.episodes, args.cpu)
    except RuntimeError as err:
        print(f"Stable-Baselines3 not measured ({err}); install it with pip install -e '.[bench]'")
        return
    print(f"{'Stable-Baselines3 SAC, 1 thread':<40} {sb3:>10,.0f} steps/s")
    print(f"SAC-D / SB3 SAC: {ours / sb3:.2f}x (SAC-D learns one value per reward type besides)")


if __name__ == "__main__":
    main()
