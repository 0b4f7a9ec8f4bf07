"""Reference shapes (xrlflight.envs.shapes): their definitions, the limits about an aircraft's
trim, the training family "shapes" and the shipped `shapes` suite."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xrlflight.envs import registry
from xrlflight.envs import shapes as sh
from xrlflight.envs.citation import CitationConfig
from xrlflight.envs.references import EVALUATION_SEEDS
from xrlflight.flights.suites import SuiteError, load_suite, parse_suite, suite_summary

CITATION = sh.ShapeLimits(theta_max_deg=10.0, rate_max_deg_s=1.68, descent_max_m=68.0,
                          v_trim_m_s=90.0)
PITCH_ENVS = ("citation", "jsbsim-linear", "jsbsim", "c172p-linear", "c172p")


def test_each_kind_is_its_definition():
    t = np.array([0.0, 1.0, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
    assert list(sh.Shape("hold", 4.0).values(t)) == [4.0] * t.size
    step = sh.Shape("step", -3.0, start_s=2.0, hold_s=3.0).values(t)
    assert list(step) == [0, 0, -3, -3, -3, -3, 0, 0, 0, 0, 0]
    ramp = sh.Shape("ramp", 2.0, start_s=1.0, rate_deg_s=1.0, hold_s=2.0).values(t)
    assert list(ramp) == pytest.approx([0, 0, 1, 1.5, 2, 2, 2, 1, 0, 0, 0])
    sine = sh.Shape("sine", 2.0, start_s=1.0, period_s=4.0).values(t)
    assert sine == pytest.approx([0, 0, 2, 2 * math.sin(math.pi * 0.75), 0, -2, 0, 2, 0, -2, 0],
                                 abs=1e-12)
    doublet = sh.Shape("doublet", 1.5, start_s=1.0, pulse_s=1.0).values(t)
    assert list(doublet) == [0, 1.5, -1.5, -1.5, 0, 0, 0, 0, 0, 0, 0]
    u = sh.Shape("3211", 1.0, start_s=1.0, pulse_s=1.0).values(t)
    assert list(u) == [0, 1, 1, 1, 1, -1, -1, 1, -1, 0, 0]
    assert [sh.Shape(k, 1.0).shape_class for k in ("step", "ramp", "sine", "3211")] == [
        "steps", "ramps", "sinusoids", "manoeuvres"]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"kind": "square", "amplitude_deg": 1.0}, "kind"),
    ({"kind": "levels", "amplitude_deg": 1.0}, "kind"),
    ({"kind": "sine", "amplitude_deg": 1.0, "period_s": 0.0}, "period_s"),
    ({"kind": "ramp", "amplitude_deg": math.nan}, "amplitude_deg"),
    ({"kind": "step", "amplitude_deg": 1.0, "start_s": -1.0}, "start_s"),
])
def test_bad_shapes_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sh.Shape(**kwargs)


def test_the_citation_limits_from_its_trim_band_floor_and_envelope():
    env = registry.make_env("citation", CitationConfig())
    limits = sh.limits_of(env)
    # 0.9 of the pitch rate g (1.3 - 1) / V at 90 m/s, in deg/s; 2/3 of 15 deg; 0.8 of 85 m
    assert limits.rate_max_deg_s == pytest.approx(0.9 * math.degrees(9.80665 * 0.3 / 90.0))
    assert limits.theta_max_deg == pytest.approx(10.0, abs=1e-6)
    assert limits.descent_max_m == pytest.approx(0.8 * (2000.0 - 1915.0))
    # the task's own computation (at make_params) agrees
    task = sh.for_task(sh.ShapeFamily(), CitationConfig().reward,
                       np.asarray(env.params.y_trim)[[1, 4, 3]], env.spec.envelope)
    assert task.limits.rate_max_deg_s == pytest.approx(limits.rate_max_deg_s)
    assert task.limits.descent_max_m == pytest.approx(limits.descent_max_m)
    with pytest.raises(ValueError, match="load-factor band"):
        sh.shape_limits(v_trim_m_s=90.0, h_trim_m=2000.0, h_break_m=1915.0, n_band_g=(1.1, 1.3),
                        theta_room_deg=15.0)


def profile_problems(profile, shape_class, limits):
    """What a profile asks beyond an aircraft's limits (rates only of ramps and sinusoids)."""
    v = profile.at(sh.grid(profile.duration_s))
    out = []
    if np.max(np.abs(v)) > limits.theta_max_deg + 1e-3:
        out.append(f"|theta_ref| {np.max(np.abs(v)):.3f}")
    if sh.descent_m(v, sh.GRID_S, limits.v_trim_m_s) > limits.descent_max_m + 1e-6:
        out.append(f"descent {sh.descent_m(v, sh.GRID_S, limits.v_trim_m_s):.1f} m")
    rate = np.max(np.abs(np.diff(v))) / sh.GRID_S
    if shape_class in ("ramps", "sinusoids") and rate > limits.rate_max_deg_s + 0.021:
        out.append(f"rate {rate:.3f} deg/s")  # 0.021: the 0.001 deg rounding over 0.05 s
    return out


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 99_999), theta=st.floats(0.5, 15.0), rate=st.floats(0.1, 5.0),
       descent=st.floats(0.0, 200.0), v=st.floats(30.0, 250.0))
def test_a_random_shape_stays_within_any_limits(seed, theta, rate, descent, v):
    limits = sh.ShapeLimits(theta, rate, descent, v)
    profile, shape_class = sh.random_shape_profile(seed, limits)
    assert profile_problems(profile, shape_class, limits) == []
    assert profile.duration_s == 30.0 and shape_class in sh.CLASSES
    again = sh.random_shape_profile(seed, limits)  # reproducible from its seed
    assert again == (profile, shape_class)


def test_a_descent_is_mirrored_then_scaled():
    down = np.full(601, -3.0)  # 3 deg nose-down for 30 s: about 141 m at 90 m/s
    assert sh.descent_m(down, 0.05, 90.0) == pytest.approx(90 * math.radians(3.0) * 30.0)
    assert list(sh.fit_descent(down, 0.05, CITATION)) == [3.0] * 601  # mirrored
    both = np.concatenate([np.full(300, 6.0), np.full(301, -6.0)])  # either way down
    fitted = sh.fit_descent(both, 0.05, CITATION)
    assert sh.descent_m(fitted, 0.05, 90.0) <= CITATION.descent_max_m
    assert np.allclose(fitted / both, fitted[0] / both[0])  # one scale for all


def test_a_sinusoid_too_fast_is_slowed_a_ramp_capped():
    fast = sh.within_limits(sh.Shape("sine", 5.0, period_s=5.0), CITATION)
    assert fast.period_s == pytest.approx(5.0 * 2 * math.pi / 1.68)
    assert sh.within_limits(sh.Shape("ramp", 5.0, rate_deg_s=3.0), CITATION).rate_deg_s == 1.68
    assert sh.within_limits(sh.Shape("hold", -12.0), CITATION).amplitude_deg == -10.0


def test_the_training_family_is_reproducible_and_never_draws_evaluation_seeds():
    family = sh.ShapeFamily(n_profiles=64, first_seed=7, limits=CITATION)
    profiles = family.profiles()
    assert len(profiles) == 64 and profiles == dataclasses.replace(family).profiles()
    assert {p.name.rsplit("-", 1)[0] for p in profiles} == set(sh.KINDS)
    with pytest.raises(ValueError, match="evaluation seeds"):
        sh.ShapeFamily(first_seed=EVALUATION_SEEDS[0] - 10)
    with pytest.raises(ValueError, match="kinds"):
        sh.ShapeFamily(kinds=("sine", "square"))
    with pytest.raises(ValueError, match="amplitude_range_deg"):
        sh.ShapeFamily(amplitude_range_deg=(3.0, 1.0))
    with pytest.raises(ValueError, match="aircraft's limits"):
        sh.ShapeFamily().profiles()


def test_the_task_trains_on_shapes_by_name_and_its_default_is_unchanged():
    family = sh.ShapeFamily(n_profiles=16)
    env = registry.make_env("citation", CitationConfig(reference="shapes", shapes=family))
    limits = sh.limits_of(env)
    expected = dataclasses.replace(family, limits=limits).profiles()
    refs = np.stack([np.deg2rad(p.sample(0.05, 600)) for p in expected])
    assert np.allclose(np.asarray(env.params.theta_ref_rad), refs, atol=1e-7)
    assert CitationConfig().reference == "training"  # shipped agents' defaults stay
    assert CitationConfig().shapes == sh.ShapeFamily()


def test_the_shapes_suite_has_every_class_and_fits_every_pitch_aircraft():
    suite = load_suite("shapes")
    assert len(suite.classes) == len(suite.profiles)
    counts = {c: suite.classes.count(c) for c in sh.CLASSES}
    assert all(n >= 8 for n in counts.values()), counts
    names = [p.name for p in suite.profiles]
    assert {"sine-5deg-20s", "ramp-0.5deg-s", "hold-4deg", "3211-2deg-1s"} <= set(names)
    seeds = [int(n.rsplit("-", 1)[1]) for n in names if n.rsplit("-", 1)[1].isdigit()
             and int(n.rsplit("-", 1)[1]) > 1000]
    assert len(seeds) == 32 and all(s in EVALUATION_SEEDS for s in seeds)
    for name in PITCH_ENVS:
        limits = sh.limits_of(registry.make_env(name, registry.default_config(name)))
        for profile, shape_class in zip(suite.profiles, suite.classes, strict=True):
            assert profile_problems(profile, shape_class, limits) == [], (name, profile.name)
    assert load_suite("pitch-family").classes == ()


LIMITS = "[shape_limits]\ntheta_max_deg = 10.0\nrate_max_deg_s = 1.68\ndescent_max_m = 68.0\n" \
         "v_trim_m_s = 90.0\n"
SHAPE = '[[shape]]\nname = "s1"\nkind = "sine"\namplitude_deg = 2.0\n'


@pytest.mark.parametrize(("text", "match"), [
    (SHAPE, r"\[shape_limits\]"),
    (LIMITS, "without"),
    (LIMITS + SHAPE.replace("sine", "square"), r"'shape\[0\]'.*kind"),
    (LIMITS + SHAPE + "colour = 1\n", r"unknown key 'shape\[0\].colour'"),
    (LIMITS + SHAPE + "period_s = \"x\"\n", r"'shape\[0\].period_s' must be a finite number"),
    (LIMITS.replace("v_trim_m_s = 90.0\n", "") + SHAPE, "v_trim_m_s"),
    (LIMITS + "[[shapes]]\nfirst_seed = 5\nlast_seed = 6\n", "evaluation seeds"),
    (LIMITS + "[[shapes]]\nfirst_seed = 100000\nlast_seed = 100001\nkinds = [\"x\"]\n",
     r"'shapes\[0\]'.*kinds"),
    ('profiles = ["shapes"]\n', "training profiles"),
])
def test_malformed_shape_tables_name_the_key(text, match):
    with pytest.raises(SuiteError, match=match):
        parse_suite('name = "s"\n' + text, source="bad.toml")


def test_the_summary_groups_by_class_in_the_classes_order():
    rows = [{"class": "sinusoids", "theta_error_mean_deg": 1.0},
            {"class": "steps", "theta_error_mean_deg": 3.0},
            {"class": "steps", "theta_error_mean_deg": 1.0}]
    s = suite_summary(rows)
    assert list(s["by_class"]) == ["steps", "sinusoids"]
    assert s["by_class"]["steps"]["mean"]["theta_error_mean_deg"] == 2.0
    assert s["by_class"]["steps"]["profiles"] == 2
    assert "by_class" not in suite_summary([{"theta_error_mean_deg": 1.0}])


def test_the_training_profiles_of_a_shapes_task_for_tuning_and_verification():
    from xrlflight.controllers.pid_tuning import training_envs

    cfg = CitationConfig(reference="shapes", shapes=sh.ShapeFamily(n_profiles=8))
    env = registry.make_env("citation", cfg)
    profiles = sh.training_profiles(cfg, env)
    assert profiles == dataclasses.replace(cfg.shapes, limits=sh.limits_of(env)).profiles()
    with pytest.raises(ValueError, match="give its environment"):
        sh.training_profiles(cfg)
    assert sh.training_profiles(CitationConfig(reference="family")) == \
        CitationConfig().family.profiles()
    envs, names = training_envs("citation", cfg, 2)
    assert list(names) == [p.name for p in profiles[:2]]
