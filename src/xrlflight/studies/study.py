"""Studies: many resumable training runs (method x seed, or parameter value x seed) at once.

A study folder holds one ordinary run folder (experiments/training.py) per pair plus the
plan and the results drawn from the runs (docs/studies.md is the manual):

    study.json        the plan: kind, base configuration, groups, seeds (rewritten per call)
    runs/<group>/seed_<n>/   one run folder per pair (config.toml, metrics.csv, ...)
    aggregate/<group>.csv    mean, sigma, mean - sigma, mean + sigma per episode
    summary.json, summary.md training time per group, ratios, final rewards, projection
    figures/*.png            learning and loss curves averaged over runs, sigma bands

Runs go through one runner: a local pool of processes (one per core, each pinned to its core
and to one XLA thread) or a Ray cluster. Every pair is a resumable run, so calling the study
again skips finished pairs and resumes broken ones; a pair that fails is reported with its
error and the others go on. With `vectorize=K`, up to K seeds of one group share one process
and one compiled program (agents/multiseed.py), each still writing its own run folder.

This module imports no JAX at import time: worker processes set their thread flags first.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import multiprocessing as mp
import os
import queue
import re
import signal
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from xrlflight.common import config_io
from xrlflight.common.config_io import ConfigError
from xrlflight.common.files import write_text_atomic

STUDY_FORMAT = "xrlflight-study/1"
STUDY_FILE = "study.json"
RUNS_DIR = "runs"
SINGLE_THREAD_FLAGS = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
LOCK_FILE = ".study.lock"
CACHE_DIR = ".jax_cache"  # JAX's persistent compilation cache, shared by a study's workers

# Outcome statuses.
TRAINED, SKIPPED, FAILED = "trained", "skipped", "failed"


# --------------------------------------------------------------------------------------------
# The plan


@dataclass(frozen=True)
class Group:
    """Runs of one configuration that differ only in their seed."""

    label: str  # "drdqn", or "agent.learning_rate=5e-5" in a sweep
    config: dict | None  # the TrainConfig as a dict (seed left at the base's); None if invalid
    error: str | None = None  # why the configuration is invalid
    method: str | None = None
    param: str | None = None
    value: str | None = None

    @property
    def folder(self) -> str:
        return safe_name(self.label)


@dataclass(frozen=True)
class Plan:
    kind: str  # "study" | "sweep"
    base: dict  # the base TrainConfig as a dict
    groups: tuple[Group, ...]
    seeds: tuple[int, ...]
    params: tuple[tuple[str, tuple[str, ...]], ...] = ()  # sweeps: (name, values) in order

    def pairs(self) -> list[RunSpec]:
        return [
            RunSpec(g.label, s, f"{RUNS_DIR}/{g.folder}/seed_{s}", _with_seed(g.config, s), g.error)
            for g in self.groups
            for s in self.seeds
        ]

    def to_dict(self) -> dict:
        return {
            "format": STUDY_FORMAT,
            "kind": self.kind,
            "base": self.base,
            "seeds": list(self.seeds),
            "params": [{"name": n, "values": list(v)} for n, v in self.params],
            "groups": [dataclasses.asdict(g) for g in self.groups],
        }

    @classmethod
    def from_dict(cls, d: dict) -> Plan:
        if d.get("format") != STUDY_FORMAT:
            raise ConfigError(f"not a study plan ({STUDY_FORMAT}): format {d.get('format')!r}")
        return cls(
            kind=d["kind"],
            base=d["base"],
            groups=tuple(Group(**g) for g in d["groups"]),
            seeds=tuple(int(s) for s in d["seeds"]),
            params=tuple((p["name"], tuple(p["values"])) for p in d.get("params", [])),
        )


@dataclass(frozen=True)
class RunSpec:
    """One (group, seed) pair: its run folder relative to the study folder and its config."""

    group: str
    seed: int
    run_dir: str
    config: dict | None
    error: str | None = None


def safe_name(label: str) -> str:
    """A folder name for a label: letters, digits and . _ + - = x kept, the rest as _."""
    return re.sub(r"[^A-Za-z0-9._+=-]+", "_", label).strip("_") or "_"


def _with_seed(config: dict | None, seed: int) -> dict | None:
    return None if config is None else {**config, "seed": int(seed)}


def _train_config(d: dict):
    from xrlflight.runs.config import TrainConfig

    return config_io.from_dict(TrainConfig, d)


def parse_seeds(text: str | int, first: int = 0) -> tuple[int, ...]:
    """'5' -> seeds first..first+4; '0,3,7' -> those seeds."""
    text = str(text).strip()
    if "," in text:
        seeds = tuple(int(s) for s in text.split(",") if s.strip())
    else:
        n = int(text)
        if n < 1:
            raise ConfigError(f"--seeds must be at least 1, got {n}")
        seeds = tuple(range(first, first + n))
    if len(set(seeds)) != len(seeds) or any(s < 0 for s in seeds):
        raise ConfigError(f"seeds must be distinct and non-negative, got {seeds}")
    return seeds


def study_plan(base, methods: Sequence[str], seeds: Sequence[int]) -> Plan:
    """Every method of `methods` on the base configuration, every seed."""
    if not methods:
        raise ConfigError("give at least one method")
    if len(set(methods)) != len(methods):
        raise ConfigError(f"methods repeat: {', '.join(methods)}")
    base_d = config_io.to_dict(base)
    groups = []
    for m in methods:
        try:
            cfg = base.replace(agent=dataclasses.replace(base.agent, method=m))
            groups.append(Group(m, config_io.to_dict(cfg), method=m))
        except (ConfigError, ValueError) as err:
            groups.append(Group(m, None, f"agent.method={m}: {err}", method=m))
    return Plan("study", base_d, tuple(groups), tuple(seeds))


def sweep_plan(base, params: Sequence[tuple[str, Sequence[str]]], seeds: Sequence[int]) -> Plan:
    """One parameter at a time (SPEC section 7): each value of each parameter on the base
    configuration with every other setting at its base value, every seed. An unknown name is
    an error; an invalid value makes that group fail (reported) while the others run."""
    if not params:
        raise ConfigError("give at least one --param NAME=V1,V2,...")
    base_d = config_io.to_dict(base)
    groups, labels = [], set()
    for name, values in params:
        field_type(name)  # unknown names fail here
        if not values:
            raise ConfigError(f"--param {name}: no values")
        for text in values:
            label = f"{name}={text}"
            if label in labels:
                raise ConfigError(f"--param {label} given twice")
            labels.add(label)
            try:
                cfg = set_dotted(base, name, text)
                method = cfg.agent.method
                groups.append(Group(label, config_io.to_dict(cfg), None, method, name, text))
            except ConfigError as err:
                groups.append(Group(label, None, str(err), base.agent.method, name, text))
    return Plan(
        "sweep", base_d, tuple(groups), tuple(seeds), tuple((n, tuple(v)) for n, v in params)
    )


def parse_param(text: str) -> tuple[str, tuple[str, ...]]:
    """'agent.hidden=128x128,64x64' -> ('agent.hidden', ('128x128', '64x64'))."""
    if "=" not in text:
        raise ConfigError(f"--param wants NAME=V1,V2,..., got {text!r}")
    name, _, values = text.partition("=")
    vals = tuple(v.strip() for v in values.split(","))
    if not name.strip() or not all(vals):
        raise ConfigError(f"--param wants NAME=V1,V2,... with no empty value, got {text!r}")
    return name.strip(), vals


def field_type(name: str):
    """The declared type of a dotted TrainConfig setting (ConfigError if there is none)."""
    import typing

    from xrlflight.runs.config import TrainConfig

    cls, tp = TrainConfig, None
    parts = name.split(".")
    for i, part in enumerate(parts):
        if cls is None or not dataclasses.is_dataclass(cls):
            raise ConfigError(f"unknown setting {name!r}: {'.'.join(parts[:i])} has no fields")
        hints = typing.get_type_hints(cls)
        names = [f.name for f in dataclasses.fields(cls)]
        if part not in names:
            where = ".".join(parts[:i]) or "the top level"
            raise ConfigError(f"unknown setting {name!r}; known at {where}: {', '.join(names)}")
        tp = hints[part]
        cls = tp if dataclasses.is_dataclass(tp) else None
    if dataclasses.is_dataclass(tp):
        raise ConfigError(f"{name!r} is a table of settings; name one of its fields")
    return tp


def parse_value(tp, text: str):
    """A command-line value for a setting of type tp: numbers, true/false, none, and tuples of
    integers written 128x128x128 (or 128,128 inside a TOML-like [..]; an empty tuple: none)."""
    import types
    import typing

    t = text.strip()
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if t.lower() in ("none", "null") and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return parse_value(inner, t)
    if origin is tuple:
        if t.lower() in ("none", "()", "[]", ""):
            return ()
        parts = re.split(r"[x,:\s]+", t.strip("[]()"))
        item = args[0] if args else str
        return tuple(parse_value(item, p) for p in parts if p)
    if tp is bool:
        if t.lower() not in ("true", "false"):
            raise ConfigError(f"expected true or false, got {text!r}")
        return t.lower() == "true"
    if tp is int:
        try:
            v = float(t)
        except ValueError:
            raise ConfigError(f"expected an integer, got {text!r}") from None
        if not v.is_integer():
            raise ConfigError(f"expected an integer, got {text!r}")
        return int(v)
    if tp is float:
        try:
            return float(t)
        except ValueError:
            raise ConfigError(f"expected a number, got {text!r}") from None
    return t


def set_dotted(base, name: str, text: str):
    """base with the dotted setting `name` set from its command-line text (validated)."""
    tp = field_type(name)
    try:
        value = parse_value(tp, text)
    except ConfigError as err:
        raise ConfigError(f"{name}: {err}") from None
    d = config_io.to_dict(base)
    node = d
    *path, leaf = name.split(".")
    for p in path:
        node = node[p]
    node[leaf] = list(value) if isinstance(value, tuple) else value
    return _train_config(d)


def save_plan(plan: Plan, study_dir: Path, extra: dict | None = None) -> Path:
    d = plan.to_dict() | (extra or {})
    d["updated"] = datetime.now(UTC).isoformat(timespec="seconds")
    return write_text_atomic(study_dir / STUDY_FILE, json.dumps(d, indent=2) + "\n")


def load_plan(study_dir: Path) -> tuple[Plan, dict]:
    path = Path(study_dir) / STUDY_FILE
    if not path.is_file():
        raise FileNotFoundError(f"no study in {study_dir}: no {STUDY_FILE}")
    d = json.loads(path.read_text())
    return Plan.from_dict(d), d


def check_same_study(old: Plan, new: Plan) -> None:
    """A study folder keeps one kind and one base configuration (episodes included)."""
    if old.kind != new.kind:
        raise ConfigError(f"this folder holds a {old.kind}, not a {new.kind}; use another --out")
    if old.base != new.base:
        diff = _diff(old.base, new.base)
        raise ConfigError(
            "this folder holds a study of another base configuration (differs in "
            f"{', '.join(diff[:4])}); use another --out, or rerun with the same settings"
        )


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flat(v, f"{prefix}{k}.")
        else:
            out[prefix + k] = v
    return out


def _diff(a: dict, b: dict) -> list[str]:
    fa, fb = _flat(a), _flat(b)
    return [
        f"{k}: {fa.get(k)!r} -> {fb.get(k)!r}"
        for k in sorted(set(fa) | set(fb))
        if fa.get(k) != fb.get(k)
    ]


# --------------------------------------------------------------------------------------------
# One pair's state on disk


def run_state(run_dir: Path, config: dict) -> str:
    """'done', 'resume' or 'new' for a run folder that should hold `config`.

    Raises ConfigError when the folder holds a run of another configuration."""
    from xrlflight.runs import training

    cfg_file = run_dir / training.CONFIG_FILE
    if not cfg_file.is_file():
        return "new"
    saved = config_io.to_dict(config_io.load(_config_class(), cfg_file))
    if saved != config:
        raise ConfigError(
            f"{run_dir} holds a run of another configuration (differs in "
            f"{', '.join(_diff(saved, config)[:4])}); move it away to train this pair anew"
        )
    info = _read_json(run_dir / training.RUN_FILE)
    if (
        info is not None
        and (run_dir / training.AGENT_FILE).is_file()
        and int(info.get("episodes", -1)) >= int(config["episodes"])
    ):
        return "done"
    return "resume"


def _config_class():
    from xrlflight.runs.config import TrainConfig

    return TrainConfig


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def checkpoint_position(run_dir: Path) -> tuple[int, int]:
    """(episode, global_step) of a run folder's checkpoint, (0, 0) when it has none."""
    from xrlflight.runs import checkpoint, training

    path = run_dir / training.CHECKPOINT_FILE
    if not path.is_file():
        return 0, 0
    try:
        import numpy as np

        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(data["__meta__"].tobytes().decode())
        return int(meta["episode"]), int(meta["global_step"])
    except Exception as err:
        raise checkpoint.CheckpointError(f"{path}: unreadable checkpoint: {err}") from None


@contextlib.contextmanager
def run_lock(run_dir: Path):
    """Hold an exclusive lock on a run folder (a second trainer of the same pair fails)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    f = open(run_dir / LOCK_FILE, "a")
    try:
        try:
            import fcntl

            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # not POSIX: no lock
            pass
        except OSError:
            raise RuntimeError(f"{run_dir} is being trained by another process") from None
        yield
    finally:
        f.close()


def outcome(spec: RunSpec, status: str, **kw) -> dict:
    return {"group": spec.group, "seed": spec.seed, "run_dir": spec.run_dir, "status": status, **kw}


def _failure(spec: RunSpec, err: BaseException | str, tb: str | None = None) -> dict:
    msg = err if isinstance(err, str) else f"{type(err).__name__}: {err}"
    return outcome(spec, FAILED, error=msg, traceback=tb)


# --------------------------------------------------------------------------------------------
# Work done in a worker (any process: local pool, Ray, or this one)


def execute_task(
    specs: Sequence[RunSpec],
    study_dir: str | Path,
    report: Callable[[dict], None] = lambda o: None,
    stop_after_episodes: int | None = None,
) -> list[dict]:
    """Train the pairs of one task: one pair alone, or several seeds of one group vmapped.
    Returns one outcome per pair (never raises for a pair's failure); `report` is called
    with each outcome as soon as it is known."""
    study_dir = Path(study_dir)
    out = []

    def emit(o):
        out.append(o)
        report(o)

    if len(specs) == 1:
        emit(_execute_one(specs[0], study_dir, stop_after_episodes))
        return out
    from xrlflight.studies import vector as study_vector

    study_vector.execute_group(list(specs), study_dir, emit, stop_after_episodes)
    return out


def _execute_one(spec: RunSpec, study_dir: Path, stop_after_episodes: int | None) -> dict:
    from xrlflight.runs.training import train_run

    run_dir = study_dir / spec.run_dir
    messages: list[str] = []
    t0 = time.perf_counter()
    try:
        if spec.config is None:
            raise ConfigError(spec.error or "invalid configuration")
        state = run_state(run_dir, spec.config)
        if state == "done":
            return outcome(spec, SKIPPED, **_run_info(run_dir))
        cfg = _train_config(spec.config)
        with run_lock(run_dir):
            start = checkpoint_position(run_dir)[0] if state == "resume" else 0
            train_run(
                cfg if state == "new" else None,
                run_dir,
                resume=state == "resume",
                overwrite=state == "new",
                progress=False,
                log=messages.append,
                stop_after_episodes=stop_after_episodes,
            )
        return outcome(
            spec,
            TRAINED,
            **_run_info(run_dir)
            | {
                "resumed_from": start,
                "group_size": 1,
                "seconds": round(time.perf_counter() - t0, 2),
                "log": messages,
            },
        )
    except KeyboardInterrupt as err:
        return _failure(spec, f"interrupted ({err})" if str(err) else "interrupted")
    except Exception as err:
        return _failure(spec, err, traceback.format_exc())


def _run_info(run_dir: Path) -> dict:
    info = _read_json(run_dir / "run.json") or {}
    keep = (
        "episodes",
        "env_steps",
        "training_time_s",
        "final_moving_average",
        "steps_per_s",
        "group_size",
    )
    return {k: info[k] for k in keep if k in info}


def _prepare_worker(cpu: int | None, study_dir: str | Path | None = None) -> None:
    """In a fresh worker process, before JAX initialises: one core, one XLA thread, the
    study's compilation cache (seeds of a group compile the same program), and die with the
    parent."""
    if study_dir is not None:
        os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(Path(study_dir) / CACHE_DIR))
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_multi_thread_eigen" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {SINGLE_THREAD_FLAGS}".strip()
    os.environ["OMP_NUM_THREADS"] = "1"
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, {cpu})
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PDEATHSIG


def _local_worker(
    task_id: int,
    specs: list,
    study_dir: str,
    cpu: int | None,
    results,
    parent: int,
    stop_after_episodes: int | None,
) -> None:
    _prepare_worker(cpu, study_dir)
    if os.getppid() != parent:  # the parent died before the death signal was armed
        return
    specs = [RunSpec(**s) for s in specs]
    try:
        execute_task(specs, study_dir, lambda o: results.put((task_id, o)), stop_after_episodes)
    except BaseException as err:  # reported; the others go on
        for s in specs:
            results.put((task_id, _failure(s, err, traceback.format_exc())))
    results.put((task_id, None))


# --------------------------------------------------------------------------------------------
# Executors


def available_cpus() -> list[int]:
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def run_local(
    tasks: list[list[RunSpec]],
    study_dir: Path,
    workers: int,
    on_outcome: Callable[[dict], None],
    stop_after_episodes: int | None = None,
    pin: bool = True,
) -> None:
    """A pool of `workers` processes (spawned fresh, one task each), worker slot i pinned to
    the i-th allowed core. A process that dies reports its pairs as failed."""
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    cpus = available_cpus()
    slots = deque(range(workers))
    pending = deque(enumerate(tasks))
    running: dict[int, tuple[Any, int, set]] = {}  # task id -> (process, slot, seeds left)
    try:
        while pending or running:
            while pending and slots:
                tid, specs = pending.popleft()
                slot = slots.popleft()
                cpu = cpus[slot % len(cpus)] if pin else None
                p = ctx.Process(
                    target=_local_worker,
                    args=(
                        tid,
                        [dataclasses.asdict(s) for s in specs],
                        str(study_dir),
                        cpu,
                        results,
                        os.getpid(),
                        stop_after_episodes,
                    ),
                    daemon=True,
                )
                p.start()
                running[tid] = (p, slot, {s.run_dir: s for s in specs})
            finished = _drain(results, running, on_outcome, timeout=0.5)
            for tid in list(running):
                p, slot, left = running[tid]
                if tid in finished or not p.is_alive():
                    if tid not in finished:
                        # It may have exited right after its last message: read what is left.
                        finished |= _drain(results, running, on_outcome, timeout=1.0)
                    p.join(timeout=5)
                    for spec in left.values():  # died without reporting these
                        on_outcome(_failure(spec, f"worker process died (exit code {p.exitcode})"))
                    left.clear()
                    del running[tid]
                    slots.append(slot)
    finally:
        for p, _, _ in running.values():
            if p.is_alive():
                p.terminate()
        for p, _, _ in running.values():
            p.join(timeout=10)


def _drain(results, running, on_outcome, timeout: float) -> set:
    finished = set()
    deadline = time.monotonic() + timeout
    while True:
        try:
            tid, o = results.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            return finished
        if o is None:
            finished.add(tid)
        elif tid in running and running[tid][2].pop(o["run_dir"], None) is not None:
            on_outcome(o)  # the first word on a pair counts


def _ray_task(specs: list, study_dir: str, stop_after_episodes: int | None) -> list[dict]:
    _prepare_worker(None, study_dir)
    return execute_task(
        [RunSpec(**s) for s in specs], study_dir, stop_after_episodes=stop_after_episodes
    )


def run_ray(
    tasks: list[list[RunSpec]],
    study_dir: Path,
    address: str,
    workers: int | None,
    on_outcome: Callable[[dict], None],
    log: Callable[[str], None],
    stop_after_episodes: int | None = None,
) -> None:
    """Run the tasks as Ray tasks (one CPU each). address: 'local' starts a Ray instance for
    this call (workers CPUs) and stops it after; 'auto' or HOST:PORT or ray://... joins a
    running cluster. The study folder must be on a file system every node sees."""
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--ray needs Ray, an optional dependency: pip install 'xrlflight[ray]'"
        ) from None
    env_vars = {
        "XLA_FLAGS": SINGLE_THREAD_FLAGS,
        "OMP_NUM_THREADS": "1",
        "JAX_COMPILATION_CACHE_DIR": os.environ.get(
            "JAX_COMPILATION_CACHE_DIR", str(Path(study_dir) / CACHE_DIR)
        ),
    }
    if "JAX_PLATFORMS" in os.environ:
        env_vars["JAX_PLATFORMS"] = os.environ["JAX_PLATFORMS"]
    own = address == "local"
    if ray.is_initialized():
        own = False
    elif own:
        ray.init(
            num_cpus=workers or len(available_cpus()),
            include_dashboard=False,
            log_to_driver=False,
            runtime_env={"env_vars": env_vars},
        )
    else:
        ray.init(address=address, log_to_driver=False, runtime_env={"env_vars": env_vars})
    try:
        n_cpus = int(ray.cluster_resources().get("CPU", 1))
        log(f"ray: {n_cpus} CPUs in the cluster ({'started here' if own else address})")
        remote = ray.remote(num_cpus=1, max_retries=2)(_ray_task)
        limit = workers if (workers and not own) else len(tasks)
        pending = deque(tasks)
        refs: dict = {}
        while pending or refs:
            while pending and len(refs) < max(1, limit):
                specs = pending.popleft()
                ref = remote.remote(
                    [dataclasses.asdict(s) for s in specs], str(study_dir), stop_after_episodes
                )
                refs[ref] = specs
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=1.0)
            for ref in ready:
                specs = refs.pop(ref)
                try:
                    for o in ray.get(ref):
                        on_outcome(o)
                except Exception as err:  # a crashed worker or node
                    for s in specs:
                        on_outcome(_failure(s, f"ray task failed: {type(err).__name__}: {err}"))
    finally:
        if own:
            ray.shutdown()


# --------------------------------------------------------------------------------------------
# The whole study


@dataclass
class StudyResult:
    study_dir: Path
    outcomes: list[dict] = field(default_factory=list)
    summary: dict | None = None

    @property
    def failed(self) -> list[dict]:
        return [o for o in self.outcomes if o["status"] == FAILED]


def make_tasks(specs: list[RunSpec], study_dir: Path, vectorize: int) -> list[list[RunSpec]]:
    """Tasks for the pending pairs: single pairs, or up to `vectorize` seeds of one group that
    stand at the same episode in one task."""
    if vectorize <= 1:
        return [[s] for s in specs]
    by_key: dict[tuple, list[RunSpec]] = {}
    for s in specs:
        try:
            pos = checkpoint_position(study_dir / s.run_dir)[0]
        except Exception:  # the worker reports it
            pos = -1
        by_key.setdefault((s.group, pos), []).append(s)
    tasks = []
    for group_specs in by_key.values():
        for i in range(0, len(group_specs), vectorize):
            tasks.append(group_specs[i : i + vectorize])
    # Longest first: whole groups before leftovers, so that the pool drains evenly.
    return sorted(tasks, key=len, reverse=True)


def run_study(
    plan: Plan,
    study_dir: str | Path,
    *,
    workers: int | None = None,
    ray_address: str | None = None,
    vectorize: int = 1,
    figures: bool = True,
    machines: Sequence[int] = (1, 2, 5, 10, 25),
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr, flush=True),
    stop_after_episodes: int | None = None,
) -> StudyResult:
    """Train every pair of the plan not yet finished, then write the aggregate, the summary
    and the figures. Never raises for a failed pair: see StudyResult.failed."""
    from xrlflight.studies import report as study_report

    study_dir = Path(study_dir).resolve()
    study_dir.mkdir(parents=True, exist_ok=True)
    if (study_dir / STUDY_FILE).is_file():
        check_same_study(load_plan(study_dir)[0], plan)
    if vectorize < 1:
        raise ConfigError(f"--vectorize must be at least 1, got {vectorize}")
    n_workers = workers or len(available_cpus())
    if n_workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {n_workers}")
    save_plan(
        plan,
        study_dir,
        {
            "workers": n_workers,
            "vectorize": vectorize,
            "runner": f"ray:{ray_address}" if ray_address else "local",
        },
    )

    result = StudyResult(study_dir)
    specs = plan.pairs()
    pending = []
    for s in specs:  # what needs no worker: invalid pairs, finished pairs, foreign folders
        if s.config is None:
            result.outcomes.append(_failure(s, ConfigError(s.error or "invalid configuration")))
            continue
        try:
            state = run_state(study_dir / s.run_dir, s.config)
        except Exception as err:
            result.outcomes.append(_failure(s, err))
            continue
        if state == "done":
            result.outcomes.append(outcome(s, SKIPPED, **_run_info(study_dir / s.run_dir)))
        else:
            pending.append(s)
    for o in result.outcomes:
        log(_describe(o))
    log(
        f"{len(specs)} pairs: {len(specs) - len(pending)} need no training, {len(pending)} to "
        f"train ({'ray ' + ray_address if ray_address else f'{n_workers} local worker(s)'}"
        f"{f', up to {vectorize} seeds per process' if vectorize > 1 else ''})"
    )

    total, done_count = len(pending), 0
    t0 = time.perf_counter()

    def on_outcome(o):
        nonlocal done_count
        done_count += 1
        result.outcomes.append(o)
        log(f"[{done_count}/{total}, {time.perf_counter() - t0:.0f} s] {_describe(o)}")

    if pending:
        tasks = make_tasks(pending, study_dir, vectorize)
        if ray_address:
            run_ray(tasks, study_dir, ray_address, workers, on_outcome, log, stop_after_episodes)
        else:
            run_local(tasks, study_dir, min(n_workers, len(tasks)), on_outcome, stop_after_episodes)
    result.summary = study_report.write_results(
        plan,
        study_dir,
        result.outcomes,
        figures=figures,
        machines=machines,
        workers=n_workers,
        log=log,
    )
    return result


def _describe(o: dict) -> str:
    who = f"{o['group']} seed {o['seed']}"
    if o["status"] == FAILED:
        return f"{who}: FAILED: {o.get('error')}"
    if o["status"] == SKIPPED:
        return f"{who}: finished before, skipped"
    text = f"{who}: trained {o.get('episodes')} episodes in {o.get('training_time_s')} s"
    if o.get("resumed_from"):
        text += f", resumed at episode {o['resumed_from']}"
    if o.get("group_size", 1) > 1:
        text += f", {o['group_size']} seeds in one process"
    if o.get("final_moving_average") is not None:
        text += f"; final moving average {o['final_moving_average']:.1f}"
    return text


def projection_only(per_episode_s: dict[str, float], **kw) -> dict:
    """The projection of the thesis-scale study from hand-given seconds per episode."""
    from xrlflight.studies import report as study_report

    return study_report.projection(
        {
            m: {"process_s_per_episode": s, "seeds_per_process": 1, "overhead_s": 0.0}
            for m, s in per_episode_s.items()
        },
        **kw,
    )
