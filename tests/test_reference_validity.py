"""Reference profiles stay inside the linear model's validity: range, plain numbers, file size."""

import time

import numpy as np
import pytest

from xrlflight.cli import main
from xrlflight.envs.references import (
    MAX_PROFILE_BYTES,
    THETA_REF_LIMIT_DEG,
    ProfileError,
    ReferenceProfile,
    builtin_profile,
    load_profile,
    parse_profile,
    random_profile,
)

HEAD = "t_s,theta_ref_deg\n"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        # outside the validity range, both signs, and absurdly far
        (HEAD + "0,80\n30,0\n", r"line 2: theta_ref_deg = 80 is outside the validity range"),
        (HEAD + "0,0\n30,-80\n", r"line 3: theta_ref_deg = -80 is outside"),
        (HEAD + "0,1e30\n30,0\n", r"line 2: theta_ref_deg = 1e\+30 is outside"),
        (HEAD + "0,0\n10,15.01\n30,0\n", r"line 3: theta_ref_deg = 15.01 is outside"),
        (HEAD + "0,0\n10,1E3\n30,0\n", r"line 3: theta_ref_deg = 1000 is outside"),
        # numbers Python's float() reads but a profile file must not hold
        (HEAD + "0,1_000\n30,0\n", r"line 2: field 'theta_ref_deg' is not a plain decimal number"),
        (HEAD + "0,0\n1_0,1\n30,0\n", r"line 3: field 't_s' is not a plain decimal number: '1_0'"),
        (HEAD + "0,١\n30,0\n", r"line 2: field 'theta_ref_deg' is not a plain decimal number"),
        (HEAD + "0,0\n30,infinity\n", r"line 3: field 'theta_ref_deg' is not finite: 'infinity'"),
        (HEAD + "0,nan\n30,0\n", r"line 2: field 'theta_ref_deg' is not finite: 'nan'"),
        (HEAD + "0,-inf\n30,0\n", r"line 2: field 'theta_ref_deg' is not finite"),
        (HEAD + "0,0\n30,1e999\n", r"line 3: field 'theta_ref_deg' is not finite"),
        (HEAD + "0,0x10\n30,0\n", r"line 2: field 'theta_ref_deg' is not a number: '0x10'"),
        (HEAD + "0,0\nnan,1\n30,0\n", r"line 3: field 't_s' is not finite"),
    ],
)
def test_bad_profiles_name_file_line_and_value(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ProfileError, match=match) as err:
        load_profile(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("value", ["-3.5", "+2", ".5", "5.", "0", "-0", "1e-05", "15", "-15"])
def test_plain_numbers_in_range_are_read(value):
    p = parse_profile(HEAD + f"0,{value}\n30,{value}\n")
    assert p.theta_ref_deg[0] == float(value)


def test_written_profiles_read_back():
    """Whatever to_csv writes (here a tiny level, written in exponent form) is read back."""
    p = ReferenceProfile("tiny", (0.0, 30.0), (1e-5, -THETA_REF_LIMIT_DEG))
    assert "1e-05" in p.to_csv()
    assert parse_profile(p.to_csv()).theta_ref_deg == p.theta_ref_deg


def test_profile_built_in_code_is_checked_too():
    with pytest.raises(ProfileError, match=r"breakpoint 2 \(t_s = 10\): theta_ref_deg = 20"):
        ReferenceProfile("steep", (0.0, 10.0, 30.0), (0.0, 20.0, 0.0))


def test_oversized_file_is_refused_before_it_is_read(tmp_path):
    huge = tmp_path / "huge.csv"
    with huge.open("wb") as f:
        f.truncate(4 * 10**9)  # sparse: reading it whole would take seconds and 4 GB
    t0 = time.perf_counter()
    with pytest.raises(ProfileError, match=r"huge.csv is larger than the limit of 1000000 bytes"):
        load_profile(huge)
    assert time.perf_counter() - t0 < 1.0


def test_size_limit_is_inclusive(tmp_path):
    body = HEAD + "0,1\n30,1\n"
    pad = "#" * (MAX_PROFILE_BYTES - len(body) - 1) + "\n"
    at_limit = tmp_path / "at.csv"
    at_limit.write_text(pad + body)
    assert at_limit.stat().st_size == MAX_PROFILE_BYTES
    assert load_profile(at_limit).theta_ref_deg == (1.0, 1.0)
    over = tmp_path / "over.csv"
    over.write_text("#" + pad + body)
    with pytest.raises(ProfileError, match="larger than the limit"):
        load_profile(over)
    with pytest.raises(ProfileError, match="over the limit"):
        parse_profile("#" + pad + body)


def test_not_text_and_not_a_file(tmp_path):
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"t_s,theta_ref_deg\n0,\xff\n")
    with pytest.raises(ProfileError, match="bin.csv is not UTF-8 text"):
        load_profile(binary)
    folder = tmp_path / "folder.csv"
    folder.mkdir()
    with pytest.raises(ProfileError, match="is not a regular file"):
        load_profile(folder)


def test_builtin_scenarios_and_generator_stay_valid():
    for name in ("scenario-1", "scenario-2"):
        assert np.max(np.abs(builtin_profile(name).theta_ref_deg)) <= 5.0
    for seed in range(200):
        p = random_profile(seed)
        assert np.max(np.abs(p.theta_ref_deg)) <= 5.0
    wide = random_profile(0, theta_ref_range_deg=(-THETA_REF_LIMIT_DEG, THETA_REF_LIMIT_DEG))
    assert np.max(np.abs(wide.theta_ref_deg)) <= THETA_REF_LIMIT_DEG
    with pytest.raises(ValueError, match="within \\[-15, 15\\] deg"):
        random_profile(0, theta_ref_range_deg=(-20.0, 5.0))


def test_cli_names_the_file_and_line(tmp_path, capsys):
    path = tmp_path / "steep.csv"
    path.write_text(HEAD + "0,0\n10,80\n30,0\n")
    assert main(["evaluate", "--reference", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("xrlflight evaluate: error: ")
    assert f"{path}, line 3: theta_ref_deg = 80 is outside the validity range" in err
