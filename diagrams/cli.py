"""The ``safegrip`` command line: one command, subcommands per task.

safegrip analyze effective-mass [--ur5-params current|pre2019] [--json] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_OUT = Path("safegrip_out")


def _analyze_effective_mass(args: argparse.Namespace) -> int:
    from safegrip.diagrams.effective_mass_study import (
        analyze_effective_mass,
        format_table,
        plot_effective_mass,
    )

    out_dir = Path(args.out) if args.out else DEFAULT_OUT / "effective_mass"
    results = analyze_effective_mass(args.ur5_params)
    payload = {name: r.to_json() for name, r in results.items()}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "effective_mass.json").write_text(
        json.dumps(payload, indent=2, allow_nan=False) + "\n"
    )
    figure = plot_effective_mass(results, out_dir / "effective_mass.png", args.ur5_params)
    if args.json:
        print(json.dumps(payload, allow_nan=False))
    else:
        print(format_table(results, args.ur5_params))
    # Paths go to stderr so that --json output stays machine-readable.
    print(f"wrote {out_dir / 'effective_mass.json'} and {figure}", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="safegrip",
        description="Safe, contact-aware grasping with Drake: analyses, studies and device runs.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    analyze = sub.add_parser("analyze", help="analyses of the models (no simulation)")
    analyze_sub = analyze.add_subparsers(dest="analysis", required=True, metavar="ANALYSIS")
    em = analyze_sub.add_parser(
        "effective-mass",
        help="effective end-point mass of the UR5 + Exploratory Hand (paper Fig. 4)",
        description=(
            "Effective end-point mass (eq. 1-2 of the Exploratory Hand paper) at the Table II "
            "pose for the UR5 alone and the hand variants eh_1dof, eh, eh_added_mass, eh_geared; "
            "prints a table (or JSON) and writes effective_mass.json and effective_mass.png."
        ),
    )
    em.add_argument(
        "--ur5-params",
        choices=("current", "pre2019"),
        default="current",
        help="UR5 inertia parameters: the current URDF (default) or the pre-2019 wrist-radius bug",
    )
    em.add_argument("--json", action="store_true", help="print the headline numbers as JSON")
    em.add_argument(
        "--out", metavar="DIR", help=f"output folder (default: ./{DEFAULT_OUT}/effective_mass)"
    )
    em.set_defaults(func=_analyze_effective_mass)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
