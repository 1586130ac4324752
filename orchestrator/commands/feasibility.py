"""``wdpr-cosim feasibility``: can wires within their tension bounds hold the trajectory?"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

import numpy as np

from orchestrator.commands.arguments import LazyChoices
from wdpr.geometry import available_geometries, load_geometry
from wdpr.params import load_physical_params, with_overrides

if TYPE_CHECKING:
    from wdpr.feasibility import FeasibilityReport


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "feasibility",
        help="tension feasibility of a trajectory (all geometries when none is named)",
        description="Feasible share of the trajectory (LP tension margin >= 0 at each sample), the "
        "minimum tension margin and the condition-number range of the structure matrix.",
    )
    p.add_argument(
        "--geometry", choices=available_geometries(), help="geometry variant (default: all)"
    )
    p.add_argument(
        "--trajectory",
        choices=LazyChoices(_trajectory_names),
        metavar="NAME",  # a metavar of the choices would list them now
        help="trajectory: %(choices)s (default: all)",
    )
    p.add_argument(
        "--mass", type=float, metavar="KG", help="end-effector mass (default: parameter file)"
    )
    p.add_argument(
        "--t-min", type=float, metavar="N", help="lowest allowed tension (default: parameter file)"
    )
    p.add_argument(
        "--t-max", type=float, metavar="N", help="highest allowed tension (default: parameter file)"
    )
    p.add_argument("--samples", type=int, default=361, help="samples per period (default 361)")
    p.add_argument(
        "--attitude-amplitude-deg", type=float, help="attitude amplitude of paper-6dof (default 30)"
    )
    p.add_argument(
        "--attitude-scan",
        action="store_true",
        help="also scan the attitude amplitudes (0..60 deg) at which paper-6dof is 100%% feasible",
    )
    p.set_defaults(handler=run)


def _trajectory_names() -> list[str]:
    from wdpr.trajectories import TRAJECTORIES

    return list(TRAJECTORIES)


def run(args: argparse.Namespace) -> int:
    # here, not at the top: every other command builds this parser too (numba's kernels, scipy's
    # LP solver)
    from wdpr.feasibility import fully_feasible_attitude_ranges_rad, trajectory_feasibility
    from wdpr.model import build_model
    from wdpr.trajectories import TRAJECTORIES, trajectory_by_name

    params = load_physical_params()
    if args.mass is not None:
        params = with_overrides(params, {"end_effector.mass_kg": args.mass})
    t_min = params.wire.tension_min_N if args.t_min is None else args.t_min
    t_max = params.wire.tension_max_N if args.t_max is None else args.t_max
    geometries = [args.geometry] if args.geometry else available_geometries()
    trajectories = [args.trajectory] if args.trajectory else sorted(TRAJECTORIES)
    print(
        f"mass {params.end_effector.mass_kg:g} kg, {t_min:g} N <= T <= {t_max:g} N, "
        f"{args.samples} samples per period, gravity along -z"
    )
    header = f"{'geometry':<18} {'trajectory':<15} {'feasible':>9} {'min margin':>11} {'cond(S) range':>17}"
    print(header)
    print("-" * len(header))
    for name in geometries:
        model = build_model(load_geometry(name), params)
        for traj_name in trajectories:
            amplitudes = {}
            if traj_name == "paper-6dof" and args.attitude_amplitude_deg is not None:
                amplitudes["attitude_amplitude_rad"] = np.deg2rad(args.attitude_amplitude_deg)
            report = trajectory_feasibility(
                model, trajectory_by_name(traj_name, **amplitudes), t_min, t_max, args.samples
            )
            print(_row(name, report))
        if args.attitude_scan:
            ranges = fully_feasible_attitude_ranges_rad(model, t_min, t_max, samples=args.samples)
            text = (
                ", ".join(f"{np.rad2deg(lo):.0f}..{np.rad2deg(hi):.0f} deg" for lo, hi in ranges)
                or "none"
            )
            print(
                f"{'':<18} paper-6dof 100 % feasible at attitude amplitudes: {text} (1 deg scan of 0..60)"
            )
    return 0


def _row(geometry: str, report: FeasibilityReport) -> str:
    lo, hi = report.condition_range
    verdict = f"{100 * report.feasible_share:8.1f}%"
    return f"{geometry:<18} {report.trajectory:<15} {verdict:>9} {report.min_margin_N:9.2f} N {lo:8.1f}..{hi:<7.1f}"
