import json

from xrlflight.cli import main


def test_model_json(capsys, tmp_path):
    assert main(["model", "--json", "--out", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    modes = {m["name"]: m for m in data["modes"]}
    sp, ph = modes["short period"], modes["phugoid"]
    assert round(sp["natural_frequency_rad_s"], 3) == 3.278
    assert round(sp["damping_ratio"], 3) == 0.526
    assert round(ph["period_s"], 1) == 43.0 and round(ph["damping_ratio"], 3) == 0.053
    for m in (sp, ph):
        assert set(m) == {
            "name",
            "eigenvalue",
            "natural_frequency_rad_s",
            "damping_ratio",
            "period_s",
        }
    assert (tmp_path / "fig6_1_trim_response.png").stat().st_size > 10_000
    assert (tmp_path / "fig6_2_step_response.png").stat().st_size > 10_000


def test_model_text(capsys, tmp_path):
    assert main(["model", "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "short period" in out and "3.2783" in out and "0.526" in out and "42.96" in out
