"""`xrlflight evaluate --suite` on a suite with classes of shapes: the class of each row, the
figures per class, agent beside PID."""

import json

from xrlflight.cli import main

SUITE = """name = "two-shapes"
[shape_limits]
theta_max_deg = 10.0
rate_max_deg_s = 1.68
descent_max_m = 68.0
v_trim_m_s = 90.0
[[shape]]
name = "ramp-1"
kind = "ramp"
amplitude_deg = 2.0
rate_deg_s = 1.0
start_s = 2.0
hold_s = 5.0
[[shape]]
name = "doublet-1"
kind = "doublet"
amplitude_deg = 2.0
start_s = 2.0
"""


def test_evaluate_a_suite_of_shapes_groups_by_class(tmp_path, capsys):
    path = tmp_path / "two.toml"
    path.write_text(SUITE)
    assert main(["evaluate", "--agent", "autopilot", "--suite", str(path), "--controller",
                 "both", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [(r["name"], r["class"]) for r in data["profiles"]] == [
        ("ramp-1", "ramps"), ("doublet-1", "manoeuvres")]
    for summary in (data["summary"], data["pid"]["summary"]):
        by_class = summary["by_class"]
        assert list(by_class) == ["ramps", "manoeuvres"]
        assert by_class["ramps"]["profiles"] == 1
        for key in ("theta_error_mean_deg", "theta_nmae", "control_activity_deg_s",
                    "control_second_difference_deg_s2", "control_smoothness"):
            assert by_class["ramps"]["mean"][key] is not None
    ramp = data["profiles"][0]
    assert by_class is data["pid"]["summary"]["by_class"]
    assert data["summary"]["by_class"]["ramps"]["mean"]["theta_nmae"] == ramp["theta_nmae"]
    assert ramp["steps"] == []  # a ramp has no steps
    assert main(["evaluate", "--agent", "autopilot", "--suite", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(line.startswith("mean ramps (1) ") for line in lines)
    assert any(line.startswith("worst manoeuvres (1) ") for line in lines)
    assert "act deg/s" in lines[1] and "nMAE" in lines[1]
