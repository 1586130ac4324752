import numpy as np
import pytest

from tests.core.test_tension import lp_feasible
from wdpr.design import PLAN_HALF_X_M, PLAN_HALF_Y_M
from wdpr.feasibility import trajectory_feasibility
from wdpr.geometry import load_geometry
from wdpr.kinematics import structure_matrix
from wdpr.model import build_model
from wdpr.params import with_overrides
from wdpr.platform import wrench_demand
from wdpr.trajectories import paper_6dof, prototype_1dof


@pytest.mark.parametrize("geometry", ["table1", "table1-corrected", "feasible"])
@pytest.mark.parametrize("mass_kg", [1.0, 5.0])
@pytest.mark.parametrize("trajectory", [paper_6dof(), prototype_1dof()], ids=lambda t: t.name)
def test_feasible_share_agrees_with_independent_lp(params, geometry, mass_kg, trajectory):
    model = build_model(
        load_geometry(geometry), with_overrides(params, {"end_effector.mass_kg": mass_kg})
    )
    report = trajectory_feasibility(model, trajectory, 5.0, 500.0, samples=73)
    X, dX, ddX = trajectory.evaluate(report.times_s)
    lp = [
        lp_feasible(
            structure_matrix(model.frame_points_m, model.platform_points_m, X[k]),
            wrench_demand(X[k], dX[k], ddX[k], np.zeros(6), model),
            5.0,
            500.0,
        )
        for k in range(len(report.times_s))
    ]
    np.testing.assert_array_equal(report.margins_N >= 0.0, lp)


def test_paper_geometry_shares_match_errata(params):
    """ERRATA.md measured 0 / 14 % (printed, 1-DOF) and 14 / 57 % (corrected) at 5 kg."""
    heavy = with_overrides(params, {"end_effector.mass_kg": 5.0})
    shares = {
        g: trajectory_feasibility(
            build_model(load_geometry(g), heavy), prototype_1dof(), 5.0, 500.0
        ).feasible_share
        for g in ("table1", "table1-corrected")
    }
    assert shares["table1"] == pytest.approx(0.14, abs=0.02)
    assert shares["table1-corrected"] == pytest.approx(0.57, abs=0.02)


def test_feasible_geometry_fits_the_tunnel_frame_and_holds_the_prototype_path(params):
    geometry = load_geometry("feasible")
    assert np.all(np.abs(geometry.frame_points_m[:, 0]) <= PLAN_HALF_X_M + 1e-12)
    assert np.all(np.abs(geometry.frame_points_m[:, 1]) <= PLAN_HALF_Y_M + 1e-12)
    model = build_model(geometry, params)
    one = trajectory_feasibility(
        model, prototype_1dof(), params.wire.tension_min_N, params.wire.tension_max_N
    )
    assert one.feasible_share == 1.0
    six = trajectory_feasibility(
        model, paper_6dof(), params.wire.tension_min_N, params.wire.tension_max_N
    )
    paper = trajectory_feasibility(
        build_model(load_geometry("table1-corrected"), params), paper_6dof(), 5.0, 500.0
    )
    assert six.feasible_share > paper.feasible_share
