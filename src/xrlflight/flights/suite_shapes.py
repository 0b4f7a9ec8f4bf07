"""The shapes of an evaluation suite (`xrlflight.envs.shapes`): a suite file's tables

    [shape_limits]              # the limits every shape of the file is drawn within
    theta_max_deg = 10.0        #   (envs.shapes.ShapeLimits; all four keys)
    rate_max_deg_s = 1.68
    descent_max_m = 68.0
    v_trim_m_s = 90.0

    [[shape]]                   # one named shape (envs.shapes.Shape), any number of them
    name = "sine-5deg-20s"
    kind = "sine"               # hold, step, ramp, sine, doublet, 3211
    amplitude_deg = 5.0         # the Shape's fields (all but kind optional); duration_s too
    period_s = 20.0

    [[shapes]]                  # random shapes, any number of such tables
    first_seed = 100200         # envs.shapes.random_shape_profile seeds first..last
    last_seed = 100207          #   (inclusive; evaluation seeds only)
    kinds = ["ramp"]            # the generator's settings (ShapeFamily's; all optional)

Each profile carries its class (steps, ramps, sinusoids, manoeuvres) from its kind. Errors
(the caller's error class) name the suite and the key.
"""

from __future__ import annotations

import dataclasses
import math

from xrlflight.envs.references import EVALUATION_SEEDS, ReferenceProfile
from xrlflight.envs.shapes import (
    GENERATOR_DEFAULTS,
    GENERATOR_KEYS,
    Shape,
    ShapeLimits,
    check_generator,
    random_shape_profile,
    shape_profile,
)

LIMIT_KEYS = tuple(f.name for f in dataclasses.fields(ShapeLimits))
SHAPE_KEYS = ("name", "duration_s", *(f.name for f in dataclasses.fields(Shape)))
SHAPES_KEYS = ("first_seed", "last_seed", *GENERATOR_KEYS)
TABLE_KEYS = ("shape_limits", "shape", "shapes")
MAX_SHAPE_PROFILES = 1000


def _fail(error_cls, source: str, message: str):
    raise error_cls(f"suite {source}: {message}")


def _keys(table, known: tuple[str, ...], where: str, source: str, error_cls) -> None:
    if not isinstance(table, dict):
        _fail(error_cls, source, f"key {where!r} must be a table")
    unknown = [k for k in table if k not in known]
    if unknown:
        _fail(error_cls, source, f"unknown key '{where}.{unknown[0]}' (known: "
                                 f"{', '.join(known)})")


def _number(value, where: str, source: str, error_cls) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        _fail(error_cls, source, f"key {where!r} must be a finite number, got {value!r}")
    return float(value)


def _limits(data: dict, source: str, error_cls) -> ShapeLimits:
    table = data.get("shape_limits")
    if table is None:
        _fail(error_cls, source, "shapes need a [shape_limits] table (" + ", ".join(LIMIT_KEYS)
              + ")")
    _keys(table, LIMIT_KEYS, "shape_limits", source, error_cls)
    missing = [k for k in LIMIT_KEYS if k not in table]
    if missing:
        _fail(error_cls, source, f"key 'shape_limits.{missing[0]}' is missing")
    values = {k: _number(table[k], f"shape_limits.{k}", source, error_cls) for k in LIMIT_KEYS}
    try:
        return ShapeLimits(**values)
    except ValueError as err:
        _fail(error_cls, source, f"key 'shape_limits': {err}")


def _array(data: dict, key: str, source: str, error_cls) -> list:
    tables = data.get(key, [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        _fail(error_cls, source, f"key {key!r} must be an array of tables ([[{key}]])")
    return tables


def _named_shape(table: dict, where: str, limits, source: str, error_cls):
    _keys(table, SHAPE_KEYS, where, source, error_cls)
    name = table.get("name")
    if not isinstance(name, str) or not name:
        _fail(error_cls, source, f"key '{where}.name' must be a non-empty string")
    kwargs = {}
    for key, value in table.items():
        if key in ("name", "kind"):
            continue
        kwargs[key] = _number(value, f"{where}.{key}", source, error_cls)
    duration = kwargs.pop("duration_s", 30.0)
    try:
        shape = Shape(kind=table.get("kind"), **kwargs)
        return shape_profile(shape, limits, name=name, duration_s=duration), shape.shape_class
    except (TypeError, ValueError) as err:
        _fail(error_cls, source, f"key {where!r}: {err}")


def _generator(table: dict, where: str, source: str, error_cls) -> dict:
    kwargs = {}
    for key in GENERATOR_KEYS:
        if key not in table:
            continue
        value = table[key]
        if key == "kinds":
            if not isinstance(value, list) or not all(isinstance(k, str) for k in value):
                _fail(error_cls, source, f"key '{where}.kinds' must be a list of names")
            kwargs[key] = tuple(value)
        elif key == "duration_s":
            kwargs[key] = _number(value, f"{where}.{key}", source, error_cls)
        else:
            if not isinstance(value, list) or len(value) != 2:
                _fail(error_cls, source, f"key '{where}.{key}' must be a list of two numbers")
            kwargs[key] = tuple(_number(v, f"{where}.{key}", source, error_cls) for v in value)
    try:
        check_generator(**{**GENERATOR_DEFAULTS, **kwargs})
    except ValueError as err:
        _fail(error_cls, source, f"key {where!r}: {err}")
    return kwargs


def _random_shapes(table: dict, where: str, limits, source: str, error_cls):
    _keys(table, SHAPES_KEYS, where, source, error_cls)
    for key in ("first_seed", "last_seed"):
        value = table.get(key)
        if not isinstance(value, int) or isinstance(value, bool):
            _fail(error_cls, source, f"key '{where}.{key}' must be an integer")
    first, last = table["first_seed"], table["last_seed"]
    if last < first:
        _fail(error_cls, source, f"key '{where}.last_seed' is below '{where}.first_seed'")
    if first not in EVALUATION_SEEDS or last not in EVALUATION_SEEDS:
        _fail(error_cls, source, f"keys '{where}.first_seed'..'{where}.last_seed' ({first}.."
              f"{last}) must be evaluation seeds, {EVALUATION_SEEDS[0]}..{EVALUATION_SEEDS[-1]}")
    if last - first + 1 > MAX_SHAPE_PROFILES:
        _fail(error_cls, source, f"'{where}' seeds {first}..{last} are more than "
                                 f"{MAX_SHAPE_PROFILES} profiles")
    kwargs = _generator(table, where, source, error_cls)
    return [random_shape_profile(seed, limits, **kwargs) for seed in range(first, last + 1)]


def suite_shapes(data: dict, source: str,
                 error_cls: type[ValueError]) -> list[tuple[ReferenceProfile, str]]:
    """(profile, class) for every [[shape]] and then every [[shapes]] table of a suite."""
    named = _array(data, "shape", source, error_cls)
    drawn = _array(data, "shapes", source, error_cls)
    if not named and not drawn:
        if "shape_limits" in data:
            _fail(error_cls, source, "[shape_limits] without [[shape]] or [[shapes]] tables")
        return []
    limits = _limits(data, source, error_cls)
    out = [_named_shape(t, f"shape[{i}]", limits, source, error_cls)
           for i, t in enumerate(named)]
    for i, t in enumerate(drawn):
        out.extend(_random_shapes(t, f"shapes[{i}]", limits, source, error_cls))
    return out
