"""A study's plan: its groups of runs (one configuration each), its seeds, and study.json.

A study folder holds one ordinary run folder (runs/training.py) per (group, seed) pair plus
the plan and the results drawn from the runs (docs/studies.md is the manual):

    study.json        the plan: kind, base configuration, groups, seeds (rewritten per call)
    runs/<group>/seed_<n>/   one run folder per pair (config.toml, metrics.csv, ...)
    aggregate/<group>.csv    mean, sigma, mean - sigma, mean + sigma per episode
    summary.json, summary.md training time per group, ratios, final rewards, projection
    figures/*.png            learning and loss curves averaged over runs, sigma bands

A "study" compares methods on one base configuration; a "sweep" changes one setting at a time
(`--param agent.learning_rate=1e-4,5e-5`, read by config_io.set_dotted).

This module imports no JAX at import time: worker processes set their thread flags first.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from xrlflight.common import config_io
from xrlflight.common.config_io import ConfigError
from xrlflight.common.files import write_text_atomic

STUDY_FORMAT = "xrlflight-study/1"
STUDY_FILE = "study.json"
RUNS_DIR = "runs"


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


def train_config(d: dict):
    """The TrainConfig of a plan's dict (a group's or a pair's configuration, or the base)."""
    from xrlflight.runs.config import TrainConfig

    return config_io.from_dict(TrainConfig, d)


# A study trains one run per (group, seed): beyond this many seeds it is a typing slip, not a
# study (the thesis's has 25), and the plan alone would fill the memory.
MAX_SEEDS = 1000


def _seed_item(item: str, text: str) -> int:
    try:
        return int(item)
    except ValueError:
        raise ConfigError(
            f"--seeds wants a number N or a list of whole numbers like 0,3,7; {item.strip()!r} "
            f"in {text!r} is not one"
        ) from None


def parse_seeds(text: str | int, first: int = 0) -> tuple[int, ...]:
    """'5' -> seeds first..first+4; '0,3,7' -> those seeds (at most MAX_SEEDS, each below
    2**31; errors name --seeds and the text as given)."""
    from xrlflight.runs.config import SEED_LIMIT  # here: importing plan loads no JAX

    text = str(text).strip()
    if "," in text:
        items = text.split(",")
        if not all(i.strip() for i in items):
            raise ConfigError(f"--seeds {text!r} has an empty item; give a list like 0,3,7")
        seeds = tuple(_seed_item(i, text) for i in items)
    else:
        n = _seed_item(text, text)
        if n < 1:
            raise ConfigError(f"--seeds must be at least 1, got {text}")
        if n > MAX_SEEDS:
            raise ConfigError(f"--seeds {text}: at most {MAX_SEEDS} seeds (one run each)")
        if first < 0 or first + n > SEED_LIMIT:
            raise ConfigError(f"--first-seed {first} and --seeds {text}: seeds must be "
                              f"non-negative and below 2**31 ({SEED_LIMIT})")
        seeds = tuple(range(first, first + n))
    if len(seeds) > MAX_SEEDS:
        raise ConfigError(f"--seeds: at most {MAX_SEEDS} seeds (one run each), got {len(seeds)}")
    if len(set(seeds)) != len(seeds) or any(s < 0 for s in seeds):
        raise ConfigError(f"seeds must be distinct and non-negative, got {text!r}")
    if any(s >= SEED_LIMIT for s in seeds):
        raise ConfigError(f"seeds must be below 2**31 ({SEED_LIMIT}), got {max(seeds)}")
    return seeds


def parse_param(text: str) -> tuple[str, tuple[str, ...]]:
    """'agent.hidden=128x128,64x64' -> ('agent.hidden', ('128x128', '64x64'))."""
    if "=" not in text:
        raise ConfigError(f"--param wants NAME=V1,V2,..., got {text!r}")
    name, _, values = text.partition("=")
    vals = tuple(v.strip() for v in values.split(","))
    if not name.strip() or not all(vals):
        raise ConfigError(f"--param wants NAME=V1,V2,... with no empty value, got {text!r}")
    return name.strip(), vals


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
        except (ConfigError, ValueError) as err:  # a method the base cannot run: refused now
            raise ConfigError(f"--methods {m}: {err}") from None
        groups.append(Group(m, config_io.to_dict(cfg), method=m))
    return Plan("study", base_d, tuple(groups), tuple(seeds))


def sweep_plan(base, params: Sequence[tuple[str, Sequence[str]]], seeds: Sequence[int]) -> Plan:
    """One parameter at a time (SPEC section 7): each value of each parameter on the base
    configuration with every other setting at its base value, every seed. An unknown name or
    an invalid value is a ConfigError naming it, before any folder is made (as --methods)."""
    if not params:
        raise ConfigError("give at least one --param NAME=V1,V2,...")
    base_d = config_io.to_dict(base)
    groups, labels = [], set()
    for name, values in params:
        if name == "seed":  # every pair's seed is one of --seeds: the groups would be one run
            raise ConfigError("--param seed: the seeds of a sweep are --seeds (each group runs "
                              "every seed); sweep another setting")
        config_io.field_type(base, name)  # unknown names fail here
        if not values:
            raise ConfigError(f"--param {name}: no values")
        for text in values:
            label = f"{name}={text}"
            if label in labels:
                raise ConfigError(f"--param {label} given twice")
            labels.add(label)
            try:
                cfg = config_io.set_dotted(base, name, text)
            except (ConfigError, ValueError) as err:
                raise ConfigError(f"--param {label}: {err}") from None
            groups.append(Group(label, config_io.to_dict(cfg), None, cfg.agent.method, name, text))
    return Plan(
        "sweep", base_d, tuple(groups), tuple(seeds), tuple((n, tuple(v)) for n, v in params)
    )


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
        diff = config_diff(old.base, new.base)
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


def config_diff(a: dict, b: dict) -> list[str]:
    """The dotted settings in which two configuration dicts differ, as 'key: a -> b'."""
    fa, fb = _flat(a), _flat(b)
    return [
        f"{k}: {fa.get(k)!r} -> {fb.get(k)!r}"
        for k in sorted(set(fa) | set(fb))
        if fa.get(k) != fb.get(k)
    ]
