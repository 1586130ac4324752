"""Re-run the optimisation behind wdpr/data/geometry/feasible.toml and rewrite that file.

    python scripts/design_feasible_geometry.py [--seed 1] [--maxiter 40]

Takes a few minutes on two cores. The file it writes records the seed and the shares reached.
"""

from __future__ import annotations

import argparse
import time

from wdpr.design import design_feasible_frame
from wdpr.geometry import GEOMETRY_DIR, load_geometry
from wdpr.model import build_model
from wdpr.params import load_physical_params


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--maxiter", type=int, default=40)
    args = parser.parse_args()
    params = load_physical_params()
    corrected = load_geometry("table1-corrected")
    start = time.perf_counter()
    result = design_feasible_frame(
        build_model(corrected, params),
        corrected,
        params.wire.tension_min_N,
        params.wire.tension_max_N,
        seed=args.seed,
        maxiter=args.maxiter,
    )
    elapsed = time.perf_counter() - start
    a1, b1, z1, a2, b2, z2 = result.parameters
    lines = [
        'name = "feasible"',
        'description = """Our own design: frame corners (+/-a, +/-b, z) in two groups of four, wires 1-4 at \\',
        f"({a1:.3f}, {b1:.3f}, {z1:.3f}) m and wires 5-8 at ({a2:.3f}, {b2:.3f}, {z2:.3f}) m, Table 1's \\",
        "wire-to-corner pairing and the table1-corrected platform points. Chosen by wdpr.design to \\",
        f"maximise the tension-feasible share of eq. (36) for {params.end_effector.mass_kg:g} kg and \\",
        f"{params.wire.tension_min_N:g} N <= T <= {params.wire.tension_max_N:g} N: it reaches \\",
        (
            f"{100 * result.share_6dof:.1f} % of eq. (36) and {100 * result.share_1dof:.1f} % of "
            'the prototype 1-DOF path."""'
        ),
        (
            f'source = "scripts/design_feasible_geometry.py --seed {args.seed} --maxiter {args.maxiter} '
            f'({result.evaluations} evaluations, {elapsed:.0f} s)"'
        ),
        "",
        "# One [[wire]] per wire i = 1..8: B_i (frame, world axes, z up) and P_i (platform, body axes).",
    ]
    for b, p in zip(result.frame_points_m, corrected.platform_points_m, strict=True):
        lines += [
            "[[wire]]",
            f"frame_point_m = [{b[0]:.4f}, {b[1]:.4f}, {b[2]:.4f}]",
            f"platform_point_m = [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}]",
        ]
    (GEOMETRY_DIR / "feasible.toml").write_text("\n".join(lines) + "\n")
    print(
        f"6-DOF share {result.share_6dof:.3f}, 1-DOF share {result.share_1dof:.3f}, "
        f"{result.evaluations} evaluations in {elapsed:.0f} s"
    )


if __name__ == "__main__":
    main()
