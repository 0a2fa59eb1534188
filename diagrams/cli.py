"""The ``safegrip`` command line: one command, subcommands per task.

safegrip analyze effective-mass [--ur5-params current|pre2019] [--json] [--out DIR]
safegrip study cern-task [--trials N] [--seed S] [--ranges bench|stress] [--quick] [--json]
                         [--out DIR]
safegrip study impact [--quick] [--json] [--out DIR] [--params YAML]
safegrip study tipping-mass [--quick] [--json] [--out DIR]
safegrip study grasp-primitive [--seed S] [--quick] [--json] [--out DIR]
safegrip study cabinet [--trials N] [--seed S] [--quick] [--meshcat] [--json] [--out DIR]
safegrip study localization [--trials N] [--seed S] [--quick] [--json] [--out DIR]
safegrip study localization-synthetic [--trials N] [--seed S] [--quick] [--json] [--out DIR]
safegrip study shift-topple [--ur5-params current|pre2019] [--quick] [--json] [--out DIR]
safegrip calibrate slip-threshold [--trials N] [--seed S] [--quick] [--json] [--out DIR]
safegrip calibrate force-reference [--repetitions N] [--json] [--out DIR]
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


def _print_result(args: argparse.Namespace, payload: dict, table: str, paths: list) -> None:
    """``--json``: only the JSON on stdout; otherwise the table. Paths go to stderr."""
    if args.json:
        print(json.dumps(payload, allow_nan=False))
    else:
        print(table)
    print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr)


def _study_cern_task(args: argparse.Namespace) -> int:
    from safegrip.diagrams.cern_study import study_main

    out_dir = Path(args.out) if args.out else DEFAULT_OUT / "cern_task"
    trials = args.trials if args.trials is not None else (2 if args.quick else 20)
    summary = study_main(trials, args.seed, out_dir, progress=not args.json, ranges=args.ranges)
    rows = [
        f"CERN plug/unplug tasks, {args.ranges} connectors, {trials} trials per task and"
        f" condition (seed {args.seed})"
    ]
    for name in ("with_modules", "without_modules"):
        s = summary[name]
        rows.append(
            f"{name:<16} success {100 * s['success_rate']:5.1f} % of {s['trials']}"
            f"  (unplug {100 * s['unplug']['success_rate']:.0f} %,"
            f" plug {100 * s['plug']['success_rate']:.0f} %)"
        )
    rows.append(f"wall time {summary['wall_time_s']:.0f} s")
    paths = [
        out_dir / n for n in ("cern_task.json", "cern_task_trials.csv", "cern_task_unplug.png")
    ]
    _print_result(args, summary, "\n".join(rows), paths)
    return 0


def _study_tipping_mass(args: argparse.Namespace) -> int:
    from safegrip.diagrams.tipping_mass_study import tipping_main

    out_dir = Path(args.out) if args.out else DEFAULT_OUT / "tipping_mass"
    r = tipping_main(out_dir, quick=args.quick, progress=not args.json)
    rows = [
        "Largest end-point mass that does not tip the Table I box at 0.5 m/s"
        f" (restitution {r['restitution']:.2f} from Hunt-Crossley d = "
        f"{r['dissipation_s_per_m']:.3f} s/m)",
        f"passive (soft impedance)      {1e3 * r['passive_kg']:6.1f} g   (paper 84 g)",
        f"reactive, no latency          {1e3 * r['reactive_kg']:6.1f} g   (paper 105 g)",
    ]
    rows += [
        f"reactive, {1e3 * c['latency_s']:4.1f} ms latency     {1e3 * c['m_eff_kg']:6.1f} g"
        for c in r["reactive_latency_curve"][1:]
    ]
    rows.append(f"wall time {r['wall_time_s']:.0f} s")
    paths = [out_dir / "tipping_mass.json", out_dir / "tipping_mass.png"]
    _print_result(args, r, "\n".join(rows), paths)
    return 0


def _study_shift_topple(args: argparse.Namespace) -> int:
    from safegrip.diagrams.shift_topple_study import shift_topple_main

    out_dir = Path(args.out) if args.out else DEFAULT_OUT / "shift_topple"
    r = shift_topple_main(out_dir, args.quick, args.ur5_params, progress=not args.json)
    m = r["m_eff_kg"]
    rows = [
        "Max. contact speed without failure [mm/s] (cap 200 = limited by robot); paper in ()",
        f"m_eff: EH {1e3 * m['eh']:.0f} g, EH geared {1e3 * m['eh_geared']:.0f} g"
        f" (UR5 parameters {r['ur5_parameters']})",
    ]
    for set_name, objects in r["results"].items():
        for obj, conds in objects.items():
            paper = r["paper_mm_s"][set_name].get(obj, {})
            cells = []
            for cond, c in conds.items():
                ref = paper.get(cond, "-") if cond in paper else "-"
                ref = "cap" if cond in paper and ref is None else ref
                cells.append(f"{cond} {c['max_speed_mm_s']:.0f} ({ref})")
            rows.append(f"{set_name:<12} {obj:<15} " + ", ".join(cells))
    rows.append(f"wall time {r['wall_time_s']:.0f} s")
    paths = [out_dir / "shift_topple.json", out_dir / "shift_topple.png"]
    _print_result(args, r, "\n".join(rows), paths)
    return 0


def _study_impact(args: argparse.Namespace) -> int:
    from safegrip.diagrams import impact_study

    return impact_study.run(args)


def _study_grasp_primitive(args: argparse.Namespace) -> int:
    from safegrip.diagrams.grasp_primitive_study import grasp_main

    out_dir = Path(args.out) if args.out else DEFAULT_OUT / "grasp_primitive"
    r = grasp_main(out_dir, args.quick, args.seed, progress=not args.json)
    rows = [f"Contact-first grasp of a 141 g spice bottle, {r['runs']} runs (seed {r['seed']})"]
    rows += [f"placement {k:<12} success {100 * v['success_rate']:5.1f} %"
             + (f"  ({'; '.join(v['failures'])})" if v["failures"] else "")
             for k, v in r["placements"].items()]  # fmt: skip
    shift, t = r["mean_shift_mm"], r["mean_contact_to_grasp_s"]
    rows.append(
        f"mean object shift {shift:.2f} mm (paper 0.83); contact to grasp {t:.2f} s (paper 1.74)"
        if shift is not None
        else "no successful grasp"
    )
    rows.append(f"wall time {r['wall_time_s']:.0f} s")
    _print_result(args, r, "\n".join(rows), [out_dir / "grasp_primitive.json"])
    return 0


def _study_cabinet(args: argparse.Namespace) -> int:
    from safegrip.diagrams.cabinet_study import cabinet_main

    out_dir = Path(args.out) if args.out else DEFAULT_OUT / "cabinet"
    r = cabinet_main(out_dir, args.trials, args.seed, args.quick, args.meshcat, not args.json)
    rows = [
        f"Cabinet demonstration: {r['trials']} random layouts of 60/140/250 g bottles "
        f"(seed {r['seed']}): success {100 * r['success_rate']:.0f} % (goal >= 90 %)"
    ]
    for k, run in enumerate(r["runs"]):
        forces = ", ".join(f"{f:.2f}" for f in run["push_forces_N"])
        rows.append(f"layout {k}: found {run['found']}, push forces [{forces}] N, "
                    f"{'grasped the lightest' if run['success'] else run['reason']}")  # fmt: skip
    rows.append(f"wall time {r['wall_time_s']:.0f} s")
    paths = [out_dir / n for n in ("cabinet.json", "cabinet.png")]
    paths += [out_dir / "cabinet.html"] if args.meshcat else []
    _print_result(args, r, "\n".join(rows), paths)
    return 0


def _study_localization(args: argparse.Namespace) -> int:
    from safegrip.diagrams.localization_study import localization_main

    out_dir = Path(args.out) if args.out else DEFAULT_OUT / "localization"
    trials = args.trials if args.trials is not None else (5 if args.quick else 20)
    r = localization_main(out_dir, trials, args.seed, args.quick)
    rows = [f"Contact localisation with the Drake hand's sensors, {trials} seeds, "
            f"{r['setup']['updates']} updates; paper in ()"]  # fmt: skip
    for m in ("proprioception", "tactile", "hybrid"):
        f, s = r[m]["final_error_mm"], r[m]["steps_to_2mm"]
        rows.append(
            f"{m:<15} final {f['median']:.2f} / {f['max']:.2f} mm"
            f" ({r['paper']['final_error_mm'][m]}), steps to 2 mm {s['median']} / {s['max']}"
            f" ({r['paper']['steps_to_2mm'][m]}), diverged {r[m]['diverged']}"
        )
    rows.append(f"wall time {r['wall_time_s']:.0f} s")
    paths = [out_dir / "localization.json", out_dir / "localization.png"]
    _print_result(args, r, "\n".join(rows), paths)
    return 0


def _study_localization_synthetic(args: argparse.Namespace) -> int:
    from safegrip.diagrams import localization_synthetic

    return localization_synthetic.run(args)


def _calibrate_force_reference(args: argparse.Namespace) -> int:
    from safegrip.diagrams.force_reference_bench import bench_main

    out_dir = Path(args.out) if args.out else DEFAULT_OUT / "force_reference"
    result = bench_main(out_dir, args.repetitions, progress=not args.json)
    rows = ["Force reference F_d (mean FSR grip force over plug + unplug repetitions)"]
    rows += [f"{label:<16}{force:6.2f} N" for label, force in result["forces_N"].items()]
    _print_result(args, result, "\n".join(rows), [result["file"]])
    return 0


def _calibrate_slip_threshold(args: argparse.Namespace) -> int:
    from safegrip.diagrams import slip_calibration

    return slip_calibration.run(args)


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

    study = sub.add_parser("study", help="simulated experiments of the papers")
    study_sub = study.add_subparsers(dest="study", required=True, metavar="STUDY")
    cern = study_sub.add_parser(
        "cern-task",
        help="plug/unplug a fibre connector with and without the touch/slip modules (paper 000)",
        description=(
            "Simulates the CERN paper's plug-in and unplug tasks with the FSR touch-and-slip "
            "detector and force-and-slip controller, and with an operator's fixed grip, over "
            "randomised connector properties; prints success rates, writes a CSV of the trials, "
            "cern_task.json and a Fig. 8-style plot of one unplugging run."
        ),
    )
    cern.add_argument("--trials", type=int, help="trials per task and condition (default 20)")
    cern.add_argument("--seed", type=int, default=0, help="random seed of the trial draws")
    cern.add_argument("--quick", action="store_true", help="2 trials per task (for tests)")
    cern.add_argument(
        "--ranges",
        choices=("bench", "stress"),
        default="bench",
        help="connector variation: the paper's bench connector (part-to-part, default) or wide",
    )
    cern.add_argument("--json", action="store_true", help="print the headline numbers as JSON")
    cern.add_argument(
        "--out", metavar="DIR", help=f"output folder (default ./{DEFAULT_OUT}/cern_task)"
    )
    cern.set_defaults(func=_study_cern_task)

    tip = study_sub.add_parser(
        "tipping-mass",
        help="largest end-point mass that does not tip a tall box (paper 003, Table I)",
        description=(
            "The Table I study: a finger of effective mass m_eff hits a 270 g, 55 x 260 mm box at "
            "0.5 m/s; finds by bisection the largest m_eff that does not tip it, passive and with "
            "the finger pulled away after contact (over detection latency)."
        ),
    )
    tip.add_argument(
        "--seed", type=int, default=0, help="accepted for uniformity: the study is deterministic"
    )
    tip.add_argument("--quick", action="store_true", help="two latencies, coarse bisection")
    tip.add_argument("--json", action="store_true", help="print the headline numbers as JSON")
    tip.add_argument(
        "--out", metavar="DIR", help=f"output folder (default ./{DEFAULT_OUT}/tipping_mass)"
    )
    tip.set_defaults(func=_study_tipping_mass)

    impact = study_sub.add_parser(
        "impact",
        help="peak impact force vs speed for the five grippers of paper 003, Fig. 5",
        description=(
            "The UR5 carries each gripper at constant speed into a sensorised peg that breaks "
            "away at 14 N: EH, EH + 200 g, EH geared, a Robotiq-like gripper, and that gripper "
            "with wrist F/T contact detection; peak forces, impulse vs effective mass, and the "
            "reduced (rigid body of m_eff) model."
        ),
    )
    from safegrip.diagrams import impact_study

    impact_study.add_arguments(impact)
    impact.set_defaults(func=_study_impact)

    gp = study_sub.add_parser(
        "grasp-primitive",
        help="the contact-first grasp of a spice bottle placed on a grid (paper 003, III-C)",
        description=(
            "The Exploratory Hand on a planar gantry approaches a 141 g spice bottle until the "
            "finger is displaced, puts the rigid thumb at the contact point and closes the "
            "finger; 3 x 3 placements 2 cm apart, 5 runs each. Success per placement, the "
            "bottle's shift and the time from contact to grasp."
        ),
    )
    gp.add_argument("--seed", type=int, default=0, help="seed of the placement errors")
    gp.add_argument("--quick", action="store_true", help="the centre placement, 2 runs")
    gp.add_argument("--json", action="store_true", help="print the headline numbers as JSON")
    gp.add_argument(
        "--out", metavar="DIR", help=f"output folder (default ./{DEFAULT_OUT}/grasp_primitive)"
    )
    gp.set_defaults(func=_study_grasp_primitive)

    cab = study_sub.add_parser(
        "cabinet",
        help="sweep, localise, weigh by pushing, grasp the lightest (paper 003, III-E)",
        description=(
            "The cabinet demonstration: the hand sweeps a row of three bottles of different "
            "masses, localises each with the particle filter, pushes it and records the force, "
            "then grasps the lightest; success over random layouts, a top-view PNG and, with "
            "--meshcat, a Meshcat StaticHtml recording of the first run."
        ),
    )
    cab.add_argument("--trials", type=int, default=10, help="random layouts (default 10)")
    cab.add_argument("--seed", type=int, default=0, help="seed of the layouts")
    cab.add_argument("--quick", action="store_true", help="one layout")
    cab.add_argument("--meshcat", action="store_true", help="record the first run to cabinet.html")
    cab.add_argument("--json", action="store_true", help="print the headline numbers as JSON")
    cab.add_argument(
        "--out", metavar="DIR", help=f"output folder (default ./{DEFAULT_OUT}/cabinet)"
    )
    cab.set_defaults(func=_study_cabinet)

    drake_loc = study_sub.add_parser(
        "localization",
        help="contact particle filter on the Fig. 8 experiment with the Drake hand (paper 003)",
        description=(
            "The hand touches a spice bottle and rolls the contact along its finger (0.2 rad "
            "sine); proprioceptive and taxel measurements from the simulation feed the "
            "ContactParticleFilter with the three measurement models; final error and steps to "
            "2 mm over seeds (median and worst), and a Fig. 8-style plot."
        ),
    )
    drake_loc.add_argument("--trials", type=int, help="filter seeds (default 20, --quick 5)")
    drake_loc.add_argument("--seed", type=int, default=0, help="first seed")
    drake_loc.add_argument("--quick", action="store_true", help="4 s of rolling, 5 seeds")
    drake_loc.add_argument("--json", action="store_true", help="print the headline numbers as JSON")
    drake_loc.add_argument(
        "--out", metavar="DIR", help=f"output folder (default ./{DEFAULT_OUT}/localization)"
    )
    drake_loc.set_defaults(func=_study_localization)

    loc = study_sub.add_parser(
        "localization-synthetic",
        help="contact particle filter on the Fig. 8 experiment in idealised 2-D geometry (003)",
        description=(
            "The ContactParticleFilter localises a cylinder from contacts of a finger that rolls "
            "along it (0.2 rad sine), with proprioceptive, tactile and hybrid measurements drawn "
            "from exact 2-D geometry plus noise (not yet from the Drake hand's sensors): final "
            "error and steps to 2 mm over seeds, and a Fig. 8-style plot."
        ),
    )
    from safegrip.diagrams import localization_synthetic

    localization_synthetic.add_arguments(loc)
    loc.set_defaults(func=_study_localization_synthetic)

    st = study_sub.add_parser(
        "shift-topple",
        help="fastest contact that neither shifts nor topples an object (paper 003, Fig. 6)",
        description=(
            "Table III objects pushed at half height on wood (failure: > 2 mm shift) and near "
            "the top on a rubber mat (failure: toppled) by EH, EH geared and EH reactive; "
            "bisection on the speed up to the robot's 200 mm/s."
        ),
    )
    st.add_argument("--ur5-params", choices=("current", "pre2019"), default="current",
                    help="UR5 parameters behind the conditions' effective masses")  # fmt: skip
    st.add_argument(
        "--seed", type=int, default=0, help="accepted for uniformity: the study is deterministic"
    )
    st.add_argument("--quick", action="store_true", help="two objects, coarse bisection")
    st.add_argument("--json", action="store_true", help="print the headline numbers as JSON")
    st.add_argument(
        "--out", metavar="DIR", help=f"output folder (default ./{DEFAULT_OUT}/shift_topple)"
    )
    st.set_defaults(func=_study_shift_topple)

    calibrate = sub.add_parser("calibrate", help="derive parameters from simulated bench tests")
    calibrate_sub = calibrate.add_subparsers(dest="calibration", required=True, metavar="WHAT")
    slip = calibrate_sub.add_parser(
        "slip-threshold",
        help="ROC of the FSR slip detector on simulated labelled grasps; picks alpha and delta",
    )
    from safegrip.diagrams import slip_calibration

    slip_calibration.add_arguments(slip)
    slip.set_defaults(func=_calibrate_slip_threshold)
    force = calibrate_sub.add_parser(
        "force-reference",
        help="the force reference table from simulated plug/unplug repetitions (paper 000, 2.2)",
    )
    force.add_argument("--repetitions", type=int, default=3, help="per task and connector")
    force.add_argument("--json", action="store_true", help="print the result as JSON")
    force.add_argument(
        "--out", metavar="DIR", help=f"output folder (default ./{DEFAULT_OUT}/force_reference)"
    )
    force.set_defaults(func=_calibrate_force_reference)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
