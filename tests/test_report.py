"""`xrlflight report`: the page's data equals the explain report, the page is self-contained
and light, the embedded MSX+ sets reproduce DRX, and the realised values are checked."""

import base64
import gzip
import json
import re
from pathlib import Path

import numpy as np
import pytest

from xrlflight.explain import drx_detail
from xrlflight.flights.flight import fly
from xrlflight.reports import explain_report as er
from xrlflight.runs.agent_file import load_agent
from xrlflight.viewer import LEGEND, MAX_REPORT_BYTES, build_report_data, render_html
from xrlflight.viewer import report as viewer
from xrlflight.viewer.horizons import RECORD_KEYS, unpack

ROOT = Path(__file__).resolve().parents[1]


def run_cli(argv, capsys):
    from xrlflight.cli import main

    capsys.readouterr()
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def page_data(html: str) -> dict:
    m = re.search(r'<script type="application/json" id="report-data">(.*?)</script>', html, re.S)
    assert m, "no report-data script in the page"
    return json.loads(m.group(1))


@pytest.fixture(scope="module")
def agent(tiny_agent_path):
    return load_agent(tiny_agent_path)


@pytest.fixture(scope="module")
def flight(agent):
    return fly(agent, "scenario-2")


@pytest.fixture(scope="module")
def report_file(tiny_agent_path, tmp_path_factory):
    """The CLI's report of the tiny agent on scenario-2, with realised values."""
    from xrlflight.cli import main

    out = tmp_path_factory.mktemp("report") / "report.html"
    assert (
        main(
            [
                "report",
                "--agent",
                str(tiny_agent_path),
                "--reference",
                "scenario-2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    return out


@pytest.fixture(scope="module")
def html(report_file):
    return report_file.read_text(encoding="utf-8")


def test_cli_writes_one_light_self_contained_page(report_file, html):
    size = report_file.stat().st_size
    assert size < MAX_REPORT_BYTES, f"report is {size / 1e6:.2f} MB"
    assert html.startswith("<!DOCTYPE html>")
    # Every script and style is inline: nothing the page could fetch.
    assert "http://" not in html and "https://" not in html
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.I)
    assert not re.search(r"<link\b", html, re.I)
    assert not re.search(r"@import|url\(", html, re.I)
    assert not re.search(r"<(iframe|img|object|embed)\b", html, re.I)


def test_plotly_bundle_is_plotly_min_js_compressed():
    from plotly.offline import get_plotlyjs

    version, packed = viewer.plotly_bundle()
    assert gzip.decompress(base64.b64decode(packed)).decode("utf-8") == get_plotlyjs()
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", version)


def test_every_step_equals_explain_json(tiny_agent_path, html, capsys):
    """All 600 decisions, realised values included, are what `explain --json` gives."""
    data = page_data(html)
    assert data["schema"] == "xrlflight-report/1"
    assert data["n_decisions"] == len(data["steps"]) == 600
    times = ",".join(f"{k * 0.05:.2f}" for k in range(600))
    rc, out, err = run_cli(
        [
            "explain",
            "--agent",
            str(tiny_agent_path),
            "--reference",
            "scenario-2",
            "--at",
            times,
            "--json",
        ],
        capsys,
    )
    assert rc == 0, err
    rep = json.loads(out)
    assert rep["verified"] is True and data["verified"] is True
    for key in (
        "agent",
        "reference",
        "reward_names",
        "q_names",
        "action_names",
        "limits",
        "options",
    ):
        assert data[key] == rep[key], key
    q_names = rep["q_names"]
    n_contradicted = 0
    for inst in rep["instants"]:
        st = data["steps"][inst["step"]]
        assert st["t"] == inst["t_s"]
        assert st["g"] == inst["greedy_action"]
        assert st["q"] == inst["q"] and st["qt"] == inst["q_total"]
        assert len(st["c"]) == len(inst["comparisons"]) == 2
        for c, cmp in zip(st["c"], inst["comparisons"], strict=True):
            assert c["vs"] == cmp["vs_action"]
            assert c["rdx"] == cmp["rdx"] and c["sum"] == cmp["rdx_sum"]
            assert c["p"] == cmp["msx_plus_idx"] and c["m"] == cmp["msx_minus_idx"]
            assert bool(c["al"]) == cmp["alarm"] and bool(c["pref"]) == cmp["preferred"]
            assert c["tot"] == cmp["totals"] and c["ba"] == cmp["boundary_added_idx"]
            assert c["s"] == cmp["sentence"]
            assert c["r"] == cmp["rdx_realised"]
            assert [q_names[i] for i in c["rp"]] == cmp["msx_plus_realised"]
            assert c["x"] == (cmp["contradiction"] if cmp["contradicted"] else "")
            n_contradicted += cmp["contradicted"]
    assert data["n_contradicted"] == n_contradicted
    assert data["n_comparisons"] == 1200
    # The thesis's instants are marked, and the page opens on the last one.
    assert [m["t_requested_s"] for m in data["instants"]] == [18.6, 20.6]
    assert data["initial_step"] == 412


def test_preset_segments_equal_explain_segments(tiny_agent_path, html, capsys):
    data = page_data(html)
    presets = viewer.PRESET_SEGMENTS_S["scenario-2"]
    text = ",".join(f"{a:g}-{b:g}" for a, b in presets)
    rc, out, err = run_cli(
        [
            "explain",
            "--agent",
            str(tiny_agent_path),
            "--reference",
            "scenario-2",
            "--at",
            "1",
            "--segments",
            text,
            "--json",
        ],
        capsys,
    )
    assert rc == 0, err
    rep = json.loads(out)
    assert len(data["segments"]) == len(rep["segments"]) == 5
    for mine, theirs in zip(data["segments"], rep["segments"], strict=True):
        assert mine == {k: theirs[k] for k in mine}


def js_drx(data: dict, first: int, end: int) -> dict:
    """The page's DRX rule (viewer.js drx()), in Python, on the embedded comparisons."""
    counts = [0] * len(data["q_names"])
    n_alarms = n_empty = 0
    for st in data["steps"][first:end]:
        for c in st["c"]:
            if c["al"] or c.get("u"):  # the alarm, or within the agent's uncertainty
                n_alarms += c["al"]
                n_empty += 1
                continue
            if not c.get("pf", c["pref"]):
                n_empty += 1
                continue
            for i in c["p"]:
                counts[i] += 1
    return {
        "counts": counts,
        "n_alarms": n_alarms,
        "n_empty": n_empty,
        "n_comparisons": (end - first) * (len(data["action_names"]) - 1),
    }


@pytest.mark.parametrize(
    "alarm,boundary", [(True, True), (False, False), (True, False), (False, True)]
)
def test_embedded_msx_sets_reproduce_drx_of_any_segment(agent, flight, alarm, boundary):
    opts = er.ExplainOptions(equal_reward_alarm=alarm, boundary_rule=boundary)
    data, _ = build_report_data(agent, flight, reference="scenario-2", options=opts)
    rng = np.random.default_rng(0)
    cuts = [(0, 600), (300, 410), (412, 413)] + [
        tuple(sorted(rng.choice(601, size=2, replace=False))) for _ in range(20)
    ]
    for first, end in cuts:
        want = drx_detail(flight.q[first:end], equal_reward_alarm=alarm, boundary_rule=boundary)
        got = js_drx(data, first, end)
        assert got["counts"] == [int(x) for x in want.counts], (first, end)
        assert got["n_alarms"] == want.n_alarms and got["n_empty"] == want.n_empty
        assert got["n_comparisons"] == want.n_comparisons


def test_no_verify_leaves_the_realised_values_out(tiny_agent_path, tmp_path, capsys):
    out = tmp_path / "r.html"
    rc, stdout, err = run_cli(
        [
            "report",
            "--agent",
            str(tiny_agent_path),
            "--reference",
            "scenario-1",
            "--out",
            str(out),
            "--no-verify",
            "--no-boundary-rule",
        ],
        capsys,
    )
    assert rc == 0, err
    assert str(out) in stdout and "not computed" in stdout
    data = page_data(out.read_text())
    assert data["verified"] is False and "r" not in data["steps"][0]["c"][0]
    assert data["options"]["boundary_rule"] is False
    assert [m["t_requested_s"] for m in data["instants"]] == [2.5, 4.2, 12.0]
    assert [s["label"] for s in data["segments"]] == ["I", "II", "III", "IV"]


def test_custom_instants_and_segments(tiny_agent_path, tmp_path, capsys):
    out = tmp_path / "r.html"
    rc, _, err = run_cli(
        [
            "report",
            "--agent",
            str(tiny_agent_path),
            "--out",
            str(out),
            "--no-verify",
            "--at",
            "3,7.5",
            "--segments",
            "1-2,2-9.5",
        ],
        capsys,
    )
    assert rc == 0, err
    data = page_data(out.read_text())
    assert [m["step"] for m in data["instants"]] == [60, 150]
    assert [(s["t_start_s"], s["t_end_s"]) for s in data["segments"]] == [(1, 2), (2, 9.5)]


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--at", "40"], "--at 40"),
        (["--at", "x"], "not a time"),
        (["--segments", "5-3"], "must start before it ends"),
        (["--segments", "0-31"], "ends after the flight"),
        (["--reference", "nowhere.csv"], "nowhere.csv"),
        (["--horizon", "1"], "no manoeuvre heads"),
        (["--horizon", "soon"], "give seconds"),
    ],
)
def test_bad_arguments_are_errors(tiny_agent_path, tmp_path, capsys, argv, message):
    rc, _, err = run_cli(
        [
            "report",
            "--agent",
            str(tiny_agent_path),
            "--out",
            str(tmp_path / "r.html"),
            "--no-verify",
            *argv,
        ],
        capsys,
    )
    assert rc == 2 and message in err
    assert not (tmp_path / "r.html").exists()


def test_a_missing_agent_is_an_error(tmp_path, capsys):
    rc, _, err = run_cli(
        ["report", "--agent", str(tmp_path / "none.npz"), "--out", str(tmp_path / "r.html")], capsys
    )
    assert rc == 2 and "none.npz" in err


def test_default_out():
    from xrlflight.cli.report import default_out

    assert default_out("scenario-2") == Path("results/report-scenario-2.html")
    assert default_out("my profile") == Path("results/report-my_profile.html")


def test_page_ids_the_browser_test_relies_on(html):
    for testid in (
        "cursor-time",
        "cursor-step",
        "action-taken",
        "cursor-slider",
        "seg-start",
        "seg-end",
        "seg-apply",
        "drx-range",
        "drx-table",
        "time-history",
        "legend",
        "cursor-line",
    ):
        assert f'data-testid="{testid}"' in html
    for marker in ('"rdx-"', '"sentence-"', '"drx-count-"', '"msx-plus-"', '"alarm-"'):
        assert marker in html


def test_render_html_escapes_the_data():
    data = {
        "agent": {"method": "<b>x</b>"},
        "reference": {"name": "a&b"},
        "xrlflight_version": "0",
        "notes": ["</script><script>alert(1)</script>"],
    }
    page = render_html(data)
    assert "</script><script>alert(1)" not in page
    assert "&lt;b&gt;x&lt;/b&gt;" in page
    assert page_data(page)["notes"] == data["notes"]


def test_docs_give_the_legend_texts():
    doc = (ROOT / "docs" / "viewer.md").read_text(encoding="utf-8")
    flat = " ".join(doc.split())
    for term, text in (*LEGEND, viewer.HORIZON_LEGEND):
        assert term in doc
        assert " ".join(text.split()) in flat, term


def test_every_decision_is_explained_once(agent, flight, monkeypatch):
    """build_report_data explains the flight once; the marked instants are cut from that and
    equal what explain_flight gives for them."""
    calls = []
    real = viewer.explain_flight

    def counting(*args, **kwargs):
        calls.append(args[2])
        return real(*args, **kwargs)

    monkeypatch.setattr(viewer, "explain_flight", counting)
    times, segments = (18.6, 20.61, 18.6), ((0.0, 5.0), (5.0, 30.0))
    data, instants = build_report_data(
        agent, flight, reference="scenario-2", instants_s=times, segments=segments
    )
    assert len(calls) == 1 and len(calls[0]) == flight.n_steps
    want = er.explain_flight(agent, flight, times, segments=segments, reference="scenario-2")
    assert instants == want
    assert [i["t_requested_s"] for i in instants["instants"]] == list(times)
    assert [m["step"] for m in data["instants"]] == [372, 412, 372]
    # Nothing is shared with the page data.
    instants["instants"][0]["q"][0][0] = 99.0
    assert data["steps"][372]["q"][0][0] != 99.0


def test_page_draws_what_the_spec_lists(agent, flight):
    spec = agent.spec
    data, _ = build_report_data(agent, flight, reference="scenario-2")
    keys = [s.key for s in spec.series if s.key in flight.physical]
    assert [m["key"] for m in data["series_meta"]] == keys
    assert set(data["series"]) == {"t_s", *keys}
    assert [m["key"] for m in data["limits_meta"]] == list(spec.limit_values())
    assert {m["key"]: m["value"] for m in data["limits_meta"]} == data["limits"]
    for m in data["limits_meta"]:
        assert m["colour"] == spec.colour_of(m["reward_type"], "none")
    for m in data["series_meta"]:
        if m["reward_type"] is not None:
            assert m["colour"] == spec.colour_of(m["reward_type"], "none")
    assert data["colours"]["types"] == [spec.reward_type(n).colour for n in agent.q_names]
    for m in data["series_meta"]:
        assert data["panels"][m["panel"]]["key"] in (m["key"], m["reference_of"])
    for m in data["limits_meta"]:
        on_panel = {s["key"] for s in data["series_meta"] if s["panel"] == m["panel"]}
        assert m["series"] in on_panel


def test_time_history_follows_a_changed_spec(flight):
    """Colours and limit lines come from the spec's reward types by name, not by position."""
    import dataclasses

    from xrlflight.envs.spec import EnvSpec, Limit, RewardType, Series

    spec = EnvSpec(
        name="test",
        title="a made-up task over the recorded flight",
        action_names=("a", "b"),
        obs_names=("x",),
        reward_types=(
            RewardType("calm", "#111111", -1.0, 0.0),
            RewardType("height", "#222222", -1.0, 0.0),
        ),
        max_steps=600,
        fixed_length=True,
        series=(
            Series("h_m", "altitude h", "m"),
            Series("q_deg_s", "pitch rate q", "deg/s", "calm"),
            Series("q_ref_deg_s", "not recorded", "deg/s", follows="q_deg_s"),
        ),
        limits=(
            Limit("q_top", "q_deg_s", 2.0, "calm band", "calm"),
            Limit("q_bottom", "q_deg_s", -2.0, "calm band", "calm"),
            Limit("h_floor", "h_m", 1800.0, "floor", "height"),
            Limit("h_soft", "h_m", 1850.0, "soft floor"),
            Limit("gone", "gamma_deg", 0.0, "not drawn", "height"),
        ),
    )
    series, limits, panels = viewer._time_history(spec, flight, spec.limit_values())
    assert [p["key"] for p in panels] == ["h_m", "q_deg_s"]
    assert [(m["key"], m["panel"], m["colour"]) for m in series] == [
        ("h_m", 0, "#000000"), ("q_deg_s", 1, "#111111")]
    assert [(m["key"], m["panel"], m["colour"], m["dash"]) for m in limits] == [
        ("q_top", 1, "#111111", "dash"), ("q_bottom", 1, "#111111", "dash"),
        ("h_floor", 0, "#222222", "dash"), ("h_soft", 0, viewer.LIMIT_COLOUR, "dot")]
    assert [m["legend"] for m in limits] == [
        "calm band 2 / -2 deg/s", None, "floor 1800 m", "soft floor 1850 m"]
    swapped = dataclasses.replace(spec, reward_types=spec.reward_types[::-1])
    _, limits2, _ = viewer._time_history(swapped, flight, spec.limit_values())
    assert [m["colour"] for m in limits2] == [m["colour"] for m in limits]


def test_the_page_script_knows_no_reward_structure(agent):
    """viewer.js draws from the page data: no limit key, series key or reward type in it."""
    js = (ROOT / "src" / "xrlflight" / "viewer" / "viewer.js").read_text(encoding="utf-8")
    spec = agent.spec
    for word in (*spec.limit_values(), *(s.key for s in spec.series), *spec.reward_names,
                 "n_limit", "h_limit", "COL.reference"):
        assert word not in js, word


def test_the_banner_says_where_the_flight_leaves_the_envelope(tmp_path):
    from xrlflight.envs.references import random_profile
    from xrlflight.runs.agent_file import load_agent
    from xrlflight.viewer import write_report

    agent = load_agent("thesis")  # the thesis agent leaves it on this unseen profile (measured)
    res = write_report(agent, random_profile(0), tmp_path / "r.html", verify=False,
                       instants_s=(), segments=())
    env = res.data["envelope"]
    assert env["outside_envelope"] is True and env["t_outside_envelope_s"] > 0
    assert env["text"].startswith("The flight leaves the model's envelope at ")
    inside = write_report(agent, "scenario-1", tmp_path / "s.html", verify=False)
    assert inside.data["envelope"]["outside_envelope"] is False
    assert inside.data["envelope"]["text"] == ""
    assert "D.envelope.outside_envelope" in (Path(viewer.__file__).parent / "viewer.js").read_text()


# ---- horizons: every one the agent has, the reader chooses ---------------------------------


def packed_records(html: str) -> dict:
    """The records of the horizons the page does not open on (viewer/horizons.py)."""
    m = re.search(r'<script type="application/octet-stream" id="horizons-gz">(.*?)</script>',
                  html, re.S)
    assert m, "no horizons-gz script in the page"
    return unpack(m.group(1))


def page_records(html: str) -> dict:
    """Every horizon's record over the page data (what viewer.js switches to)."""
    data = page_data(html)
    return {data["horizon"]["key"]: data} | {
        key: data | rec for key, rec in packed_records(html).items()}


@pytest.fixture(scope="module")
def manoeuvre_report(manoeuvre_agent_path, tmp_path_factory):
    """(page, stdout) of the CLI's report of an agent with manoeuvre heads (0.25, 0.5 s),
    opening on 0.25 s, verified in the realised mode (the quicker one)."""
    import contextlib
    import io

    from xrlflight.cli import main

    out = tmp_path_factory.mktemp("manoeuvre-report") / "report.html"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["report", "--agent", str(manoeuvre_agent_path), "--reference",
                     "scenario-2", "--out", str(out), "--verify-mode", "realised",
                     "--horizon", "0.25"]) == 0
    return out.read_text(encoding="utf-8"), buf.getvalue()


def test_the_page_carries_every_horizon_and_opens_on_the_one_asked_for(manoeuvre_report):
    html, stdout = manoeuvre_report
    data = page_data(html)
    assert data["horizon"]["key"] == "0.25" and data["horizon"]["name"] == "0.25 s"
    assert data["horizon"]["learned"] == [0.25, 0.5]
    assert [h["key"] for h in data["horizons"]] == ["step", "0.25", "0.5"]
    assert [h["name"] for h in data["horizons"]] == ["one step (0.05 s)", "0.25 s", "0.5 s"]
    assert "other_horizons" not in data
    records = packed_records(html)
    assert sorted(records) == ["0.5", "step"]
    for key, rec in records.items():
        assert tuple(rec) == RECORD_KEYS
        assert rec["horizon"]["key"] == key and rec["verified"] is True
        assert len(rec["steps"]) == 600 and rec["n_comparisons"] == 1200
    assert len(html.encode("utf-8")) < MAX_REPORT_BYTES
    assert [item["term"] for item in data["legend"]][-1] == viewer.HORIZON_LEGEND[0]
    # the ensemble's spread leaves some comparisons uncertain and some types unresolved
    comps = [c for st in data["steps"] for c in st["c"]]
    assert any(c.get("u") for c in comps) and any(c.get("ur") for c in comps)
    assert "horizons one step (0.05 s), 0.25 s, 0.5 s, opening on 0.25 s" in stdout
    assert "explanations at 0.25 s" in stdout


@pytest.mark.parametrize("horizon", ["step", "0.25", "0.5"])
def test_every_horizon_equals_explain_json_at_that_horizon(
        manoeuvre_agent_path, manoeuvre_report, capsys, horizon):
    """Each horizon's record, packed or not, is `explain --horizon H --json` of every
    decision, its realised values, uncertain and unresolved marks and preset segments
    included; the page's DRX rule reproduces those segments."""
    rec = page_records(manoeuvre_report[0])[horizon]
    presets = ",".join(f"{a:g}-{b:g}" for a, b in viewer.PRESET_SEGMENTS_S["scenario-2"])
    rc, out, err = run_cli(
        ["explain", "--agent", str(manoeuvre_agent_path), "--reference", "scenario-2",
         "--at", ",".join(f"{k * 0.05:.2f}" for k in range(600)), "--segments", presets,
         "--horizon", horizon, "--verify-mode", "realised", "--json"], capsys)
    assert rc == 0, err
    rep = json.loads(out)
    assert rec["horizon"] == rep["horizon"] and rec["notes"] == rep["notes"]
    q_names = rep["q_names"]
    n_contradicted = 0
    for inst in rep["instants"]:
        st = rec["steps"][inst["step"]]
        assert st["t"] == inst["t_s"] and st["g"] == inst["greedy_action"]
        assert st["q"] == inst["q"] and st["qt"] == inst["q_total"]
        for c, cmp in zip(st["c"], inst["comparisons"], strict=True):
            assert c["vs"] == cmp["vs_action"] and c["rdx"] == cmp["rdx"]
            assert c["p"] == cmp["msx_plus_idx"] and c["m"] == cmp["msx_minus_idx"]
            assert bool(c["al"]) == cmp["alarm"] and c["s"] == cmp["sentence"]
            assert bool(c.get("u")) == cmp["uncertain"]
            assert [q_names[i] for i in c.get("ur", [])] == cmp["unresolved"]
            assert c["r"] == cmp["rdx_realised"]
            assert c["x"] == (cmp["contradiction"] if cmp["contradicted"] else "")
            n_contradicted += cmp["contradicted"]
    assert rec["n_contradicted"] == n_contradicted
    for mine, theirs in zip(rec["segments"], rep["segments"], strict=True):
        assert mine == {k: theirs[k] for k in mine}
        got = js_drx(rec, theirs["first_step"], theirs["end_step"])
        assert got["counts"] == [theirs["counts"][n] for n in q_names], theirs["label"]
        assert got["n_alarms"] == theirs["n_alarms"] and got["n_empty"] == theirs["n_empty"]


def test_the_page_drx_rule_holds_at_every_horizon(manoeuvre_agent_path):
    """js_drx (viewer.js drx) on a manoeuvre record equals drx_detail with the plan, the
    uncertain comparisons and the unresolved types, on any segment."""
    from xrlflight.flights import manoeuvre_values

    agent = load_agent(manoeuvre_agent_path)
    flight = fly(agent, "scenario-2")
    data, _ = build_report_data(agent, flight, reference="scenario-2")
    assert data["horizon"]["key"] == "0.5"  # the agent's default: its longest
    records = {data["horizon"]["key"]: data} | {
        key: data | rec for key, rec in data["other_horizons"].items()}
    rng = np.random.default_rng(1)
    cuts = [(0, 600), (412, 413)] + [
        tuple(sorted(rng.choice(601, size=2, replace=False))) for _ in range(12)]
    for h in agent.horizons_s:
        values = manoeuvre_values.learned(agent, flight, h)
        unc = manoeuvre_values.uncertainty(agent, values)
        rec = records[manoeuvre_values.horizon_key(h)]
        for first, end in cuts:
            want = drx_detail(values.q[first:end], equal_reward_alarm=True, boundary_rule=True,
                              chosen=values.chosen[first:end],
                              uncertain=unc.comparison[first:end],
                              unresolved=unc.types[first:end])
            got = js_drx(rec, first, end)
            assert got["counts"] == [int(x) for x in want.counts], (h, first, end)
            assert got["n_alarms"] == want.n_alarms and got["n_empty"] == want.n_empty


def test_the_horizons_a_page_carries(manoeuvre_agent_path):
    from types import SimpleNamespace

    agent = load_agent(manoeuvre_agent_path)
    flight = fly(agent, "scenario-1")
    data, _ = build_report_data(agent, flight, horizon_s=None, horizons=(None,))
    assert [h["key"] for h in data["horizons"]] == ["step"] and data["other_horizons"] == {}
    data, _ = build_report_data(agent, flight, horizons=(0.5, None))
    assert [h["key"] for h in data["horizons"]] == ["step", "0.5"]
    with pytest.raises(ValueError, match="does not carry"):
        build_report_data(agent, flight, horizons=(0.25,))  # opens on 0.5, the default
    with pytest.raises(ValueError, match="learned no manoeuvre values at 0.3"):
        build_report_data(agent, flight, horizon_s=0.3)
    with pytest.raises(ValueError, match="verify each of them once"):
        build_report_data(agent, flight, verification=SimpleNamespace(horizon_s=None))


def test_an_agent_without_manoeuvre_heads_has_one_horizon(html):
    """The shipped kind of agent: the one-step comparison only, nothing packed, and the
    comparisons as they were."""
    data = page_data(html)
    assert data["horizons"] == [{"key": "step", "name": "one step (0.05 s)", "seconds": 0.05}]
    assert data["horizon"]["key"] == "step" and data["horizon"]["learned"] == []
    assert packed_records(html) == {}
    assert [item["term"] for item in data["legend"]] == [term for term, _ in LEGEND]
    for st in data["steps"]:
        for c in st["c"]:
            assert not {"u", "ur", "pf"} & set(c)


def test_report_refuses_a_horizon_the_agent_did_not_learn(manoeuvre_agent_path, tmp_path,
                                                          capsys):
    rc, _, err = run_cli(["report", "--agent", str(manoeuvre_agent_path), "--out",
                          str(tmp_path / "r.html"), "--no-verify", "--horizon", "0.3"], capsys)
    assert rc == 2 and "its horizons: 0.25, 0.5 s, or 'step'" in err
    assert not (tmp_path / "r.html").exists()
