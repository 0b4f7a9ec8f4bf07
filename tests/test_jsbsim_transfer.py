"""`xrlflight jsbsim --export`: the agent moved to the nonlinear JSBSim aircraft, written with
its training meta (`jsbsim_transfer.export_moved`)."""

from __future__ import annotations

from xrlflight.cli import main
from xrlflight.runs.agent_file import load_agent


def run_cli(argv, capsys):
    capsys.readouterr()
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_jsbsim_command_exports_the_moved_agent_with_its_training_meta(tiny_agent_path, tmp_path,
                                                                       capsys):
    suite = tmp_path / "one.toml"
    suite.write_text('name = "one"\ndescription = "scenario-1 only"\nprofiles = ["scenario-1"]\n')
    exported = tmp_path / "moved.npz"
    rc, text, err = run_cli(["jsbsim", "--agent", str(tiny_agent_path), "--suite", str(suite),
                             "--export", str(exported)], capsys)
    assert rc == 0, err
    assert text.count("|theta err| mean") == 3 and f"nonlinear aircraft: {exported}" in text
    own, moved = load_agent(tiny_agent_path), load_agent(exported)
    assert moved.spec.name == "jsbsim" and moved.meta["moved_from"] == own.spec.name
    assert moved.meta["seed"] == own.meta["seed"] and moved.config.agent == own.config.agent


def test_an_agent_of_the_linearised_aircraft_is_flown_on_the_nonlinear_one(tiny_agent_path,
                                                                           tmp_path, capsys):
    import json

    from xrlflight.flights.jsbsim_transfer import export_moved

    linear = export_moved(load_agent(tiny_agent_path), tmp_path / "linear.npz", "jsbsim-linear")
    suite = tmp_path / "one.toml"
    suite.write_text('name = "one"\ndescription = "scenario-2 only"\nprofiles = ["scenario-2"]\n')
    rc, text, err = run_cli(["jsbsim", "--agent", str(linear), "--suite", str(suite), "--json"],
                            capsys)
    assert rc == 0, err
    out = json.loads(text)
    assert list(out) == ["own: jsbsim-linear", "jsbsim"]  # its own model is not flown twice
    assert out["jsbsim"]["profiles"] == 1 and out["jsbsim"]["terminated_count"] == 0


def test_each_aircraft_has_its_registered_pair():
    from xrlflight.flights.jsbsim_transfer import aircraft_targets

    assert aircraft_targets("T37") == ("jsbsim-linear", "jsbsim")
    assert aircraft_targets("c172p") == ("c172p-linear", "c172p")
    assert aircraft_targets("c310") is None


def test_an_agent_of_another_aircraft_is_flown_on_its_own_aircraft_not_the_t37(
        tiny_agent_path, tmp_path, capsys):
    import json

    from xrlflight.flights.jsbsim_transfer import export_moved

    linear = export_moved(load_agent(tiny_agent_path), tmp_path / "c172.npz", "c172p-linear")
    suite = tmp_path / "one.toml"
    suite.write_text('name = "one"\ndescription = "scenario-2 only"\nprofiles = ["scenario-2"]\n')
    exported = tmp_path / "moved.npz"
    rc, text, err = run_cli(["jsbsim", "--agent", str(linear), "--suite", str(suite), "--json",
                             "--export", str(exported)], capsys)
    assert rc == 0, err
    assert list(json.loads(text)) == ["own: c172p-linear", "c172p"]
    moved = load_agent(exported)
    assert moved.spec.name == "c172p" and moved.config.env_config.sim.aircraft == "c172p"


def test_an_agent_with_manoeuvre_heads_keeps_them_when_moved(tmp_path):
    """The demo's `--aircraft jsbsim` moves the default agent, whose explanations are of
    manoeuvres: the moved file carries the same heads (it failed to load without them)."""
    import numpy as np

    from xrlflight.flights.jsbsim_transfer import export_moved

    own = load_agent("manoeuvres")
    moved = load_agent(export_moved(own, tmp_path / "moved.npz", "jsbsim-linear"))
    assert moved.spec.name == "jsbsim-linear" and moved.horizons_s == own.horizons_s
    obs = np.zeros((2, own.spec.obs_dim), np.float32)
    np.testing.assert_array_equal(np.asarray(moved.plan_gaps(obs, 1.0)),
                                  np.asarray(own.plan_gaps(obs, 1.0)))
    assert moved.meta["manoeuvre_error_bounds"] == own.meta["manoeuvre_error_bounds"]
