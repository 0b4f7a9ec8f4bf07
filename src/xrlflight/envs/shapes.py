"""Reference shapes: steps, ramps, sinusoids, doublets and 3-2-1-1 inputs within an aircraft's
limits, one at a time (`Shape`), drawn at random (`random_shape`), as a training family
(`ShapeFamily`, the task's reference "shapes") and as evaluation suites (`flights.suites`).

A shape is theta_ref(t) in deg relative to trim pitch, written as a `ReferenceProfile` sampled
on a 0.05 s grid (``GRID_S``; zero-order hold between samples, values rounded to 0.001 deg),
so every reference still has one form. Its kind and class:

============  ============  ==============================================================
kind          class         theta_ref (A = amplitude_deg, signed; t0 = start_s)
============  ============  ==============================================================
levels        steps         random piecewise-constant levels in +/-|A_max| (`random_profile`)
hold          steps         A from t = 0 (a constant reference away from the initial trim)
step          steps         0, A from t0 for hold_s (or to the end), then 0
ramp          ramps         0, at rate_deg_s to A, held hold_s, back to 0 at the same rate
sine          sinusoids     0, then A sin(2 pi (t - t0) / period_s) to the end
doublet       manoeuvres    +A, -A, each pulse_s, then 0
3211          manoeuvres    +A for 3 pulse_s, -A for 2, +A for 1, -A for 1, then 0
============  ============  ==============================================================

Limits (`ShapeLimits`, about the aircraft's trim, from its spec and task, `shape_limits`):

- theta_max_deg: |theta_ref| at most ``THETA_SHARE`` (2/3) of the room the envelope's pitch
  bound leaves about trim pitch, and never more than the linear model's validity range
  (`references.THETA_REF_LIMIT_DEG`, 15 deg);
- rate_max_deg_s: the ramps' rate and the sinusoids' peak rate (A 2 pi / period) at most
  ``RATE_SHARE`` (0.9) of the pitch rate the load-factor band allows in a steady pull-up,
  g min(n_max - 1, 1 - n_min) / V_trim (1.87 deg/s for the Citation at 90 m/s and 0.7-1.3 g):
  a faster sinusoid is slowed (its period lengthened), a faster ramp is capped;
- descent_max_m: the height V_trim * integral of theta_ref dt (flight path about equal to
  pitch once the short period has settled) may fall at most ``DESCENT_SHARE`` (0.8) of the
  height from trim down to the rewards' altitude break (68 m for the Citation: 2000 to
  1915 m). A profile that would go lower is mirrored (nose-up first); if the mirror would too,
  the better of the two is scaled down to the bound.

Steps and manoeuvres change the reference at once, as the pitch-family steps do; the
controller, not the reference, keeps the load factor in its band there.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields, replace

import numpy as np

from xrlflight.envs.references import (
    THETA_REF_LIMIT_DEG,
    ProfileError,
    ReferenceFamily,
    ReferenceProfile,
    check_training_seeds,
    random_profile,
    resolve_profiles,
)

SHAPES = "shapes"  # the task's reference name for the ShapeFamily
GRID_S = 0.05
VALUE_DECIMALS = 3  # theta_ref rounded to 0.001 deg
G_M_S2 = 9.80665
THETA_SHARE = 2.0 / 3.0
RATE_SHARE = 0.9
DESCENT_SHARE = 0.8
CLASSES = ("steps", "ramps", "sinusoids", "manoeuvres")
KIND_CLASSES = {
    "levels": "steps", "hold": "steps", "step": "steps", "ramp": "ramps", "sine": "sinusoids",
    "doublet": "manoeuvres", "3211": "manoeuvres",
}
KINDS = tuple(KIND_CLASSES)
# The pulses of the manoeuvres: (sign, length in pulse_s).
PULSES = {"doublet": ((1, 1), (-1, 1)), "3211": ((1, 3), (-1, 2), (1, 1), (-1, 1))}


@dataclass(frozen=True)
class ShapeLimits:
    """What a shape may ask of the aircraft (see the module doc); deg, deg/s, m, m/s."""

    theta_max_deg: float
    rate_max_deg_s: float
    descent_max_m: float
    v_trim_m_s: float

    def __post_init__(self):
        for name in ("theta_max_deg", "rate_max_deg_s", "v_trim_m_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"shape limits: {name} must be a positive number, got {value}")
        if not (math.isfinite(self.descent_max_m) and self.descent_max_m >= 0):
            raise ValueError(f"shape limits: descent_max_m must be a number >= 0, got "
                             f"{self.descent_max_m}")
        if self.theta_max_deg > THETA_REF_LIMIT_DEG:
            raise ValueError(f"shape limits: theta_max_deg {self.theta_max_deg:g} is beyond the "
                             f"validity range of {THETA_REF_LIMIT_DEG:g} deg")


def shape_limits(*, v_trim_m_s: float, h_trim_m: float, h_break_m: float,
                 n_band_g: tuple[float, float], theta_room_deg: float) -> ShapeLimits:
    """The limits of the module doc from an aircraft's trim (airspeed, altitude), its
    rewards' altitude break, its load-factor band and the room its envelope leaves about trim
    pitch (deg; inf where it bounds no pitch)."""
    n_low, n_high = n_band_g
    if not (n_low < 1.0 < n_high):
        raise ValueError(f"shape limits: the load-factor band {n_band_g} must contain 1 g")
    q_band_deg_s = math.degrees(G_M_S2 * min(n_high - 1.0, 1.0 - n_low) / v_trim_m_s)
    return ShapeLimits(
        theta_max_deg=min(THETA_REF_LIMIT_DEG, THETA_SHARE * theta_room_deg),
        rate_max_deg_s=RATE_SHARE * q_band_deg_s,
        descent_max_m=DESCENT_SHARE * max(0.0, h_trim_m - h_break_m),
        v_trim_m_s=v_trim_m_s,
    )


def limits_of(env) -> ShapeLimits:
    """The shape limits of a pitch environment, read from its spec (limits, envelope) and its
    readout at reset (the trim)."""
    import jax

    state, _ = env.reset(jax.random.PRNGKey(0), env.params)
    trim = {k: float(np.asarray(v)) for k, v in env.physical(state, env.params).items()}
    limits = env.spec.limit_values()
    room = math.inf
    for b in env.spec.envelope:
        if b.key == "theta_deg":
            room = min(room, trim["theta_deg"] - b.low, b.high - trim["theta_deg"])
    return shape_limits(v_trim_m_s=trim["V_m_s"], h_trim_m=trim["h_m"],
                        h_break_m=limits["h_break_m"],
                        n_band_g=(limits["n_min_g"], limits["n_max_g"]), theta_room_deg=room)


@dataclass(frozen=True)
class Shape:
    """One shape (the module doc's table); times in s, amplitude deg (signed), rate deg/s.
    hold_s None: held to the end."""

    kind: str
    amplitude_deg: float
    start_s: float = 0.0
    rate_deg_s: float = 1.0
    hold_s: float | None = None
    period_s: float = 20.0
    pulse_s: float = 1.0

    def __post_init__(self):
        if self.kind not in KIND_CLASSES or self.kind == "levels":
            raise ValueError(f"shape kind must be one of {', '.join(KINDS[1:])}, got "
                             f"{self.kind!r}")
        for name in ("amplitude_deg", "start_s", "rate_deg_s", "period_s", "pulse_s"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"shape {self.kind}: {name} must be finite")
        for name in ("rate_deg_s", "period_s", "pulse_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"shape {self.kind}: {name} must be positive, got "
                                 f"{getattr(self, name)}")
        if self.start_s < 0 or (self.hold_s is not None and not self.hold_s >= 0):
            raise ValueError(f"shape {self.kind}: start_s and hold_s must be >= 0")

    @property
    def shape_class(self) -> str:
        return KIND_CLASSES[self.kind]

    def values(self, t_s: np.ndarray) -> np.ndarray:
        """theta_ref (deg) at times t_s."""
        t = np.asarray(t_s, float) - self.start_s
        a, hold = self.amplitude_deg, math.inf if self.hold_s is None else self.hold_s
        if self.kind == "hold":
            return np.full(t.shape, a)
        if self.kind == "step":
            return np.where((t >= 0) & (t < hold), a, 0.0)
        if self.kind == "ramp":
            rise = abs(a) / self.rate_deg_s
            up = np.clip(t / rise, 0.0, 1.0)
            down = np.clip((t - rise - hold) / rise, 0.0, 1.0) if math.isfinite(hold) else 0.0
            return a * (up - down)
        if self.kind == "sine":
            return np.where(t >= 0, a * np.sin(2 * np.pi * t / self.period_s), 0.0)
        out = np.zeros(t.shape)
        edge = 0.0
        for sign, length in PULSES[self.kind]:
            end = edge + length * self.pulse_s
            out = np.where((t >= edge) & (t < end), sign * a, out)
            edge = end
        return out


def within_limits(shape: Shape, limits: ShapeLimits) -> Shape:
    """The shape with its amplitude and rates inside `limits` (the module doc's rules, less
    the descent, which `fit_descent` applies to the sampled values)."""
    a = math.copysign(min(abs(shape.amplitude_deg), limits.theta_max_deg), shape.amplitude_deg)
    rate = min(shape.rate_deg_s, limits.rate_max_deg_s)
    period = max(shape.period_s, abs(a) * 2 * math.pi / limits.rate_max_deg_s)
    return replace(shape, amplitude_deg=a, rate_deg_s=rate, period_s=period)


def descent_m(values_deg: np.ndarray, grid_s: float, v_trim_m_s: float) -> float:
    """The largest height loss V * integral of theta_ref dt (zero-order hold), m, >= 0."""
    height = np.cumsum(np.deg2rad(values_deg[:-1])) * grid_s * v_trim_m_s
    return float(max(0.0, -height.min())) if height.size else 0.0


def fit_descent(values_deg: np.ndarray, grid_s: float, limits: ShapeLimits) -> np.ndarray:
    """values rounded to VALUE_DECIMALS, mirrored or scaled so that `descent_m` stays within
    limits.descent_max_m (a scaled profile is scaled a little further until its rounded
    values are within too)."""
    bound, v_trim = limits.descent_max_m, limits.v_trim_m_s

    def rounded(v):
        return np.round(v, VALUE_DECIMALS) + 0.0  # + 0.0: no -0

    down = descent_m(rounded(values_deg), grid_s, v_trim)
    if down <= bound:
        return rounded(values_deg)
    up = descent_m(rounded(-values_deg), grid_s, v_trim)
    if up <= bound:
        return rounded(-values_deg)
    best, loss = (values_deg, down) if down <= up else (-values_deg, up)
    scale = bound / loss
    for _ in range(100):
        fitted = rounded(best * scale)
        if descent_m(fitted, grid_s, v_trim) <= bound:
            return fitted
        scale *= 0.99
    return np.zeros_like(values_deg)


def sampled_profile(name: str, values_deg: np.ndarray, duration_s: float) -> ReferenceProfile:
    """A ReferenceProfile of values on the GRID_S grid: a breakpoint where the value changes
    and one at the end."""
    v = np.round(values_deg, VALUE_DECIMALS) + 0.0
    keep = np.concatenate([[True], v[1:] != v[:-1]])
    keep[-1] = False
    k = np.flatnonzero(keep)
    t = (*(float(round(i * GRID_S, 6)) for i in k), float(duration_s))
    return ReferenceProfile(name, t, (*map(float, v[k]), float(v[k[-1]])))


def grid(duration_s: float) -> np.ndarray:
    n = int(round(duration_s / GRID_S))
    if n < 1 or abs(n * GRID_S - duration_s) > 1e-9:
        raise ValueError(f"a shape's duration_s must be a positive multiple of {GRID_S:g} s, "
                         f"got {duration_s}")
    return np.arange(n + 1) * GRID_S


def shape_profile(shape: Shape, limits: ShapeLimits, *, name: str,
                  duration_s: float = 30.0) -> ReferenceProfile:
    """The profile of one shape inside `limits`."""
    values = within_limits(shape, limits).values(grid(duration_s))
    return sampled_profile(name, fit_descent(values, GRID_S, limits), duration_s)


@dataclass(frozen=True)
class ShapeFamily:
    """The training task "shapes": one random shape per profile (`random_shape_profile`),
    from generator seeds `first_seed .. first_seed + n_profiles - 1` (the evaluation seeds
    100000-199999 are refused), inside `limits` (None: the aircraft's own, `shape_limits`,
    filled in where the task is built). Ranges in deg, s and deg/s; each drawn uniformly."""

    n_profiles: int = 4096
    first_seed: int = 0
    duration_s: float = 30.0
    kinds: tuple[str, ...] = KINDS
    amplitude_range_deg: tuple[float, float] = (1.0, 5.0)
    start_range_s: tuple[float, float] = (0.0, 6.0)
    ramp_rate_range_deg_s: tuple[float, float] = (0.2, 1.6)
    hold_range_s: tuple[float, float] = (3.0, 12.0)
    sine_period_range_s: tuple[float, float] = (6.0, 30.0)
    pulse_range_s: tuple[float, float] = (0.5, 2.5)
    limits: ShapeLimits | None = None

    def __post_init__(self):
        check_training_seeds("shapes", self.first_seed, self.n_profiles)
        try:
            check_generator(**self.generator_kwargs())
        except ValueError as err:
            raise ValueError(f"shapes: {err}") from None

    def generator_kwargs(self) -> dict:
        return {k: getattr(self, k) for k in GENERATOR_KEYS}

    def profiles(self) -> tuple[ReferenceProfile, ...]:
        if self.limits is None:
            raise ProfileError(
                "reference 'shapes' draws within the aircraft's limits: build the task (its "
                "make_params fills them in) or give shapes.limits"
            )
        return _family_profiles(self)


GENERATOR_KEYS = ("duration_s", "kinds", "amplitude_range_deg", "start_range_s",
                  "ramp_rate_range_deg_s", "hold_range_s", "sine_period_range_s",
                  "pulse_range_s")
GENERATOR_DEFAULTS = {f.name: f.default for f in fields(ShapeFamily) if f.name in GENERATOR_KEYS}


def check_generator(*, duration_s, kinds, amplitude_range_deg, start_range_s,
                    ramp_rate_range_deg_s, hold_range_s, sine_period_range_s,
                    pulse_range_s) -> None:
    """ValueError naming the setting the generator cannot use."""
    grid(duration_s)
    if not kinds or any(k not in KIND_CLASSES for k in kinds) or len(set(kinds)) < len(kinds):
        raise ValueError(f"kinds must be distinct names among {', '.join(KINDS)}, got "
                         f"{list(kinds)}")
    ranges = {"amplitude_range_deg": amplitude_range_deg, "start_range_s": start_range_s,
              "ramp_rate_range_deg_s": ramp_rate_range_deg_s, "hold_range_s": hold_range_s,
              "sine_period_range_s": sine_period_range_s, "pulse_range_s": pulse_range_s}
    for name, (lo, hi) in ranges.items():
        positive = name != "start_range_s"
        if not (math.isfinite(lo) and math.isfinite(hi) and (lo > 0 if positive else lo >= 0)
                and lo <= hi):
            raise ValueError(f"{name} must be an ordered range of finite numbers "
                             f"{'> 0' if positive else '>= 0'}, got {[lo, hi]}")
    if start_range_s[1] >= duration_s:
        raise ValueError(f"start_range_s must end before duration_s ({duration_s:g} s)")
    if amplitude_range_deg[1] > THETA_REF_LIMIT_DEG:
        raise ValueError(f"amplitude_range_deg must stay within {THETA_REF_LIMIT_DEG:g} deg")


def _round(x: float, step: float) -> float:
    return float(round(round(x / step) * step, 6))


def random_shape(seed: int, *, kinds, amplitude_range_deg, start_range_s,
                 ramp_rate_range_deg_s, hold_range_s, sine_period_range_s, pulse_range_s,
                 **_) -> Shape | str:
    """The shape of a seed (before limits), or "levels"; every parameter is drawn, in a fixed
    order, whatever the kind, so a seed's draw does not depend on the kind's parameters.
    Times on the 0.05 s grid, amplitudes to 0.01 deg, rates to 0.01 deg/s."""
    rng = np.random.default_rng(seed)
    kind = kinds[int(rng.integers(len(kinds)))]
    sign = 1.0 if rng.uniform() < 0.5 else -1.0
    a = sign * round(float(rng.uniform(*amplitude_range_deg)), 2)
    start = _round(rng.uniform(*start_range_s), GRID_S)
    rate = round(float(rng.uniform(*ramp_rate_range_deg_s)), 2)
    hold = _round(rng.uniform(*hold_range_s), GRID_S)
    period = _round(rng.uniform(*sine_period_range_s), GRID_S)
    pulse = _round(rng.uniform(*pulse_range_s), GRID_S)
    if kind == "levels":
        return kind
    held = hold if kind in ("step", "ramp") else None
    return Shape(kind, a, start_s=start, rate_deg_s=max(rate, 0.01), hold_s=held,
                 period_s=max(period, GRID_S), pulse_s=max(pulse, GRID_S))


def random_shape_profile(seed: int, limits: ShapeLimits, *, name: str | None = None,
                         **generator) -> tuple[ReferenceProfile, str]:
    """(profile, class) of a seed inside `limits`; `generator`: ShapeFamily's generator
    settings (GENERATOR_KEYS). "levels": `random_profile` with 2 to 7 levels within the
    largest amplitude, at least 2 s apart (the training family's), inside the limits."""
    generator = {**GENERATOR_DEFAULTS, **generator}
    duration = generator["duration_s"]
    drawn = random_shape(seed, **generator)
    if drawn == "levels":
        top = min(generator["amplitude_range_deg"][1], limits.theta_max_deg)
        levels = random_profile(seed, duration_s=duration, n_segments=(2, 7),
                                theta_ref_range_deg=(-top, top), min_segment_s=2.0)
        values = levels.at(grid(duration))
        name = name or f"levels-{seed}"
        return sampled_profile(name, fit_descent(values, GRID_S, limits), duration), "steps"
    assert isinstance(drawn, Shape)
    name = name or f"{drawn.kind}-{seed}"
    return shape_profile(drawn, limits, name=name, duration_s=duration), drawn.shape_class


@functools.lru_cache(maxsize=4)
def _family_profiles(family: ShapeFamily) -> tuple[ReferenceProfile, ...]:
    kwargs = family.generator_kwargs()
    return tuple(
        random_shape_profile(seed, family.limits, **kwargs)[0]
        for seed in range(family.first_seed, family.first_seed + family.n_profiles)
    )


def resolve(reference, family: ReferenceFamily | None = None,
            shapes: ShapeFamily | None = None) -> tuple[ReferenceProfile, ...]:
    """`references.resolve_profiles`, and "shapes": the profiles of `shapes` (its limits
    set)."""
    if isinstance(reference, str) and reference == SHAPES:
        return (shapes or ShapeFamily()).profiles()
    return resolve_profiles(reference, family)


def for_task(shapes: ShapeFamily, reward, trim_v_h_theta, envelope) -> ShapeFamily:
    """`shapes` inside an aircraft's limits where it has none of its own: from its trim
    (airspeed m/s, altitude m, pitch rad), its rewards (`RewardConfig`: the load-factor band,
    the altitude break) and its envelope (`spec.Bound`s; a "theta_deg" bound limits pitch)."""
    if shapes.limits is not None:
        return shapes
    v, h, theta_rad = (float(x) for x in np.asarray(trim_v_h_theta))
    theta_deg = math.degrees(theta_rad)
    room = min((min(theta_deg - b.low, b.high - theta_deg) for b in envelope
                if b.key == "theta_deg"), default=math.inf)
    return replace(shapes, limits=shape_limits(
        v_trim_m_s=v, h_trim_m=h, h_break_m=reward.h_break_m,
        n_band_g=(reward.n_min_g, reward.n_max_g), theta_room_deg=room))


def training_profiles(config, env=None) -> tuple[ReferenceProfile, ...]:
    """The profiles a pitch task configuration's `reference` names (with its `family` and
    its `shapes`); "shapes" without limits of its own draws within the limits of `env`, the
    task's aircraft (`limits_of`), which it then needs."""
    shapes = getattr(config, "shapes", None)
    if config.reference == SHAPES and (shapes is None or shapes.limits is None):
        if env is None:
            raise ProfileError("reference 'shapes' draws within the aircraft's limits: give "
                               "its environment")
        shapes = replace(shapes or ShapeFamily(), limits=limits_of(env))
    return resolve(config.reference, getattr(config, "family", None), shapes)
