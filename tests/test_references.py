"""Reference profiles: the file format, the loader's errors, the scenarios, the generator."""

import numpy as np
import pytest

from xrlflight.envs.references import (
    ProfileError,
    ReferenceProfile,
    builtin_profile,
    load_profile,
    parse_profile,
    random_profile,
    resolve_profiles,
)


def test_scenarios_as_spec():
    s1 = builtin_profile("scenario-1")
    t = np.array([0.0, 14.95, 15.0, 22.95, 23.0, 29.95, 30.0])
    np.testing.assert_array_equal(s1.at(t), [-3.5, -3.5, 2, 2, 0, 0, 0])
    s2 = builtin_profile("scenario-2")
    np.testing.assert_array_equal(s2.at([0, 15, 25.95, 26, 30]), [-3.5, -3.5, -3.5, 2, 2])
    # Identical until 15 s.
    tt = np.arange(0, 15, 0.05)
    np.testing.assert_array_equal(s1.at(tt), s2.at(tt))


def test_sample_breakpoint_on_grid_and_length():
    s1 = builtin_profile("scenario-1")
    r = s1.sample(0.05, 600)
    assert r.shape == (601,)
    assert r[299] == -3.5 and r[300] == 2.0  # t = 15.00 s is step 300
    assert r[459] == 2.0 and r[460] == 0.0


def test_roundtrip(tmp_path):
    p = random_profile(3)
    path = p.save(tmp_path / "p.csv")
    q = load_profile(path)
    assert q.t_s == pytest.approx(p.t_s) and q.theta_ref_deg == pytest.approx(p.theta_ref_deg)
    assert q.name == p.name


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty profile"),
        ("time,theta\n0,1\n30,1\n", "line 1: header must be"),
        ("t_s,theta_ref_deg\n0,1\n10,abc\n", "line 3: field 'theta_ref_deg' is not a number"),
        ("t_s,theta_ref_deg\n0,1\n10\n", "line 3: expected 2 fields"),
        ("t_s,theta_ref_deg\n0,1\n10,2\n5,3\n", "line 4: t_s must strictly increase"),
        ("t_s,theta_ref_deg\n1,1\n10,2\n", "line 2: the first breakpoint must be at t_s = 0"),
        ("t_s,theta_ref_deg\n0,1\n10,inf\n", "line 3: field 'theta_ref_deg' is not finite"),
        ("t_s,theta_ref_deg\n", "no breakpoints"),
        ("t_s,theta_ref_deg\n0,1\n", "at least two breakpoints"),
    ],
)
def test_malformed_profiles_name_the_line(text, match):
    with pytest.raises(ProfileError, match=match):
        parse_profile(text, source="bad.csv")


def test_comments_and_name():
    p = parse_profile("# name: mine\n# a comment\n\nt_s,theta_ref_deg\n0,1\n30,1\n")
    assert p.name == "mine" and p.duration_s == 30


def test_short_profile_is_rejected_for_the_episode():
    p = ReferenceProfile("short", (0.0, 20.0), (1.0, 1.0))
    with pytest.raises(ProfileError, match="shorter than the episode"):
        p.sample(0.05, 600)


def test_resolve():
    assert [p.name for p in resolve_profiles("training")] == ["scenario-1", "scenario-2"]
    assert resolve_profiles("scenario-2")[0].name == "scenario-2"
    with pytest.raises(ProfileError, match="unknown reference 'scenario-3'"):
        resolve_profiles("scenario-3")
    with pytest.raises(ProfileError, match="not found"):
        resolve_profiles("nope.csv")


def test_random_profile_reproducible_and_valid():
    a, b, c = random_profile(7), random_profile(7), random_profile(8)
    assert a == b and a != c
    for seed in range(50):
        p = random_profile(seed)
        assert p.duration_s == 30.0
        assert np.all(np.diff(p.t_s) >= 3.0 - 1e-9)
        assert np.all(np.abs(p.theta_ref_deg) <= 5.0)
        p.sample(0.05, 600)
