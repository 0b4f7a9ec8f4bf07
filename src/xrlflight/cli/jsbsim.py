"""`xrlflight jsbsim`: an agent's pitch task on the JSBSim aircraft, nonlinear and linearised.

Flies the agent (default: the shipped autopilot) through a suite on its own environment, on
the linearised JSBSim aircraft and on the nonlinear one, and prints one line each.
`--export FILE` writes the agent with its task moved to the nonlinear aircraft, so that
`explain`, `verify` and `report --agent FILE` run on it.
"""

from __future__ import annotations

import argparse
import json
import time

from xrlflight.cli.common import add_agent_option, add_json_option


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "jsbsim", help="an agent on the nonlinear JSBSim aircraft and on its linearisation"
    )
    add_agent_option(p)
    p.add_argument("--suite", default="pitch-family", metavar="NAME",
                   help="the evaluation suite (default pitch-family)")
    p.add_argument("--aircraft", default=None, metavar="NAME",
                   help="the JSBSim aircraft to fly (default: the agent's own where its task "
                        "names one, else T37)")
    p.add_argument("--export", default=None, metavar="FILE",
                   help="write the agent moved to the nonlinear aircraft (an agent file .npz)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --export file")
    add_json_option(p, "the summaries")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    import contextlib
    from pathlib import Path

    from xrlflight.cli.common import load_agent_with_hint
    from xrlflight.common.files import check_new_file, folder_lock

    if args.export is not None:  # refused before any flight, and held while flying
        check_new_file(args.export, option="--export", suffixes=(".npz",),
                       overwrite=args.overwrite, what="agent file")
        from xrlflight.runs.run_folder import is_run_file

        if is_run_file(Path(args.export)):
            raise ValueError(f"--export {args.export} is a file of the run in "
                             f"{Path(args.export).parent}; export to a file outside run folders")
    elif args.overwrite:
        raise ValueError("--overwrite replaces the --export file: give --export FILE")
    lock = folder_lock(Path(args.export).parent) if args.export else contextlib.nullcontext()
    with lock:
        agent = load_agent_with_hint(args.agent)
        if args.export is not None:  # again, under the lock (another writer may have been),
            # with the space the moved agent takes (about its own file's): a full disk is
            # refused before the flights, not after them
            check_new_file(args.export, option="--export", suffixes=(".npz",),
                           overwrite=args.overwrite, what="agent file",
                           need_bytes=2 * Path(agent.path).stat().st_size if agent.path else 0)
        return _fly(args, agent)


def _fly(args: argparse.Namespace, agent) -> int:
    from xrlflight.envs import jsbsim_sim
    from xrlflight.flights import jsbsim_transfer as jt
    from xrlflight.flights.suites import load_suite

    suite = load_suite(args.suite)
    own_sim = getattr(agent.config.env_config, "sim", None)
    aircraft = args.aircraft or (own_sim.aircraft if own_sim is not None else "T37")
    pair = jt.aircraft_targets(aircraft)
    if pair is not None:  # a registered aircraft: its own trim, or the agent's where it is its
        linear, nonlinear = pair
        sim_config = own_sim if own_sim is not None and own_sim.aircraft == aircraft else None
    else:  # another JSBSim aircraft: the T-37's environments at the default trim
        linear, nonlinear = "jsbsim-linear", "jsbsim"
        sim_config = jsbsim_sim.SimConfig(aircraft=aircraft)
        try:
            jsbsim_sim.check_config(sim_config)
        except jsbsim_sim.JSBSimError as err:
            raise ValueError(f"--aircraft {aircraft}: {err}") from None
    # the models other than the agent's own (an agent of a linearised aircraft: the nonlinear
    # one only)
    moved = {t: jt.moved_agent(agent, t, sim_config) for t in (linear, nonlinear)
             if t != agent.spec.name}
    out = {}
    for name, a in (("own: " + agent.spec.name, agent), *moved.items()):
        t0 = time.perf_counter()
        s = jt.summarise(jt.fly_profiles(a, list(suite.profiles)))
        s["wall_s"] = time.perf_counter() - t0
        out[name] = s
        if not args.json:
            print(jt.format_summary(name, s) + f" [{s['wall_s']:.1f} s]", flush=True)
    if args.export:
        jt.export_moved(agent, args.export, nonlinear, sim_config)
        if not args.json:
            print(f"agent on the nonlinear aircraft: {args.export}")
    if args.json:
        print(json.dumps(out, indent=2))
    return 0
