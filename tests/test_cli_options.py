"""The `xrlflight` subcommands: one module each, the same option spelled the same way."""

import argparse

import pytest

from xrlflight.cli import build_parser
from xrlflight.cli.common import AGENT_HELP

COMMANDS = ("model", "train", "tune-pid", "evaluate", "explain", "verify", "study", "sweep",
            "cliffworld", "report", "robustness", "demo", "jsbsim", "truth", "calibrate")


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _options(p: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    """Visible option string -> action (hidden aliases left out)."""
    return {
        s: a
        for a in p._actions
        if a.help is not argparse.SUPPRESS
        for s in a.option_strings
    }


def test_every_subcommand_is_its_own_module():
    subs = _subparsers()
    assert set(subs) == set(COMMANDS)
    for name, p in subs.items():
        module = p.get_default("func").__module__
        want = "xrlflight.cli.study" if name == "sweep" else f"xrlflight.cli.{name}".replace(
            "-", "_")
        assert module == want, (name, module)


def test_the_same_option_has_the_same_metavar_everywhere():
    seen: dict[str, dict[str, object]] = {}
    for name, p in _subparsers().items():
        for opt, action in _options(p).items():
            if opt in ("-h", "--help") or action.nargs == 0:
                continue
            seen.setdefault(opt, {})[name] = action.metavar or action.dest.upper()
    # The intended differences: `report`, `tune-pid` and `robustness` write one file, the others
    # a folder.
    assert seen["--out"].pop("report") == "FILE"
    assert seen["--out"].pop("tune-pid") == "FILE"
    assert seen["--out"].pop("robustness") == "FILE"
    for opt, metavars in seen.items():
        assert len(set(metavars.values())) == 1, (opt, metavars)
    assert set(seen["--out"].values()) == {"DIR"}
    assert set(seen["--agent"].values()) == {"NAME|PATH"}
    assert set(seen["--reference"].values()) == {"REF"}


def test_shared_options_have_one_help_text():
    subs = _subparsers()
    with_agent = [n for n, p in subs.items() if "--agent" in _options(p)]
    assert set(with_agent) == {"evaluate", "explain", "verify", "report", "robustness", "demo",
                               "jsbsim"}
    for name in with_agent:
        assert _options(subs[name])["--agent"].help == AGENT_HELP, name
    for opt in ("--no-alarm", "--no-boundary-rule"):
        helps = {_options(p)[opt].help for p in subs.values() if opt in _options(p)}
        assert len(helps) == 1, (opt, helps)
    for opt in ("--json", "--no-figures", "--no-progress"):
        for name, p in subs.items():
            if opt in _options(p):
                assert _options(p)[opt].nargs == 0, (name, opt)  # a plain switch everywhere


@pytest.mark.parametrize(
    ("argv", "dest", "old"),
    [
        (["cliffworld", "--vectorise"], "vectorize", "--vectorise"),
        (["cliffworld", "--quiet"], "no_progress", "--quiet"),
        (["train", "--quiet"], "no_progress", "--quiet"),
    ],
)
def test_old_spellings_still_work_but_are_not_shown(argv, dest, old):
    args = build_parser().parse_args(argv)
    assert getattr(args, dest) is True
    assert getattr(build_parser().parse_args(argv[:1]), dest) is False
    text = _subparsers()[argv[0]].format_help()
    assert old not in text
    assert "--" + dest.replace("_", "-") in text


def test_the_robustness_help_names_every_shipped_case_file():
    from xrlflight.flights.robustness import builtin_case_sets

    sub = next(a for a in build_parser()._subparsers._group_actions if a.choices)
    text = sub.choices["robustness"].format_help()
    for name in builtin_case_sets():
        assert name in text
