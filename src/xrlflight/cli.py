"""The `xrlflight` command: thin argument parsing that calls the library."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_MODEL_OUT = Path("results/model")


def _cmd_model(args: argparse.Namespace) -> int:
    from xrlflight.experiments import model_checks as mc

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
    for name, path in figures.items():
        print(f"figure ({name.replace('_', ' ')}): {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from xrlflight import __version__

    parser = argparse.ArgumentParser(
        prog="xrlflight",
        description="Explainable RL for flight control through reward decomposition.",
    )
    parser.add_argument("--version", action="version", version=f"xrlflight {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("model", help="aircraft model checks: eigenmodes and verification figures")
    p.add_argument("--json", action="store_true", help="print the modes as JSON")
    p.add_argument("--out", default=str(DEFAULT_MODEL_OUT), help="folder for the figures")
    p.add_argument("--no-figures", action="store_true", help="skip drawing the figures")
    p.set_defaults(func=_cmd_model)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError, FileExistsError) as err:
        # Errors we raise for bad input carry a message meant for the user.
        print(f"xrlflight {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
