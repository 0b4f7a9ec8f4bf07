"""Reference pitch profiles: the file format, the loader, the built-in scenarios, a generator.

A profile is theta_ref relative to the trim pitch angle (deg), piecewise constant: each
breakpoint (t_s, theta_ref_deg) holds until the next one; the last breakpoint marks the end of
the profile (its value is used at that instant only). The file format (``.csv``)::

    # xrlflight reference profile
    # name: scenario-1
    t_s,theta_ref_deg
    0,-3.5
    15,2
    23,0
    30,0

Lines starting with ``#`` are comments; a ``# name: ...`` comment names the profile. The
header row is required; times start at 0, strictly increase, and are finite. Numbers are plain
decimals (an optional sign, ASCII digits, an optional point and exponent: ``-3.5``, ``1e-05``);
underscores (``1_000``), ``inf``, ``nan`` and other forms Python's ``float`` would accept are
refused. theta_ref stays within the validity range of the linear model,
``|theta_ref_deg| <= THETA_REF_LIMIT_DEG`` (15 deg relative to trim: three times the thesis
family's 5 deg, and the pitch bound of the Citation task's envelope, where the small-angle
linearisation still holds; see docs/model-and-environment.md). A file is at most
``MAX_PROFILE_BYTES`` (1 MB), checked before it is read.
"""

from __future__ import annotations

import csv
import functools
import io
import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from xrlflight.common.checks import as_given, check_number
from xrlflight.common.files import write_text_atomic

BUILTIN_PROFILES = ("scenario-1", "scenario-2")
TRAINING = "training"
FAMILY = "family"  # the random training family (ReferenceFamily), one profile per episode
HEADER = ("t_s", "theta_ref_deg")
# The validity range of theta_ref, deg relative to trim pitch (both signs): where the linear
# model's small-angle terms hold (1 - cos 15 deg = 3.4%, the pitch bound of the envelope).
THETA_REF_LIMIT_DEG = 15.0
# The largest profile file (and text) accepted, bytes: a 30 s profile needs a few hundred.
MAX_PROFILE_BYTES = 1_000_000
_PLAIN_NUMBER = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")


class ProfileError(ValueError):
    """A reference profile that cannot be used; the message names the file, line or field."""


@dataclass(frozen=True)
class ReferenceProfile:
    """A piecewise-constant theta_ref profile (deg, relative to trim pitch)."""

    name: str
    t_s: tuple[float, ...]
    theta_ref_deg: tuple[float, ...]

    def __post_init__(self):
        _validate(self.name, np.asarray(self.t_s, float), np.asarray(self.theta_ref_deg, float))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def at(self, t_s) -> np.ndarray:
        """theta_ref (deg, relative to trim) at times t_s (zero-order hold)."""
        t = np.asarray(t_s, dtype=float)
        if np.any(t < 0) or np.any(t > self.duration_s + 1e-9):
            raise ProfileError(
                f"profile {self.name!r} covers [0, {self.duration_s:g}] s; asked for "
                f"t in [{t.min():g}, {t.max():g}] s"
            )
        # A tiny tolerance keeps t = k * dt on the breakpoint it is meant to be on.
        idx = np.searchsorted(np.asarray(self.t_s), t + 1e-9, side="right") - 1
        return np.asarray(self.theta_ref_deg)[idx]

    def sample(self, dt_s: float, n_steps: int) -> np.ndarray:
        """theta_ref (deg) at t = k * dt_s for k = 0..n_steps (n_steps + 1 values).

        Raises ProfileError if the profile is shorter than the episode.
        """
        end_s = n_steps * dt_s
        if self.duration_s + 1e-9 < end_s:
            raise ProfileError(
                f"profile {self.name!r} lasts {self.duration_s:g} s, shorter than the episode "
                f"({end_s:g} s = {n_steps} steps of {dt_s:g} s)"
            )
        return self.at(np.arange(n_steps + 1) * dt_s)

    def to_csv(self) -> str:
        buf = io.StringIO()
        buf.write("# xrlflight reference profile\n")
        buf.write(f"# name: {self.name}\n")
        buf.write(",".join(HEADER) + "\n")
        for t, v in zip(self.t_s, self.theta_ref_deg, strict=True):
            buf.write(f"{t:g},{v:g}\n")
        return buf.getvalue()

    def save(self, path: str | Path) -> Path:
        return write_text_atomic(path, self.to_csv())


def _validate(name: str, t: np.ndarray, v: np.ndarray) -> None:
    if t.ndim != 1 or t.shape != v.shape or t.size < 2:
        raise ProfileError(f"profile {name!r}: need at least two breakpoints of (t_s, value)")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ProfileError(f"profile {name!r}: t_s and theta_ref_deg must be finite numbers")
    if t[0] != 0.0:
        raise ProfileError(
            f"profile {name!r}: the first breakpoint must be at t_s = 0, got {t[0]:g}"
        )
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0)) + 1
        raise ProfileError(
            f"profile {name!r}: t_s must strictly increase (breakpoint {k + 1}: {t[k]:g} after "
            f"{t[k - 1]:g})"
        )
    outside = np.abs(v) > THETA_REF_LIMIT_DEG
    if np.any(outside):
        k = int(np.argmax(outside))
        raise ProfileError(
            f"profile {name!r}: breakpoint {k + 1} (t_s = {t[k]:g}): {_outside_range(v[k])}"
        )


def _outside_range(value: float) -> str:
    return (
        f"theta_ref_deg = {as_given(value)} is outside the validity range "
        f"[-{THETA_REF_LIMIT_DEG:g}, {THETA_REF_LIMIT_DEG:g}] deg relative to trim pitch "
        "(the linear model's small-angle range)"
    )


def _number(text_value: str, field: str, where: str) -> float:
    """A plain decimal number (see the module doc), finite; ProfileError naming `where`."""
    text_value = text_value.strip()
    try:
        value = float(text_value)
    except ValueError:
        raise ProfileError(f"{where}: field {field!r} is not a number: {text_value!r}") from None
    if not np.isfinite(value):
        raise ProfileError(f"{where}: field {field!r} is not finite: {text_value!r}")
    if not _PLAIN_NUMBER.fullmatch(text_value):
        raise ProfileError(
            f"{where}: field {field!r} is not a plain decimal number: {text_value!r} (write an "
            "optional sign, digits 0-9, an optional point and exponent; no underscores)"
        )
    return value


def parse_profile(text: str, *, source: str = "<string>") -> ReferenceProfile:
    """Parse the CSV profile format; errors name the source and the line."""
    if len(text) > MAX_PROFILE_BYTES:
        raise ProfileError(
            f"{source}: profile text of {len(text)} characters is over the limit of "
            f"{MAX_PROFILE_BYTES} (a profile needs one short line per breakpoint)"
        )
    name = Path(source).stem if source != "<string>" else "custom"
    rows: list[tuple[int, list[str]]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            body = stripped.lstrip("#").strip()
            if body.lower().startswith("name:"):
                name = body.split(":", 1)[1].strip() or name
            continue
        rows.append((lineno, next(csv.reader([stripped]))))
    if not rows:
        raise ProfileError(f"{source}: empty profile (no header row {','.join(HEADER)!r})")
    header_line, header = rows[0]
    if tuple(c.strip() for c in header) != HEADER:
        raise ProfileError(
            f"{source}, line {header_line}: header must be {','.join(HEADER)!r}, "
            f"got {','.join(header)!r}"
        )
    t, v = [], []
    for lineno, fields in rows[1:]:
        if len(fields) != 2:
            raise ProfileError(
                f"{source}, line {lineno}: expected 2 fields (t_s, theta_ref_deg), "
                f"got {len(fields)}"
            )
        where = f"{source}, line {lineno}"
        for field, text_value, out in zip(HEADER, fields, (t, v), strict=True):
            out.append(_number(text_value, field, where))
        if abs(v[-1]) > THETA_REF_LIMIT_DEG:
            raise ProfileError(f"{where}: {_outside_range(v[-1])}")
        if len(t) >= 2 and t[-1] <= t[-2]:
            raise ProfileError(
                f"{source}, line {lineno}: t_s must strictly increase ({t[-1]:g} after {t[-2]:g})"
            )
    if not t:
        raise ProfileError(f"{source}: no breakpoints after the header")
    if t[0] != 0.0:
        raise ProfileError(f"{source}, line {rows[1][0]}: the first breakpoint must be at t_s = 0")
    try:
        return ReferenceProfile(name, tuple(t), tuple(v))
    except ProfileError as err:
        raise ProfileError(f"{source}: {err}") from None


def load_profile(path: str | Path) -> ReferenceProfile:
    """Load a profile file (CSV format above, UTF-8, at most MAX_PROFILE_BYTES)."""
    path = Path(path)
    if not path.exists():
        raise ProfileError(f"reference profile file not found: {path}")
    if not path.is_file():
        raise ProfileError(f"reference profile {path} is not a regular file")
    too_big = (
        f"reference profile {path} is larger than the limit of {MAX_PROFILE_BYTES} bytes "
        "(a profile needs one short line per breakpoint)"
    )
    if path.stat().st_size > MAX_PROFILE_BYTES:
        raise ProfileError(too_big)
    with path.open("rb") as f:
        data = f.read(MAX_PROFILE_BYTES + 1)  # never more than the limit, even if it grew
    if len(data) > MAX_PROFILE_BYTES:
        raise ProfileError(too_big)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise ProfileError(
            f"reference profile {path} is not UTF-8 text (byte {err.start})"
        ) from None
    return parse_profile(text, source=str(path))


def builtin_profile(name: str) -> ReferenceProfile:
    """One of the built-in evaluation scenarios ("scenario-1", "scenario-2")."""
    if name not in BUILTIN_PROFILES:
        raise ProfileError(
            f"unknown built-in profile {name!r}; known: {', '.join(BUILTIN_PROFILES)}"
        )
    text = resources.files("xrlflight.data.references").joinpath(f"{name}.csv").read_text()
    return parse_profile(text, source=f"{name}.csv")


def resolve_profiles(
    reference: str | Path | ReferenceProfile | list,
    family: ReferenceFamily | None = None,
) -> tuple[ReferenceProfile, ...]:
    """Turn a user's reference argument into the profiles an episode draws from.

    "scenario-1" / "scenario-2": that scenario; "training": the thesis's two training tasks
    (one drawn per episode); "family": the profiles of `family` (default ReferenceFamily());
    a path: that file; a ReferenceProfile or a list of any of these.
    """
    if isinstance(reference, ReferenceProfile):
        return (reference,)
    if isinstance(reference, list | tuple):
        out: list[ReferenceProfile] = []
        for item in reference:
            out.extend(resolve_profiles(item, family))
        if not out:
            raise ProfileError("an empty list of reference profiles")
        return tuple(out)
    ref = str(reference)
    if ref == TRAINING:
        return tuple(builtin_profile(n) for n in BUILTIN_PROFILES)
    if ref == FAMILY:
        return (family or ReferenceFamily()).profiles()
    if ref in BUILTIN_PROFILES:
        return (builtin_profile(ref),)
    path = Path(ref)
    if path.suffix.lower() == ".csv" or path.exists():
        return (load_profile(path),)
    raise ProfileError(
        f"unknown reference {ref!r}: use one of "
        f"{', '.join((*BUILTIN_PROFILES, TRAINING, FAMILY))} "
        "or the path of a profile file (.csv)"
    )


def random_profile(
    seed: int,
    *,
    duration_s: float = 30.0,
    n_segments: tuple[int, int] = (2, 5),
    theta_ref_range_deg: tuple[float, float] = (-5.0, 5.0),
    min_segment_s: float = 3.0,
    name: str | None = None,
) -> ReferenceProfile:
    """A random piecewise-constant profile, reproducible from its seed.

    The number of segments is drawn from [n_segments[0], n_segments[1]]; segment boundaries are
    at least min_segment_s apart and on a 0.05 s grid; each level is uniform in the range.
    """
    if not all(math.isfinite(x) for x in theta_ref_range_deg) or not (
        -THETA_REF_LIMIT_DEG <= theta_ref_range_deg[0] <= theta_ref_range_deg[1]
        <= THETA_REF_LIMIT_DEG
    ):
        raise ValueError(
            f"theta_ref_range_deg must be an ordered range within "
            f"[-{THETA_REF_LIMIT_DEG:g}, {THETA_REF_LIMIT_DEG:g}] deg, got {theta_ref_range_deg}"
        )
    check_number("duration_s", duration_s, low=0.0, low_open=True)
    check_number("min_segment_s", min_segment_s, low=0.0, low_open=True)
    lo, hi = n_segments
    if not (1 <= lo <= hi):
        raise ValueError(f"n_segments must satisfy 1 <= low <= high, got {n_segments}")
    if hi * min_segment_s > duration_s:
        raise ValueError("min_segment_s too long for that many segments in duration_s")
    rng = np.random.default_rng(seed)
    k = int(rng.integers(lo, hi + 1))
    slack = duration_s - k * min_segment_s
    cuts = np.sort(rng.uniform(0.0, slack, size=k - 1))
    starts = np.concatenate([[0.0], cuts + min_segment_s * np.arange(1, k)])
    starts = np.round(starts / 0.05) * 0.05
    levels = np.round(rng.uniform(*theta_ref_range_deg, size=k), 2)
    t = (*map(float, starts), float(duration_s))
    v = (*map(float, levels), float(levels[-1]))
    return ReferenceProfile(name or f"random-{seed}", t, v)


# Generator seeds reserved for evaluation suites: a family never draws from them.
EVALUATION_SEEDS = range(100_000, 200_000)


def check_training_seeds(table: str, first_seed: int, n_profiles: int) -> None:
    """ValueError naming the `table` ("family", "shapes") unless its n_profiles >= 1 seeds
    from first_seed are non-negative and clear of EVALUATION_SEEDS: training profiles must
    never be evaluation profiles."""
    if n_profiles < 1:
        raise ValueError(f"{table}.n_profiles must be at least 1, got {n_profiles}")
    last = first_seed + n_profiles - 1
    if first_seed < 0 or (first_seed <= EVALUATION_SEEDS[-1] and last >= EVALUATION_SEEDS[0]):
        raise ValueError(
            f"{table} seeds {first_seed}..{last} overlap the evaluation seeds "
            f"{EVALUATION_SEEDS[0]}..{EVALUATION_SEEDS[-1]} (or are negative): training "
            "profiles must never be evaluation profiles"
        )


@dataclass(frozen=True)
class ReferenceFamily:
    """The training task "family": random piecewise-constant profiles (`random_profile`).

    Each episode flies one of `n_profiles` profiles drawn from generator seeds
    `first_seed .. first_seed + n_profiles - 1` (a fixed, reproducible bank; the evaluation
    seeds 100000-199999 are refused). Defaults: the thesis family (levels within +/-5 deg of
    trim pitch, one to six changes in 30 s, at least `min_segment_s` between changes), inside
    the linear model's validity range.
    """

    n_profiles: int = 4096
    first_seed: int = 0
    n_segments: tuple[int, int] = (2, 7)
    theta_ref_range_deg: tuple[float, float] = (-5.0, 5.0)
    min_segment_s: float = 2.0
    duration_s: float = 30.0

    def __post_init__(self):
        check_training_seeds("family", self.first_seed, self.n_profiles)
        # The generator's own checks, once, with a clear name.
        try:
            random_profile(self.first_seed, **self.generator_kwargs())
        except ValueError as err:
            raise ValueError(f"family: {err}") from None

    def generator_kwargs(self) -> dict:
        return {
            "duration_s": self.duration_s,
            "n_segments": tuple(self.n_segments),
            "theta_ref_range_deg": tuple(self.theta_ref_range_deg),
            "min_segment_s": self.min_segment_s,
        }

    def profiles(self) -> tuple[ReferenceProfile, ...]:
        return _family_profiles(self)


@functools.lru_cache(maxsize=4)
def _family_profiles(family: ReferenceFamily) -> tuple[ReferenceProfile, ...]:
    kwargs = family.generator_kwargs()
    return tuple(
        random_profile(seed, **kwargs)
        for seed in range(family.first_seed, family.first_seed + family.n_profiles)
    )


def change_tables(refs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(change_step, change_value) [P, max_changes]: where each sampled profile changes value
    (the step k with refs[k] != refs[k - 1]) and to what; padded past the end."""
    n_steps = refs.shape[1] - 1
    changes = [np.flatnonzero(np.diff(r) != 0) + 1 for r in refs]
    width = max(1, max(len(c) for c in changes))
    step = np.full((len(refs), width), n_steps + 1, dtype=np.int64)
    value = np.zeros((len(refs), width))
    for i, (r, c) in enumerate(zip(refs, changes, strict=True)):
        step[i, : len(c)] = c
        value[i, : len(c)] = r[c]
        value[i, len(c):] = r[-1]
    return step, value
