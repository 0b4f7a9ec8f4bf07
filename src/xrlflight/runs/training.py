"""The one host driver: K seeds of one configuration trained side by side, each in its folder.

`train_group(folders)` runs the compiled trainer (`xrlflight.agents.trainer`, K = number of
folders) chunk by chunk; between chunks it appends each seed's metrics rows, checkpoints on
schedule, shows progress and calls `on_chunk` (how the CliffWorld study evaluates). `train_run`
is the `xrlflight train` run: one folder, with the checks for a new run or a resume; the study
runner's vectorised groups call `train_group` with several. The folder layout is in
`xrlflight.runs.run_folder`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import functools
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.agents import trainer as trainer_mod
from xrlflight.common import config_io
from xrlflight.common.files import folder_lock
from xrlflight.runs import warm_start
from xrlflight.runs.config import TrainConfig, make_env
from xrlflight.runs.run_folder import CONFIG_FILE, RunFolder, classify_contents


class RunExistsError(FileExistsError):
    pass


class RunWriteError(OSError):
    """A file of a run could not be written (a full disk, ...); the message says what failed,
    which checkpoint is intact and how to go on. `errno` is the original error's."""


def write_error(err: OSError, folders: Sequence[RunFolder], reached: int) -> RunWriteError:
    """The RunWriteError for `err`, raised while training had reached episode `reached`."""
    if isinstance(err, RunWriteError):
        return err
    what = err.filename or "a file of the run"
    if err.errno == errno.ENOSPC:
        why = "the disk is full"
    elif err.errno == getattr(errno, "EDQUOT", None):
        why = "the disk quota is exceeded"
    else:
        why = err.strerror or str(err)
    full = err.errno is not None and err.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", None))
    when = "once space is freed" if full else "once that is fixed"
    intact = []
    for f in folders:
        if f.checkpoint_episode is None:
            intact.append(f"{f.out} has no checkpoint yet: train it again {when}")
        elif len(folders) == 1:
            intact.append(
                f"the previous checkpoint (episode {f.checkpoint_episode}) in {f.out} is "
                f"intact: `xrlflight train --resume {f.out}` continues {when}"
            )
        else:
            intact.append(f"the checkpoint of {f.out} (episode {f.checkpoint_episode}) is intact")
    again = "" if len(folders) == 1 else f"; the same study command resumes them {when}"
    verb = "read" if _is_read_error(err, folders) else "write"
    msg = f"could not {verb} {what} ({why}) after episode {reached}; " + "; ".join(intact) + again
    new = RunWriteError(msg)
    new.errno = err.errno
    return new


def _is_read_error(err: OSError, folders: Sequence[RunFolder]) -> bool:
    """Whether `err` failed a read: a run writes only inside its folders, and never needs a
    file that is missing in order to write it (its writes make the file beside its target)."""
    if isinstance(err, FileNotFoundError):
        return True
    if err.filename is None:
        return False
    path = Path(err.filename).absolute()
    return not any(f.out is not None and path.is_relative_to(Path(f.out).absolute())
                   for f in folders)


@dataclass
class RunResult:
    out_dir: Path
    episodes: int
    env_steps: int
    wall_time_s: float
    steps_per_s: float
    final_moving_average: float


def effective_chunk(cfg: TrainConfig) -> int:
    # Chunks must tile the run exactly, so that a resumed run replays the same computation.
    return math.gcd(cfg.episodes, cfg.chunk_episodes, cfg.checkpoint_every)


def make_group_trainer(cfg: TrainConfig, num_seeds: int = 1) -> trainer_mod.Trainer:
    """The compiled trainer of `cfg` for `num_seeds` seeds (compiled once per process)."""
    return _group_trainer(cfg.replace(seed=0), num_seeds)


@functools.lru_cache(maxsize=8)
def _group_trainer(cfg: TrainConfig, num_seeds: int) -> trainer_mod.Trainer:
    return trainer_mod.make_trainer(
        make_env(cfg), cfg.agent, chunk_episodes=effective_chunk(cfg), num_seeds=num_seeds
    )


def checkpoint_template(cfg: TrainConfig):
    """The shape of one seed's training state (for reading its checkpoint)."""
    tr = make_group_trainer(cfg)
    return jax.eval_shape(tr.init, jax.random.PRNGKey(0))


def _rows(m: dict, j: int, first_episode: int, steps_before: int, totals: list, window: int,
          wall_s: float) -> list[list]:
    """Seed j's metrics rows of one chunk (m: metrics with a leading seed axis)."""
    steps_after = steps_before + np.cumsum(np.asarray(m["length"][j]))
    rows = []
    for i in range(len(steps_after)):
        ret = np.asarray(m["return"][j, i], float)
        totals.append(float(ret.sum()))
        rows.append(
            [
                first_episode + i + 1,
                int(steps_after[i]),
                *ret.tolist(),
                float(ret.sum()),
                float(np.mean(totals[-window:])),
                *np.asarray(m["loss"][j, i], float).tolist(),
                *(np.asarray(m["manoeuvre_loss"][j, i], float).tolist()
                  if "manoeuvre_loss" in m else []),
                *(np.asarray(m["manoeuvre_valid"][j, i], float).tolist()
                  if "manoeuvre_valid" in m else []),
                *(np.asarray(m["extra"][j, i], float).tolist() if "extra" in m else []),
                float(m["epsilon"][j, i]),
                int(m["updates"][j, i]),
                round(wall_s, 3),
            ]
        )
    return rows


def train_group(
    folders: Sequence[RunFolder],
    *,
    progress: bool = False,
    stop_after_episodes: int | None = None,
    on_chunk: Callable[[object, int], None] | None = None,
    extra_meta: dict | None = None,
    log: Callable[[str], None] = lambda s: None,
) -> list[dict]:
    """Train seeds that share a configuration but for the seed, from one episode.

    Every folder must be prepared (`start_new` or `load`) and stand at the same episode.
    on_chunk(carry, episodes_done) runs after every chunk (carry: the seeds' state, with a
    leading seed axis when there are several; it must not keep the carry, which the next
    chunk donates; the last call sees the final state). Returns each seed's run.json data.
    stop_after_episodes simulates an interruption (KeyboardInterrupt) for tests.
    """
    k = len(folders)
    base = folders[0].cfg
    for f in folders[1:]:
        if f.cfg.replace(seed=0) != base.replace(seed=0):
            raise ValueError("seeds trained together must share their configuration but the seed")
    done = folders[0].episode
    if any(f.episode != done for f in folders):
        raise ValueError("seeds trained together must stand at the same episode")
    tr = make_group_trainer(base, k)
    seeds = [f.cfg.seed for f in folders]
    carry = tr.init(jax.random.PRNGKey(seeds[0]) if k == 1 else trainer_mod.seed_keys(seeds))
    if base.init_agent and any(f.carry is None for f in folders):
        carry = _warm_started(carry, base, tr, k)
    if any(f.carry is not None for f in folders):
        if k == 1:
            carry = folders[0].carry
        else:
            fresh = trainer_mod.unstack(carry, k)
            carry = trainer_mod.stack(
                [f.carry if f.carry is not None else s for f, s in zip(folders, fresh, strict=True)]
            )
    for f in folders:
        f.carry = None  # the group's carry holds it now
    one = (lambda c, j: c) if k == 1 else trainer_mod.select
    totals = [f.totals() for f in folders]
    window = base.moving_average_episodes
    bar = _progress(progress, base.episodes, done)
    t_start = time.perf_counter()
    steps_at_start = int(np.sum(np.asarray(carry.global_step)))
    reached = done
    try:
        while done < base.episodes:
            steps_before = np.reshape(np.asarray(carry.global_step), (k,)).copy()
            carry, m = tr.train_chunk(carry)
            reached = done + tr.chunk_episodes
            m = jax.device_get(m)
            if k == 1:
                m = {key: np.asarray(v)[None] for key, v in m.items()}
            elapsed = time.perf_counter() - t_start
            for j, f in enumerate(folders):
                f.append(
                    _rows(m, j, done, int(steps_before[j]), totals[j], window,
                          f.wall_before_s + elapsed)
                )
            done += tr.chunk_episodes
            if bar is not None:
                steps = int(np.sum(np.asarray(carry.global_step))) - steps_at_start
                avg = np.mean([np.mean(t[-window:]) for t in totals])
                bar.set_postfix_str(f"{steps / max(elapsed, 1e-9):,.0f} steps/s, avg {avg:.1f}")
                bar.update(tr.chunk_episodes)
            if done % base.checkpoint_every == 0 or done >= base.episodes:
                for j, f in enumerate(folders):
                    f.save_checkpoint(one(carry, j), f.wall_before_s + elapsed)
            if on_chunk is not None:
                on_chunk(carry, done)
            if stop_after_episodes is not None and stop_after_episodes <= done < base.episodes:
                raise KeyboardInterrupt(f"stopped after {done} episodes")
        elapsed = time.perf_counter() - t_start
        extra = dict(extra_meta or {})
        if k > 1:
            extra |= {"group_size": k, "group_seeds": [f.cfg.seed for f in folders]}
        return [
            f.finish(one(carry, j), f.wall_before_s + elapsed, extra, log=log)
            for j, f in enumerate(folders)
        ]
    except OSError as err:  # a write failed (a full disk, ...): say what is intact
        if all(f.out is None for f in folders):
            raise
        raise write_error(err, folders, reached) from err
    finally:
        if bar is not None:
            bar.close()


def _warm_started(carry, cfg: TrainConfig, tr, k: int):
    """The fresh carry of every seed with the init agent's weights (online and target), and a
    fresh optimizer state for them (runs/warm_start.py). Manoeuvre heads the init agent has
    are taken too; a run that adds them to an agent without starts them from the seed."""
    template = carry.params if k == 1 else trainer_mod.select(carry.params, 0)
    agent = warm_start.initial_agent(cfg, template)
    params = jax.tree_util.tree_map(lambda a, t: jnp.asarray(a, t.dtype), agent.params, template)
    opt_state = tr.optimizer.init(params)
    if k > 1:
        params, opt_state = (trainer_mod.stack([x] * k) for x in (params, opt_state))
    extra = {}
    if agent.manoeuvre_params is not None and carry.manoeuvre_params is not None:
        m_template = (carry.manoeuvre_params if k == 1
                      else trainer_mod.select(carry.manoeuvre_params, 0))
        if warm_start.tree_shapes(agent.manoeuvre_params) != warm_start.tree_shapes(m_template):
            raise ValueError(
                f"init_agent {cfg.init_agent!r} does not fit this run: its manoeuvre heads "
                "differ (agent.manoeuvres.horizons_s, hidden, ensemble)"
            )
        m_params = jax.tree_util.tree_map(lambda a, t: jnp.asarray(a, t.dtype),
                                          agent.manoeuvre_params, m_template)
        m_opt = tr.learner.manoeuvre_optimizer.init(m_params)
        if k > 1:
            m_params, m_opt = (trainer_mod.stack([x] * k) for x in (m_params, m_opt))
        extra = {"manoeuvre_params": m_params, "manoeuvre_opt_state": m_opt}
    target_of = tr.learner.target_of or (lambda p: jax.tree_util.tree_map(jnp.copy, p))
    return dataclasses.replace(
        carry, params=params, target_params=target_of(params), opt_state=opt_state, **extra,
    )


def train_run(
    cfg: TrainConfig | None,
    out_dir: str | Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    stop_after_episodes: int | None = None,
    extend_to_episodes: int | None = None,
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr),
) -> RunResult:
    """Train (or resume) a run in out_dir. stop_after_episodes simulates an interruption.

    extend_to_episodes (with resume): continue a run, finished or not, to that many episodes
    in all; its saved configuration is rewritten with the new count. Nothing a run computes
    depends on its total episode count (epsilon decays over its own number of episodes), so
    an extended run is the run the longer configuration would have trained from the start.

    The folder is held with the one folder lock (common.files.folder_lock) for the whole run:
    a second process writing it is refused. A new run builds its environment and trainer
    before it writes anything, and a new run that fails before its first checkpoint removes
    what it wrote, so that the same command can be given again. `overwrite` replaces a run's
    own files and never removes other files (run_folder.classify_contents).
    """
    out = Path(out_dir)
    if resume and overwrite:
        raise ValueError("--resume continues a run and --overwrite replaces it: give one of them")
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out} is a file, not a folder: give a folder for the run")
    if extend_to_episodes is not None and not resume:
        raise ValueError("extending a run needs --resume DIR")
    if resume:
        if not (out / CONFIG_FILE).is_file():
            raise FileNotFoundError(f"nothing to resume in {out}: no {CONFIG_FILE}")
    else:
        cfg = warm_start.with_digest(cfg or TrainConfig())
        checkpoint_template(cfg)  # the environment and trainer, before anything is written
    with folder_lock(out):
        if resume:
            folder = _resumed_folder(out, cfg, log, extend_to_episodes)
        else:
            _check_new_folder(out, overwrite)
            folder = RunFolder(out, cfg)
        try:
            if not resume:
                folder.start_new()
            info = train_group(
                [folder], progress=progress, stop_after_episodes=stop_after_episodes, log=log
            )[0]
        except RunWriteError:
            _forget_unstarted(folder, resume)
            raise
        except OSError as err:
            _forget_unstarted(folder, resume)
            raise write_error(err, [folder], folder.episode) from err
        except Exception:
            _forget_unstarted(folder, resume)
            raise
    return RunResult(
        out,
        info["episodes"],
        info["env_steps"],
        info["training_time_s"],
        info["steps_per_s"],
        info["final_moving_average"],
    )


def _resumed_folder(
    out: Path, cfg: TrainConfig | None, log, extend_to: int | None = None
) -> RunFolder:
    saved = config_io.load(TrainConfig, out / CONFIG_FILE)
    if cfg is not None and cfg != saved:
        raise config_io.ConfigError(
            f"--resume uses the configuration saved in {out / CONFIG_FILE}; "
            "the one given differs (drop it, or start a new run)"
        )
    folder = RunFolder(out, saved)
    folder.load(checkpoint_template(saved))
    if extend_to is not None and extend_to != saved.episodes:
        done = folder.episode if folder.carry is not None else 0
        if extend_to < max(done, saved.episodes):
            raise config_io.ConfigError(
                f"--episodes {extend_to}: the run in {out} is configured for "
                f"{saved.episodes} episodes and has trained {done}; a run can be extended, "
                "not shortened"
            )
        log(f"extending {out} from {saved.episodes} to {extend_to} episodes")
        extended = saved.replace(episodes=extend_to)
        config_io.save(extended, out / CONFIG_FILE)
        folder = RunFolder(out, extended)
        folder.load(checkpoint_template(extended))
    if folder.carry is not None:
        log(f"resuming {out} at episode {folder.episode} of {folder.cfg.episodes}")
    else:
        log(f"no checkpoint in {out} yet: starting from episode 0")
    return folder


def _check_new_folder(out: Path, overwrite: bool) -> None:
    """RunExistsError unless `out` may take a new run (empty, new, or --overwrite)."""
    own, other = classify_contents(out)
    if overwrite:
        return
    if own:
        raise RunExistsError(
            f"{out} already holds a run; use --resume to continue it or --overwrite "
            "to replace it"
        )
    if other:
        shown = ", ".join(other[:5]) + (f" and {len(other) - 5} more" if len(other) > 5 else "")
        raise RunExistsError(
            f"{out} holds files that are not a run: {shown}; choose an empty or new folder, "
            "or give --overwrite to write the run beside them (it never removes them)"
        )


def _forget_unstarted(folder: RunFolder, resume: bool) -> None:
    """A new run that failed before its first checkpoint leaves no files (so the same
    command can be given again); a resumed run keeps everything."""
    if resume or folder.checkpoint_episode is not None or folder.out is None:
        return
    with contextlib.suppress(OSError):
        folder.remove_own_files()


def _progress(enabled: bool, total: int, initial: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="ep", desc="training", dynamic_ncols=True)
