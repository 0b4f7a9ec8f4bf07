"""`xrlflight explain`: the report, its JSON schema, the argument checks and the figures."""

import argparse
import json

import jax
import numpy as np
import pytest

from xrlflight.cli import explain as explain_cmd
from xrlflight.explain import (
    comparison_sentence,
    drx,
    drx_detail,
    explain_comparison,
    greedy_actions,
    q_bars,
)
from xrlflight.flights.flight import fly
from xrlflight.reports import explain_report as er
from xrlflight.reports.explain_figures import action_slug, time_slug
from xrlflight.runs.agent_file import SHIPPED_AGENT, load_agent, save_agent

ACTIONS = ("-0.1 deg", "0 deg", "+0.1 deg")
STATE_KEYS = {"theta_deg", "theta_ref_deg", "q_deg_s", "n_g", "h_m", "delta_e_deg",
              "gamma_deg", "alpha_deg", "V_m_s"}


def _wired() -> bool:
    import xrlflight.cli as cli

    try:
        cli.build_parser().parse_args(["explain", "--at", "1"])
    except SystemExit:
        return False
    return True


def run_cli(argv, capsys):
    """Run `xrlflight explain ...` through cli.main once the lead has wired it, else through
    this module's parser with the same error handling. Returns (rc, stdout, stderr)."""
    capsys.readouterr()
    if _wired():
        from xrlflight.cli import main

        rc = main(["explain", *argv])
    else:
        parser = argparse.ArgumentParser(prog="xrlflight")
        explain_cmd.add_parser(parser.add_subparsers(dest="command", required=True))
        args = parser.parse_args(["explain", *argv])
        try:
            rc = int(args.func(args) or 0)
        except (ValueError, FileNotFoundError) as err:
            print(f"xrlflight explain: error: {err}", file=__import__("sys").stderr)
            rc = 2
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.fixture(scope="module")
def flown(tiny_agent_path):
    agent = load_agent(tiny_agent_path)
    return agent, fly(agent, "scenario-2")


def _json(argv, capsys):
    rc, out, err = run_cli([*argv, "--json"], capsys)
    assert rc == 0, err
    return json.loads(out)


def test_json_follows_the_schema(tiny_agent_path, capsys):
    rep = _json(["--agent", str(tiny_agent_path), "--reference", "scenario-2",
                 "--at", "18.6,20.61", "--segments", "0-5,5-15"], capsys)
    assert json.loads(json.dumps(rep)) == rep
    assert rep["schema"] == "xrlflight-explain/1"
    assert set(rep) >= {"schema", "agent", "reference", "reward_names", "q_names",
                        "action_names", "limits", "options", "instants", "segments", "notes",
                        "figures"}
    assert rep["agent"]["path"] == rep["agent"]["name"] == str(tiny_agent_path)
    assert rep["agent"]["method"] == "drdqn" and rep["agent"]["decomposed"] is True
    assert rep["agent"]["seed"] == 3 and rep["agent"]["episodes"] == 4
    assert rep["reference"]["name"] == "scenario-2" and rep["reference"]["n_decisions"] == 600
    assert rep["reward_names"] == rep["q_names"] == ["theta tracking", "load factor", "altitude"]
    assert rep["action_names"] == list(ACTIONS)
    assert rep["options"] == {"equal_reward_alarm": True, "boundary_rule": True,
                              "alarm_rel_tol": 0.01, "boundary_tol": 0.03,
                              "vs_action": None, "vs_action_name": None}
    assert rep["limits"] == {"n_min_g": 0.7, "n_max_g": 1.3, "h_limit_m": 1900.0,
                             "h_break_m": 1915.0}
    assert [i["t_requested_s"] for i in rep["instants"]] == [18.6, 20.61]
    assert [i["step"] for i in rep["instants"]] == [372, 412]
    assert [i["t_s"] for i in rep["instants"]] == pytest.approx([18.6, 20.6])
    for inst in rep["instants"]:
        assert set(inst) == {"t_requested_s", "t_s", "step", "greedy_action",
                             "greedy_action_name", "q", "q_total", "state", "comparisons"}
        assert np.asarray(inst["q"]).shape == (3, 3) and len(inst["q_total"]) == 3
        assert inst["greedy_action_name"] == ACTIONS[inst["greedy_action"]]
        assert set(inst["state"]) == STATE_KEYS
        others = [c["vs_action"] for c in inst["comparisons"]]
        assert others == [a for a in range(3) if a != inst["greedy_action"]]
        for c in inst["comparisons"]:
            assert {"vs_action", "vs_action_name", "rdx", "msx_plus", "msx_minus",
                    "msx_plus_idx", "msx_minus_idx", "alarm", "totals", "sentence"} <= set(c)
            assert c["msx_plus"] == [rep["q_names"][i] for i in c["msx_plus_idx"]]
            assert c["msx_minus"] == [rep["q_names"][i] for i in c["msx_minus_idx"]]
            assert isinstance(c["alarm"], bool) and len(c["rdx"]) == 3
            assert c["sentence"].startswith(f"At {inst['t_s']:g} s the autopilot")
    seg = rep["segments"][0]
    assert set(seg) == {"label", "t_start_s", "t_end_s", "first_step", "end_step", "steps",
                        "counts", "shares", "n_comparisons", "n_alarms", "n_empty"}
    assert (seg["label"], seg["first_step"], seg["end_step"], seg["steps"]) == ("I", 0, 100, 100)
    assert rep["segments"][1]["steps"] == 200 and seg["n_comparisons"] == 200
    assert set(seg["counts"]) == set(rep["q_names"])


def test_values_agree_with_the_library(flown, tiny_agent_path, capsys):
    agent, flight = flown
    rep = _json(["--agent", str(tiny_agent_path), "--at", "2.5,18.6,20.6"], capsys)
    for inst in rep["instants"]:
        k = flight.step_at(inst["t_requested_s"])
        q = flight.q[k]
        bars = q_bars(q)
        assert inst["step"] == k and inst["t_s"] == float(flight.t_s[k])
        assert inst["q"] == bars.values.tolist() and inst["q_total"] == bars.totals.tolist()
        assert inst["greedy_action"] == int(greedy_actions(q)) == int(flight.action[k])
        assert inst["state"]["h_m"] == float(flight.physical["h_m"][k])
        for c in inst["comparisons"]:
            ref = explain_comparison(q, inst["greedy_action"], c["vs_action"])
            assert c["rdx"] == list(ref.delta)
            assert c["msx_plus_idx"] == list(ref.plus)
            assert c["msx_minus_idx"] == list(ref.minus)
            assert c["alarm"] == ref.alarm and c["totals"] == list(ref.totals)
            assert c["sentence"] == comparison_sentence(ref, float(flight.t_s[k]),
                                                        agent.action_names, agent.q_names)


@pytest.mark.parametrize("flags, on", [([], True), (["--no-alarm", "--no-boundary-rule"], False)])
def test_drx_counts_equal_drx_on_the_segment_slice(flown, tiny_agent_path, capsys, flags, on):
    agent, flight = flown
    segments = [(0.0, 5.0), (5.0, 15.0), (15.0, 20.5), (20.5, 25.0), (25.0, 30.0), (3.02, 3.3)]
    text = ",".join(f"{a:g}-{b:g}" for a, b in segments)
    rep = _json(["--agent", str(tiny_agent_path), "--at", "20.6", "--segments", text, *flags],
                capsys)
    assert rep["options"]["equal_reward_alarm"] is on and rep["options"]["boundary_rule"] is on
    t = flight.t_s[: flight.n_steps]
    for (a, b), seg in zip(segments, rep["segments"], strict=True):
        mask = (t >= a - 1e-9) & (t < b - 1e-9)
        q_seg = flight.q[: flight.n_steps][mask]
        counts = drx(q_seg, equal_reward_alarm=on, boundary_rule=on)
        detail = drx_detail(q_seg, equal_reward_alarm=on, boundary_rule=on)
        assert [seg["counts"][n] for n in agent.q_names] == counts.tolist()
        assert [seg["shares"][n] for n in agent.q_names] == detail.shares.tolist()
        assert seg["steps"] == int(mask.sum()) == seg["end_step"] - seg["first_step"]
        assert seg["n_alarms"] == detail.n_alarms
        if not on:
            assert seg["n_alarms"] == 0
    assert rep["segments"][-1]["steps"] == 5  # 3.05 .. 3.25 s (3.30 is the end, excluded)


def test_no_segments_no_drx(tiny_agent_path, capsys):
    rep = _json(["--agent", str(tiny_agent_path), "--at", "20.6"], capsys)
    assert rep["segments"] == [] and rep["figures"] == []


def test_vs_by_index_and_by_name(flown, tiny_agent_path, capsys):
    agent, flight = flown
    greedy = int(greedy_actions(flight.q[flight.step_at(20.6)]))
    other = (greedy + 1) % 3
    names = {0: ["-0.1", "-0.1 deg", "-0.1deg"], 1: ["0 deg", "0.0", "+0", "0 DEG"],
             2: ["+0.1", "0.1", "+0.1 deg"]}[other]
    got = []
    for vs in [str(other), *names]:
        rep = _json(["--agent", str(tiny_agent_path), "--at", "20.6", f"--vs={vs}"], capsys)
        (cmp,) = rep["instants"][0]["comparisons"]
        assert cmp["vs_action"] == other and cmp["vs_action_name"] == ACTIONS[other]
        assert rep["options"]["vs_action"] == other
        got.append(cmp)
    assert all(c == got[0] for c in got)


def test_parse_action_forms():
    values = (-0.1, 0.0, 0.1)
    for text, idx in [("0", 0), ("1", 1), ("2", 2), ("-0.1", 0), ("-0.1 deg", 0), ("0 deg", 1),
                      ("0.0", 1), ("-0", 1), ("+0.1", 2), ("0.1", 2), ("+0.1 deg", 2),
                      (" +0.1  DEG ", 2), ("0.1°", 2)]:
        assert er.parse_action(text, ACTIONS, values) == idx, text
    for bad in ("3", "+0.2", "up", "", "nan"):
        with pytest.raises(ValueError, match="no action"):
            er.parse_action(bad, ACTIONS, values)


def test_vs_the_greedy_action_is_an_error(flown, tiny_agent_path, capsys):
    _, flight = flown
    greedy = int(greedy_actions(flight.q[flight.step_at(20.6)]))
    rc, out, err = run_cli(["--agent", str(tiny_agent_path), "--at", "20.6", "--vs",
                            str(greedy)], capsys)
    assert rc == 2 and out == ""
    assert "greedy action itself" in err and ACTIONS[greedy] in err


@pytest.mark.parametrize("at, message", [
    ("31", "outside the flight"),
    ("29.99", "outside the flight"),
    ("-1", "before the flight starts"),
    ("abc", "not a time"),
    ("2.5,,3", "empty time"),
    ("inf", "not a finite time"),
])
def test_times_outside_the_flight_or_malformed(tiny_agent_path, capsys, at, message):
    rc, out, err = run_cli(["--agent", str(tiny_agent_path), f"--at={at}"], capsys)
    assert rc == 2 and out == "" and message in err and "xrlflight explain: error" in err


@pytest.mark.parametrize("segments, message", [
    ("0-5,abc", "bad segment 'abc'"),
    ("0:5", "bad segment"),
    ("5-3", "must start before it ends"),
    ("5-5", "must start before it ends"),
    ("25-31", "ends after the flight"),
    ("10.01-10.04", "holds no decision"),
    ("-1-5", "bad segment"),
])
def test_bad_segments(tiny_agent_path, capsys, segments, message):
    rc, out, err = run_cli(["--agent", str(tiny_agent_path), "--at", "20.6",
                            f"--segments={segments}"], capsys)
    assert rc == 2 and out == "" and message in err


def test_missing_or_corrupted_agent_file(tmp_path, capsys):
    missing = tmp_path / "nope.npz"
    rc, out, err = run_cli(["--agent", str(missing), "--at", "20.6"], capsys)
    assert rc == 2 and out == "" and f"no such file: {missing}" in err
    bad = tmp_path / "agent.npz"
    bad.write_bytes(b"this is not an agent")
    rc, out, err = run_cli(["--agent", str(bad), "--at", "20.6"], capsys)
    assert rc == 2 and "not a readable xrlflight file" in err


def test_default_agent_is_the_shipped_one(capsys):
    rc, out, err = run_cli(["--at", "20.6", "--json"], capsys)
    if SHIPPED_AGENT.is_file():
        assert rc == 0 and json.loads(out)["agent"]["path"] == str(SHIPPED_AGENT)
        assert json.loads(out)["agent"]["name"] == "activity"
    else:
        assert rc == 2 and str(SHIPPED_AGENT) in err and "--agent" in err


def test_figures_are_written(tiny_agent_path, tmp_path, capsys):
    out_dir = tmp_path / "figs"
    rep = _json(["--agent", str(tiny_agent_path), "--at", "18.6,20.6", "--segments",
                 "0-15,15-30", "--out", str(out_dir)], capsys)
    names = {"time_history.png", "drx.png", "qbars_t18_60s.png", "qbars_t20_60s.png"}
    for inst in rep["instants"]:
        for c in inst["comparisons"]:
            a = {0: "m0.1", 1: "0", 2: "p0.1"}[c["vs_action"]]
            names |= {f"rdx_{time_slug(inst['t_s'])}_vs_{a}.png",
                      f"msx_{time_slug(inst['t_s'])}_vs_{a}.png"}
    assert {p.name for p in out_dir.iterdir()} == names
    assert sorted(rep["figures"]) == sorted(str(out_dir / n) for n in names)
    for name in names:
        data = (out_dir / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name


def test_text_output(tiny_agent_path, capsys):
    rc, out, err = run_cli(["--agent", str(tiny_agent_path), "--at", "20.6", "--segments",
                            "0-5,5-30", "--no-boundary-rule"], capsys)
    assert rc == 0, err
    assert "t = 20.60 s (asked 20.6 s, decision 412)" in out
    assert "greedy action:" in out and "Q-values" in out and "total" in out
    assert out.count("RDX:") == 2 and out.count("MSX+:") == 2 and "equal-reward alarm:" in out
    assert out.count("At 20.6 s the autopilot") == 2
    assert "MSX boundary rule off" in out and "equal-reward alarm on" in out
    assert "DRX per segment" in out and "I 0-5 s" in out and "II 5-30 s" in out
    assert "figures: none" in out
    assert "\naircraft: Cessna Citation 500" in out  # the model it flew, named


def test_reference_file_and_default_times(tiny_agent_path, tmp_path, capsys):
    rep = _json(["--agent", str(tiny_agent_path), "--reference", "scenario-1"], capsys)
    assert [i["t_requested_s"] for i in rep["instants"]] == [2.5, 4.2, 12.0]
    profile = tmp_path / "mine.csv"
    profile.write_text("# name: mine\nt_s,theta_ref_deg\n0,-2\n10,1\n30,1\n")
    rep = _json(["--agent", str(tiny_agent_path), "--reference", str(profile), "--at", "12"],
                capsys)
    assert rep["reference"]["name"] == "mine" and rep["reference"]["given_as"] == str(profile)
    assert rep["instants"][0]["state"]["theta_ref_deg"] == pytest.approx(1 + 3.222, abs=1e-3)
    rc, _, err = run_cli(["--agent", str(tiny_agent_path), "--reference", str(profile)], capsys)
    assert rc == 2 and "give --at" in err
    rc, _, err = run_cli(["--agent", str(tiny_agent_path), "--reference", "scenario-9"], capsys)
    assert rc == 2 and "unknown reference" in err


def test_non_decomposed_agent_explains_totals(tmp_path, capsys):
    from xrlflight.agents import drdqn
    from xrlflight.agents.drdqn import AgentConfig
    from xrlflight.runs.config import TrainConfig

    cfg = TrainConfig(episodes=1, agent=AgentConfig(method="dqn", hidden=(8,)))
    params = drdqn.init_params(jax.random.PRNGKey(1), cfg.agent, 8, 3, 3)
    path = save_agent(tmp_path / "dqn.npz", params, cfg, {"seed": 0, "episodes": 0})
    rep = _json(["--agent", str(path), "--at", "5", "--segments", "0-10"], capsys)
    assert rep["agent"]["decomposed"] is False and rep["q_names"] == ["total"]
    assert len(rep["reward_names"]) == 3 and "only show totals" in rep["notes"][0]
    inst = rep["instants"][0]
    assert np.asarray(inst["q"]).shape == (3, 1)
    for c in inst["comparisons"]:
        assert len(c["rdx"]) == 1 and c["msx_plus"] in (["total"], [])
    assert set(rep["segments"][0]["counts"]) == {"total"}
    rc, out, _ = run_cli(["--agent", str(path), "--at", "5", "--out", str(tmp_path / "f")],
                         capsys)
    assert rc == 0 and "not decomposed" in out and "only show totals" in out
    assert (tmp_path / "f" / "time_history.png").stat().st_size > 0


def test_option_checks(flown, tiny_agent_path, capsys):
    _, flight = flown
    rep = _json(["--agent", str(tiny_agent_path), "--at", "20.6", "--alarm-tol", "0.5",
                 "--boundary-tol", "0"], capsys)
    assert rep["options"]["alarm_rel_tol"] == 0.5 and rep["options"]["boundary_tol"] == 0.0
    inst = rep["instants"][0]
    for c in inst["comparisons"]:
        ref = explain_comparison(flight.q[inst["step"]], inst["greedy_action"], c["vs_action"],
                                 rel_tol=0.5, boundary_tol=0.0)
        assert c["alarm"] == ref.alarm and c["msx_plus_idx"] == list(ref.plus)
    for flag in ("--alarm-tol", "--boundary-tol"):
        rc, _, err = run_cli(["--agent", str(tiny_agent_path), "--at", "20.6", flag, "-1"],
                             capsys)
        assert rc == 2 and flag in err


def test_file_name_slugs():
    assert time_slug(20.6) == "t20_60s" and time_slug(2.5) == "t2_50s"
    assert time_slug(12) == "t12_00s"
    assert [action_slug(a) for a in ACTIONS] == ["m0.1", "0", "p0.1"]
    assert action_slug("Up / Down") == "Up_Down"


def test_parse_action_in_the_spec_unit():
    names, values = ("-1 rad", "0 rad", "+2 rad"), (-1.0, 0.0, 2.0)
    assert er.parse_action("2", names, values) == 2  # a plain integer is an index
    assert er.parse_action("+2", names, values) == 2
    assert er.parse_action("-1rad", names, values) == 0
    assert er.parse_action("0 RAD", names, values) == 1
    assert er.parse_action("0.5 m", ("a", "b"), (0.5, 1.0), unit="m") == 0
    with pytest.raises(ValueError, match="no action"):
        er.parse_action("-1 deg", names, values)
    with pytest.raises(ValueError, match="no action"):
        er.parse_action("-1", ("Up", "Down"), None)


def test_actions_state_and_limits_come_from_the_spec(flown, tiny_agent_path, capsys):
    agent, _ = flown
    spec = agent.spec
    assert er.action_values(agent) == spec.action_values
    assert er.parse_agent_action("-0.1deg", agent) == 0
    assert er.parse_agent_action("+0.1", agent) == 2
    rep = _json(["--agent", str(tiny_agent_path), "--at", "20.6"], capsys)
    assert list(rep["instants"][0]["state"]) == list(spec.state_keys)
    assert list(rep["limits"].items()) == list(spec.limit_values().items())


def test_at_instants_equals_explain_flight(flown):
    agent, flight = flown
    segments = ((0.0, 5.0), (5.0, 30.0))
    full = er.explain_flight(agent, flight, [float(t) for t in flight.t_s[: flight.n_steps]],
                             segments=segments, reference="scenario-2")
    times = (2.5, 20.61, 2.5, 0.0)
    got = er.at_instants(full, flight, times)
    assert got == er.explain_flight(agent, flight, times, segments=segments,
                                    reference="scenario-2")
    assert list(got) == list(full) and [i["t_requested_s"] for i in got["instants"]] == [
        2.5, 20.61, 2.5, 0.0]
    assert len(full["instants"]) == flight.n_steps  # the full report is left as it was
    with pytest.raises(ValueError, match="--at 40"):
        er.at_instants(full, flight, (40.0,))
    with pytest.raises(ValueError, match="at least one"):
        er.at_instants(full, flight, ())


def _captured_figures(monkeypatch):
    from xrlflight.reports import explain_figures as ef

    figs = []

    def keep(fig, path):
        figs.append(fig)
        return path

    monkeypatch.setattr(ef, "save_figure", keep)
    return figs


def test_time_history_draws_the_spec(flown, monkeypatch, tmp_path):
    from xrlflight.envs.spec import EnvSpec, Limit, RewardType, Series
    from xrlflight.reports import explain_figures as ef

    agent, flight = flown
    spec = agent.spec
    panels = ef.time_history_panels(spec, flight.physical)
    # One panel per series; the reference is drawn over the series it follows; each limit on
    # the panel of its series.
    drawn = [k for p in panels for k in p.keys]
    assert sorted(drawn) == sorted(s.key for s in spec.series if s.key in flight.physical)
    for p in panels:
        assert all(r.follows == p.series.key for r in p.references)
        assert all(lim.series in p.keys for lim in p.limits)
    assert sorted(lim.key for p in panels for lim in p.limits) == sorted(spec.limit_values())
    report = er.explain_flight(agent, flight, (20.6,))
    figs = _captured_figures(monkeypatch)
    ef.plot_time_history(flight, report, tmp_path / "a.png")
    axes = figs[-1].axes
    assert len(axes) == min(len(panels), ef.TIME_HISTORY_PANELS)
    for ax, p in zip(axes, panels, strict=False):
        assert ax.get_ylabel() == f"{p.series.label} [{p.series.unit}]"
        flat = [line.get_ydata() for line in ax.lines]  # an axhline: two equal y values
        levels = sorted(y[0] for y in flat if len(y) == 2 and y[0] == y[1])
        assert levels == sorted(report["limits"][lim.key] for lim in p.limits)
    # Another spec over the same flight: its series, its limits.
    other = EnvSpec(
        name="test", title="test", action_names=tuple(agent.action_names), obs_names=("x",),
        reward_types=(RewardType("height", "#123456", -1.0, 0.0),), max_steps=600,
        fixed_length=True, series=(Series("h_m", "altitude h", "m"),),
        limits=(Limit("floor", "h_m", 1800.0, "floor", "height"),),
    )
    import dataclasses

    other_flight = dataclasses.replace(flight, env=dataclasses.replace(flight.env, spec=other))
    ef.plot_time_history(other_flight, {**report, "limits": other.limit_values()},
                         tmp_path / "b.png")
    (ax,) = figs[-1].axes
    assert ax.get_ylabel() == "altitude h [m]"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["altitude h", "floor 1800 m"]


def test_figure_colours_follow_the_reward_names(flown):
    from xrlflight.envs import registry
    from xrlflight.reports import explain_figures as ef

    agent, flight = flown
    report = er.explain_flight(agent, flight, (20.6,))
    spec = agent.spec
    assert ef.type_colours(report, spec) == [spec.reward_type(n).colour for n in agent.q_names]
    shuffled = {**report, "q_names": report["q_names"][::-1]}
    assert ef.type_colours(shuffled, spec) == ef.type_colours(report, spec)[::-1]
    cliff = registry.env_spec("cliffworld")
    cliff_report = {**report, "reward_names": list(cliff.reward_names),
                    "q_names": list(cliff.reward_names), "action_names": list(cliff.action_names)}
    assert ef.type_colours(cliff_report, cliff) == list(cliff.reward_colours)
