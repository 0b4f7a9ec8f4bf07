"""Evaluation suites as data: a named list of reference profiles to fly an agent through.

A suite is a TOML file (the shipped ones in ``xrlflight/data/suites/``, e.g. ``pitch-family``)::

    name = "pitch-family"
    description = "..."                        # optional
    profiles = ["scenario-1", "scenario-2"]    # optional: built-in scenarios or profile files
    [random]                                   # optional: generated profiles
    first_seed = 100000                        # random_profile seeds first_seed..last_seed
    last_seed = 100019                         #   (inclusive)
    duration_s = 30.0                          # the generator's parameters (all optional,
    n_segments = [2, 5]                        #   defaults of random_profile)
    theta_ref_range_deg = [-5.0, 5.0]
    min_segment_s = 3.0

and shapes with their classes (`xrlflight.flights.suite_shapes`: [shape_limits], [[shape]],
[[shapes]]; the shipped ``shapes`` suite). Generator seeds
``xrlflight.envs.references.EVALUATION_SEEDS`` (100000-199999) are reserved for evaluation: a
suite's [random] and [[shapes]] seeds must be among them, and the training profiles
("family", "training", "shapes") are refused. A profile file named in a suite file is
relative to the suite file's folder (`xrlflight.common.table_files`). Errors
(``SuiteError``) name the suite and the key.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xrlflight.common.checks import check_number
from xrlflight.common.table_files import (
    TableFile,
    check_keys,
    load_table_file,
    parse_table_file,
    shipped_names,
)
from xrlflight.envs.references import (
    BUILTIN_PROFILES,
    EVALUATION_SEEDS,
    FAMILY,
    TRAINING,
    ReferenceProfile,
    random_profile,
    resolve_profiles,
)
from xrlflight.envs.shapes import CLASSES, SHAPES
from xrlflight.flights.suite_shapes import TABLE_KEYS, suite_shapes

PACKAGE = "xrlflight.data.suites"

SUITE_KEYS = ("name", "description", "profiles", "random", *TABLE_KEYS)
RANDOM_KEYS = (
    "first_seed", "last_seed", "duration_s", "n_segments", "theta_ref_range_deg", "min_segment_s",
)
# The per-profile figures of a suite table: (metric key, heading, worst is the larger value).
SUITE_COLUMNS = (
    ("theta_error_mean_deg", "mean|err| deg", True),
    ("theta_nmae", "nMAE", True),
    ("theta_error_max_deg", "max|err| deg", True),
    ("load_factor_outside_share", "n outside", True),
    ("altitude_min_m", "h min m", False),
    ("control_activity_deg_s", "act deg/s", True),
    ("control_smoothness", "HF share", True),
    ("control_second_difference_deg_s2", "d2u deg/s2", True),
)


class SuiteError(ValueError):
    """A suite that cannot be used; the message names the suite and the key."""


# A suite is flown (and verified) profile by profile: beyond this many it is a slip (the
# training family's 4096, a seed range typed too wide), not an evaluation.
MAX_SUITE_PROFILES = 1000
MAX_DURATION_S = 3600.0  # a generated profile's length
MAX_SEGMENTS = 1000


@dataclass(frozen=True)
class Suite:
    name: str
    description: str
    profiles: tuple[ReferenceProfile, ...]
    # sha256 of the suite's text and of every profile it flies (files named in it included):
    # what a cached result of the suite is keyed by
    digest: str = ""
    # each profile's class of shape (steps, ramps, sinusoids, manoeuvres; "" for none): the
    # groups of the suite tables; () where no profile has one
    classes: tuple[str, ...] = ()


def builtin_suites() -> tuple[str, ...]:
    return shipped_names(PACKAGE)


def load_suite(name_or_path: str | Path) -> Suite:
    """A shipped suite by name, or a suite file (.toml) by path (profile files named in it
    are relative to its folder)."""
    table = load_table_file(name_or_path, kind="suite", package=PACKAGE, keys=SUITE_KEYS,
                            error_cls=SuiteError)
    return _suite(table)


def parse_suite(text: str, *, source: str = "<string>", folder: Path | None = None) -> Suite:
    """A suite from its text; `folder`: where the profile files it names are (None: the
    names are shipped ones or absolute paths, as in a shipped suite)."""
    return _suite(parse_table_file(text, kind="suite", source=source, keys=SUITE_KEYS,
                                   error_cls=SuiteError, folder=folder))


def _suite(table: TableFile) -> Suite:
    data, source = table.data, table.source
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise SuiteError(f"suite {source}: key 'name' must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise SuiteError(f"suite {source}: key 'description' must be a string")
    listed = data.get("profiles", [])
    if not isinstance(listed, list) or not all(isinstance(p, str) for p in listed):
        raise SuiteError(f"suite {source}: key 'profiles' must be a list of strings")
    profiles: list[ReferenceProfile] = []
    for i, item in enumerate(listed):
        if item in (TRAINING, FAMILY, SHAPES):  # training profiles are never evaluation ones
            raise SuiteError(
                f"suite {source}: key 'profiles[{i}]': {item!r} names training profiles; a "
                "suite flies evaluation profiles (scenario-1, scenario-2, profile files, or a "
                "[random] table of evaluation seeds)"
            )
        ref = item if item in BUILTIN_PROFILES else table.resolve(item)
        try:
            profiles.extend(resolve_profiles(ref))
        except ValueError as err:
            raise SuiteError(f"suite {source}: key 'profiles[{i}]': {err}") from None
    if "random" in data:
        profiles.extend(_random_profiles(data["random"], source))
    classes = [""] * len(profiles)
    for profile, shape_class in suite_shapes(data, source, SuiteError):
        profiles.append(profile)
        classes.append(shape_class)
    if not profiles:
        raise SuiteError(f"suite {source}: no profiles (give 'profiles' or a [random] table)")
    if len(profiles) > MAX_SUITE_PROFILES:
        raise SuiteError(f"suite {source}: {len(profiles)} profiles; a suite flies at most "
                         f"{MAX_SUITE_PROFILES}")
    names = [p.name for p in profiles]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise SuiteError(f"suite {source}: profile {dup!r} is listed twice")
    return Suite(name, description, tuple(profiles), _digest(data, profiles),
                 tuple(classes) if any(classes) else ())


def _digest(data: dict, profiles: list[ReferenceProfile]) -> str:
    h = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode())
    for p in profiles:
        h.update(f"\n{p.name}\n{p.to_csv()}".encode())
    return h.hexdigest()


def _number(table: dict, key: str, source: str, **bounds) -> float:
    try:
        return float(check_number(f"key 'random.{key}'", table[key], **bounds))
    except ValueError as err:
        raise SuiteError(f"suite {source}: {err}") from None


def _random_profiles(table, source: str) -> list[ReferenceProfile]:
    if not isinstance(table, dict):
        raise SuiteError(f"suite {source}: key 'random' must be a table")
    check_keys(table, RANDOM_KEYS, f"suite {source}", SuiteError, prefix="random.")
    for key in ("first_seed", "last_seed"):
        if not isinstance(table.get(key), int) or isinstance(table.get(key), bool):
            raise SuiteError(f"suite {source}: key 'random.{key}' must be an integer")
    first, last = table["first_seed"], table["last_seed"]
    if last < first:
        raise SuiteError(f"suite {source}: key 'random.last_seed' is below 'random.first_seed'")
    kwargs = {}
    if "duration_s" in table:
        kwargs["duration_s"] = _number(table, "duration_s", source, low=0.0, low_open=True,
                                       high=MAX_DURATION_S)
    if "min_segment_s" in table:
        kwargs["min_segment_s"] = _number(table, "min_segment_s", source, low=0.0,
                                          low_open=True, high=MAX_DURATION_S)
    for key, kind in (("n_segments", int), ("theta_ref_range_deg", float)):
        if key in table:
            value = table[key]
            ok = isinstance(value, list) and len(value) == 2 and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in value
            ) and (kind is float or all(isinstance(v, int) for v in value))
            if not ok:
                raise SuiteError(
                    f"suite {source}: key 'random.{key}' must be a list of two "
                    f"{'integers' if kind is int else 'finite numbers'}, got {value!r}"
                )
            kwargs[key] = tuple(kind(v) for v in value)
    if kwargs.get("n_segments", (0, 0))[1] > MAX_SEGMENTS:
        raise SuiteError(f"suite {source}: key 'random.n_segments' must be at most "
                         f"{MAX_SEGMENTS}, got {table['n_segments'][1]}")
    try:
        random_profile(first, **kwargs)  # the generator's own checks, once
    except ValueError as err:
        raise SuiteError(f"suite {source}: key 'random': {err}") from None
    if first not in EVALUATION_SEEDS or last not in EVALUATION_SEEDS:
        raise SuiteError(
            f"suite {source}: keys 'random.first_seed'..'random.last_seed' ({first}..{last}) "
            f"must be evaluation seeds, {EVALUATION_SEEDS[0]}..{EVALUATION_SEEDS[-1]} (the "
            "training family never draws them)"
        )
    if last - first + 1 > MAX_SUITE_PROFILES:
        raise SuiteError(f"suite {source}: 'random' seeds {first}..{last} are "
                         f"{last - first + 1} profiles; a suite flies at most "
                         f"{MAX_SUITE_PROFILES}")
    return [random_profile(seed, **kwargs) for seed in range(first, last + 1)]


def suite_summary(rows: list[dict]) -> dict:
    """Mean and worst of each SUITE_COLUMNS figure over the profiles' metrics, and how many
    profiles left the envelope (None-valued figures are left out of the mean and worst);
    where rows carry a "class" (a suite with classes), the same per class under "by_class"
    (the classes of shapes in their order, then any others as they come)."""
    out = _summary(rows)
    named = [r.get("class") for r in rows if r.get("class")]
    if named:
        order = [c for c in CLASSES if c in named] + list(dict.fromkeys(
            c for c in named if c not in CLASSES))
        out["by_class"] = {c: _summary([r for r in rows if r.get("class") == c]) for c in order}
    return out


def _summary(rows: list[dict]) -> dict:
    mean, worst = {}, {}
    for key, _, larger_is_worse in SUITE_COLUMNS:
        values = [r[key] for r in rows if r.get(key) is not None]
        mean[key] = float(np.mean(values)) if values else None
        worst[key] = (max if larger_is_worse else min)(values) if values else None
    return {
        "profiles": len(rows),
        "mean": mean,
        "worst": worst,
        "outside_envelope_count": sum(1 for r in rows if r.get("outside_envelope")),
    }
