"""`xrlflight demo`: both scenarios flown, reported, explained and printed, in good time."""

import json
import re
import time

import pytest

from xrlflight.reports.explain_report import THESIS_INSTANTS_S
from xrlflight.viewer import MAX_REPORT_BYTES, PRESET_SEGMENTS_S

SCENARIOS = ("scenario-1", "scenario-2")


def run_cli(argv, capsys):
    from xrlflight.cli import main

    capsys.readouterr()
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.fixture(scope="module")
def demo(tiny_agent_path, tmp_path_factory):
    """The demo on the tiny agent, run once through the CLI: (out dir, stdout, seconds)."""
    from xrlflight.cli import main

    out = tmp_path_factory.mktemp("demo") / "demo"
    import contextlib
    import io

    buf = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        rc = main(["demo", "--agent", str(tiny_agent_path), "--out", str(out)])
    seconds = time.perf_counter() - t0
    assert rc == 0
    print(f"demo on the tiny agent took {seconds:.1f} s")
    return out, buf.getvalue(), seconds


def test_demo_writes_reports_figures_and_explain_json(demo):
    out, _, _ = demo
    for ref in SCENARIOS:
        folder = out / ref
        report = folder / "report.html"
        assert report.is_file() and report.stat().st_size < MAX_REPORT_BYTES
        assert "https://" not in report.read_text(encoding="utf-8")
        rep = json.loads((folder / "explain.json").read_text())
        assert rep["schema"] == "xrlflight-explain/1"
        assert [i["t_requested_s"] for i in rep["instants"]] == list(THESIS_INSTANTS_S[ref])
        assert [(s["t_start_s"], s["t_end_s"]) for s in rep["segments"]] == [
            tuple(s) for s in PRESET_SEGMENTS_S[ref]
        ]
        figs = sorted(p.name for p in (folder / "figures").glob("*.png"))
        assert "time_history.png" in figs and "drx.png" in figs
        assert sorted(rep["figures"]) == sorted(str(folder / "figures" / f) for f in figs)
        # instants x comparisons RDX and MSX figures, one Q-value figure per instant
        n = len(rep["instants"])
        assert len(figs) == 2 + n + 2 * 2 * n


def test_demo_explain_json_equals_the_explain_command(demo, tiny_agent_path, capsys):
    out, _, _ = demo
    for ref in SCENARIOS:
        segs = ",".join(f"{a:g}-{b:g}" for a, b in PRESET_SEGMENTS_S[ref])
        rc, stdout, err = run_cli(
            [
                "explain",
                "--agent",
                str(tiny_agent_path),
                "--reference",
                ref,
                "--segments",
                segs,
                "--json",
            ],
            capsys,
        )
        assert rc == 0, err
        mine = json.loads((out / ref / "explain.json").read_text())
        theirs = json.loads(stdout)
        mine.pop("figures")
        theirs.pop("figures")
        assert mine == theirs


def test_demo_prints_the_key_decisions_with_their_sentences(demo):
    out, text, _ = demo
    for ref in SCENARIOS:
        rep = json.loads((out / ref / "explain.json").read_text())
        assert f"{ref}:" in text
        for inst in rep["instants"]:
            row = re.search(
                rf"^\s+{inst['t_s']:.2f}\s+{re.escape(inst['greedy_action_name'])}"
                r"\s",
                text,
                re.M,
            )
            assert row, f"no row for t = {inst['t_s']} in\n{text}"
            for cmp in inst["comparisons"]:
                assert cmp["sentence"] in text
        for seg in rep["segments"]:
            assert f"{seg['label']} {seg['t_start_s']:g}-{seg['t_end_s']:g} s" in text
        assert str(out / ref / "report.html") in text
    assert "verified" in text and re.search(r"done in \d+\.\d s", text)
    assert "\naircraft: Cessna Citation 500" in text  # the aircraft it flew, named


def test_demo_takes_under_two_minutes_on_the_tiny_agent(demo):
    # Under a minute on an idle two-core machine; the margin is for a loaded CI machine.
    _, _, seconds = demo
    assert seconds < 120


def test_demo_without_verification_or_figures(tiny_agent_path, tmp_path, capsys):
    rc, text, err = run_cli(
        [
            "demo",
            "--agent",
            str(tiny_agent_path),
            "--out",
            str(tmp_path),
            "--no-verify",
            "--no-figures",
            "--no-alarm",
        ],
        capsys,
    )
    assert rc == 0, err
    assert "not checked (--no-verify)" in text and "equal-reward alarm off" in text
    assert not (tmp_path / "scenario-1" / "figures").exists()
    assert json.loads((tmp_path / "scenario-2" / "explain.json").read_text())["figures"] == []


def test_demo_without_the_shipped_agent_says_what_to_do(tmp_path, capsys, monkeypatch):
    from xrlflight.runs import agent_file

    monkeypatch.setattr(agent_file, "SHIPPED_AGENT", tmp_path / "missing" / "agent.npz")
    rc, _, err = run_cli(["demo", "--out", str(tmp_path / "out")], capsys)
    assert rc == 2 and "--agent" in err


def test_demo_needs_an_environment_that_flies_references(tmp_path):
    from types import SimpleNamespace

    from xrlflight.demo import run_demo
    from xrlflight.envs import registry

    agent = SimpleNamespace(spec=registry.env_spec("cliffworld"), path=None)
    with pytest.raises(ValueError, match="reference profiles"):
        run_demo(agent, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_demo_names_the_one_step_comparison_of_an_agent_without_heads(demo):
    out, text, _ = demo
    assert text.splitlines()[1] == (
        "horizon: one step (0.05 s), the thesis's one-step comparison (the agent has no "
        "manoeuvre heads)")
    rep = json.loads((out / "scenario-1" / "explain.json").read_text())
    assert rep["horizon"]["key"] == "step"


@pytest.fixture(scope="module")
def manoeuvre_demo(manoeuvre_agent_path, tmp_path_factory):
    """The demo on an agent with manoeuvre heads (0.25, 0.5 s), verified in the realised mode
    (the quicker one): (out dir, stdout)."""
    import contextlib
    import io

    from xrlflight.cli import main

    out = tmp_path_factory.mktemp("manoeuvre-demo") / "demo"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["demo", "--agent", str(manoeuvre_agent_path), "--out", str(out),
                     "--no-figures", "--verify-mode", "realised"]) == 0
    return out, buf.getvalue()


def test_demo_explains_at_the_agents_default_horizon(manoeuvre_demo):
    out, text = manoeuvre_demo
    assert text.splitlines()[1] == (
        "horizon: 0.5 s: the agent's plan against holding each other action for 0.5 s, then "
        "the plan (the reports also carry one step (0.05 s))")
    assert "each other action held for 0.5 s (then the plan)" in text
    for ref in SCENARIOS:
        rep = json.loads((out / ref / "explain.json").read_text())
        assert rep["horizon"]["key"] == "0.5" and rep["verified"] is True
        for inst in rep["instants"]:
            for cmp in inst["comparisons"]:
                assert cmp["sentence"] in text and "for 0.5 s" in cmp["sentence"]
        page = (out / ref / "report.html").read_text(encoding="utf-8")
        data = json.loads(re.search(r'id="report-data">(.*?)</script>', page, re.S).group(1))
        assert data["horizon"]["key"] == "0.5"
        # the demo's horizon and the one-step comparison (`report` carries every one)
        assert [h["key"] for h in data["horizons"]] == ["step", "0.5"]


def test_demo_verdicts_are_those_of_explain_at_that_horizon(manoeuvre_demo,
                                                            manoeuvre_agent_path, capsys):
    out, _ = manoeuvre_demo
    segs = ",".join(f"{a:g}-{b:g}" for a, b in PRESET_SEGMENTS_S["scenario-2"])
    rc, stdout, err = run_cli(
        ["explain", "--agent", str(manoeuvre_agent_path), "--reference", "scenario-2",
         "--segments", segs, "--verify-mode", "realised", "--json"], capsys)
    assert rc == 0, err
    mine = json.loads((out / "scenario-2" / "explain.json").read_text())
    theirs = json.loads(stdout)
    mine.pop("figures")
    theirs.pop("figures")
    assert mine == theirs


def test_demo_at_a_horizon_asked_for(manoeuvre_agent_path, tmp_path, capsys):
    rc, text, err = run_cli(
        ["demo", "--agent", str(manoeuvre_agent_path), "--out", str(tmp_path), "--no-verify",
         "--no-figures", "--horizon", "step"], capsys)
    assert rc == 0, err
    assert text.splitlines()[1] == (
        "horizon: one step (0.05 s), the thesis's one-step comparison (as asked)")
    rep = json.loads((tmp_path / "scenario-2" / "explain.json").read_text())
    assert rep["horizon"]["key"] == "step"
    rc, _, err = run_cli(["demo", "--agent", str(manoeuvre_agent_path), "--out",
                          str(tmp_path / "x"), "--horizon", "2"], capsys)
    assert rc == 2 and "its horizons: 0.25, 0.5 s" in err
