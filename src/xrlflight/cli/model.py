"""`xrlflight model`: the aircraft model checks (eigenmodes, trim and step responses).

Thin argument parsing: the checks are :mod:`xrlflight.reports.model_checks`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from xrlflight.cli.common import add_json_option, add_no_figures_option

DEFAULT_OUT = Path("results/model")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `model` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "model", help="aircraft model checks: eigenmodes and verification figures"
    )
    add_json_option(p, "the modes")
    p.add_argument(
        "--out",
        default=str(DEFAULT_OUT),
        metavar="DIR",
        help=f"folder for the figures (default {DEFAULT_OUT})",
    )
    add_no_figures_option(p)
    p.add_argument(
        "--aircraft",
        default="T37",
        metavar="NAME",
        help="the JSBSim aircraft linearised beside the Citation: a JSBSim aircraft name at the "
        "T-37's trim (default T37), or an environment's aircraft at its own trim (c172p, "
        "c172p-linear); 'none' skips it",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from xrlflight.reports import model_checks as mc

    aircraft = None
    if args.aircraft != "none":  # an unknown name is an input error, found before any work
        from xrlflight.envs import jsbsim_sim, registry

        # an environment's aircraft (its own trim), else a JSBSim aircraft at the default trim
        own = (getattr(registry.default_config(args.aircraft), "sim", None)
               if args.aircraft in registry.names() else None)
        aircraft = own or jsbsim_sim.SimConfig(aircraft=args.aircraft)
        try:
            jsbsim_sim.check_config(aircraft)
        except jsbsim_sim.JSBSimError as err:
            raise ValueError(f"--aircraft {args.aircraft}: {err} (or 'none')") from None
    summary = mc.model_summary()
    figures = {}
    if not args.no_figures:
        out = Path(args.out)
        figures["trim_response"] = str(
            mc.plot_response(mc.trim_response(), out / "fig6_1_trim_response.png")
        )
        figures["step_response"] = str(
            mc.plot_response(mc.step_response(), out / "fig6_2_step_response.png")
        )
    summary["figures"] = figures
    if aircraft is not None:
        from xrlflight.envs import jsbsim_linear

        summary["jsbsim"] = jsbsim_linear.mode_table(aircraft)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print("Cessna Citation 500 longitudinal linear model (deviations from trim, SI units)")
    print(mc.format_modes(summary))
    t = summary["trim"]
    print(
        f"trim: h = {t['h_m']:g} m, V = {t['V_m_s']:g} m/s, "
        f"alpha = theta = {t['theta_deg']:g} deg, "
        f"delta_e = {t['delta_e_deg']:g} deg, n = {t['n_g']:g} g"
    )
    if "jsbsim" in summary:
        j = summary["jsbsim"]
        t = j["trim"]
        print()
        print(f"JSBSim {j['aircraft']} linearised at its trim (JSBSim's FGLinearization, "
              "longitudinal part in the same coordinates)")
        print(mc.format_modes(j))
        print(
            f"trim: h = {t['h_m']:.1f} m, V = {t['V_m_s']:.2f} m/s, "
            f"alpha = {t['alpha_deg']:.3f} deg, theta = {t['theta_deg']:.3f} deg, "
            f"delta_e = {t['delta_e_deg']:.3f} deg, n = {t['n_g']:.4f} g"
        )
    for name, path in figures.items():
        print(f"figure ({name.replace('_', ' ')}): {path}")
    return 0
