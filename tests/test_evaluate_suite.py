"""Evaluation suites (xrlflight.flights.suites) and `xrlflight evaluate --suite`."""

import json

import pytest

from xrlflight.cli import main
from xrlflight.envs.references import EVALUATION_SEEDS, random_profile
from xrlflight.flights.suites import (
    SuiteError,
    builtin_suites,
    load_suite,
    parse_suite,
    suite_summary,
)


def test_the_pitch_family_suite_loads():
    assert "pitch-family" in builtin_suites()
    suite = load_suite("pitch-family")
    names = [p.name for p in suite.profiles]
    assert len(names) >= 22 and names[:2] == ["scenario-1", "scenario-2"]
    seeds = [int(n.split("-")[1]) for n in names[2:]]
    assert len(seeds) >= 20 and all(s in EVALUATION_SEEDS for s in seeds)
    # the generator with the file's parameters, reproducibly
    assert suite.profiles[2] == random_profile(
        seeds[0], duration_s=30.0, n_segments=(2, 7), theta_ref_range_deg=(-5.0, 5.0),
        min_segment_s=3.0,
    )


GOOD = 'name = "s"\nprofiles = ["scenario-1"]\n'


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("name = \n", "not valid TOML"),
        ('profiles = ["scenario-1"]\n', "'name'"),
        (GOOD + "colour = 1\n", "unknown key 'colour'"),
        ('name = "s"\nprofiles = "scenario-1"\n', "'profiles' must be a list"),
        ('name = "s"\nprofiles = ["nowhere"]\n', r"'profiles\[0\]'.*unknown reference"),
        (GOOD + "[random]\nfirst_seed = \"a\"\nlast_seed = 2\n", "'random.first_seed'"),
        (GOOD + "[random]\nfirst_seed = 5\nlast_seed = 2\n", "'random.last_seed'"),
        (GOOD + "[random]\nfirst_seed = 1\nlast_seed = 2\nseeds = 3\n", "'random.seeds'"),
        (GOOD + "[random]\nfirst_seed = 1\nlast_seed = 2\nn_segments = [2]\n",
         "'random.n_segments'"),
        (GOOD + "[random]\nfirst_seed = 1\nlast_seed = 2\ntheta_ref_range_deg = [-40, 5]\n",
         "'random'.*theta_ref_range_deg"),
        ('name = "s"\nprofiles = ["scenario-1", "scenario-1"]\n', "listed twice"),
        ('name = "s"\n', "no profiles"),
    ],
)
def test_malformed_suites_name_the_key(text, match):
    with pytest.raises(SuiteError, match=match):
        parse_suite(text, source="bad.toml")


def test_unknown_suite_names_the_known_ones(tmp_path):
    with pytest.raises(SuiteError, match="unknown suite 'nope'.*pitch-family"):
        load_suite("nope")
    with pytest.raises(SuiteError, match="not a regular file"):
        load_suite(tmp_path)
    path = tmp_path / "mine.toml"
    path.write_text(GOOD + "[random]\nfirst_seed = 100000\nlast_seed = 100001\n")
    assert [p.name for p in load_suite(path).profiles] == [
        "scenario-1", "random-100000", "random-100001",
    ]


def test_suite_summary_means_and_worst_in_each_direction():
    rows = [
        {"theta_error_mean_deg": 1.0, "theta_nmae": 0.1, "theta_error_max_deg": 2.0,
         "load_factor_outside_share": 0.0, "altitude_min_m": 1950.0, "outside_envelope": False},
        {"theta_error_mean_deg": 3.0, "theta_nmae": 0.5, "theta_error_max_deg": 4.0,
         "load_factor_outside_share": 0.2, "altitude_min_m": 1850.0, "outside_envelope": True},
    ]
    s = suite_summary(rows)
    assert s["profiles"] == 2 and s["outside_envelope_count"] == 1
    assert s["mean"]["theta_error_mean_deg"] == 2.0 and s["worst"]["theta_error_mean_deg"] == 3.0
    assert s["mean"]["theta_nmae"] == pytest.approx(0.3) and s["worst"]["theta_nmae"] == 0.5
    assert s["worst"]["load_factor_outside_share"] == 0.2
    assert s["mean"]["altitude_min_m"] == 1900.0 and s["worst"]["altitude_min_m"] == 1850.0


def test_evaluate_suite_prints_one_row_per_profile_and_a_summary(capsys):
    assert main(["evaluate", "--suite", "pitch-family"]) == 0
    out = capsys.readouterr().out
    names = [p.name for p in load_suite("pitch-family").profiles]
    lines = out.splitlines()
    for name in names:
        assert sum(line.startswith(name + " ") for line in lines) == 1, name
    assert any(line.startswith("mean ") for line in lines)
    assert any(line.startswith("worst ") for line in lines)
    assert f"of {len(names)} profiles" in lines[-1]


def test_evaluate_suite_json_has_everything(capsys):
    assert main(["evaluate", "--suite", "pitch-family", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["suite"] == "pitch-family"
    rows = data["profiles"]
    assert len(rows) == len(load_suite("pitch-family").profiles)
    assert rows[0]["name"] == "scenario-1"
    assert {"theta_nmae", "steps", "time_outside_limits_s", "outside_envelope"} <= set(rows[0])
    assert data["summary"] == suite_summary(rows)
    # the suite's scenario-1 row is the same flight as --reference scenario-1
    assert main(["evaluate", "--reference", "scenario-1", "--json"]) == 0
    single = json.loads(capsys.readouterr().out)
    # each output names the aircraft flown
    assert single.pop("aircraft") == data["aircraft"] == "Cessna Citation 500 (linear " \
        "longitudinal model)"
    assert {k: v for k, v in rows[0].items() if k != "name"} == single


@pytest.mark.parametrize("suite", ["nope", "{tmp}/bad.toml", "{tmp}/missing.toml"])
def test_bad_suites_exit_2_with_a_message(suite, tmp_path, capsys):
    (tmp_path / "bad.toml").write_text("name = \n")
    assert main(["evaluate", "--suite", suite.format(tmp=tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "xrlflight evaluate: error:" in err and "suite" in err


@pytest.mark.parametrize("command", ["evaluate", "verify"])
def test_suite_and_reference_are_exclusive(command, capsys):
    assert main([command, "--suite", "pitch-family", "--reference", "scenario-2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"xrlflight {command}: error: ") and err.count("\n") == 1, err
    assert "not allowed with" in err
