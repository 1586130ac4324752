"""The signal-block FMUs under FMPy's own driver (``simulate_fmu``: its extraction, its master),
against the core they wrap."""

from __future__ import annotations

import numpy as np
from fmpy import simulate_fmu

from wdpr.disturbance import disturbance_into
from wdpr.trajectories import prototype_1dof


def test_the_trajectory_fmu_under_simulate_fmu_gives_the_cores_reference_at_each_steps_start(
    fmu_paths,
):
    result = simulate_fmu(
        str(fmu_paths["WDPRTrajectory"]),
        stop_time=0.02,
        step_size=5e-4,
        output_interval=5e-4,
        start_values={"trajectory": "prototype-1dof", "translation_amplitude_m": 0.1},
        output=["Xd[1]", "dXd[1]", "ddXd[1]"],
    )
    # after the step that began at t, the sample at t (the first row: after initialisation)
    t = np.concatenate(([0.0], result["time"][:-1]))
    Xd, dXd, ddXd = prototype_1dof(translation_amplitude_m=0.1).evaluate(t)
    np.testing.assert_allclose(result["Xd[1]"], Xd[:, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(result["dXd[1]"], dXd[:, 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(result["ddXd[1]"], ddXd[:, 0], rtol=1e-12, atol=1e-15)
    assert np.ptp(result["Xd[1]"]) > 0  # it moves


def test_the_disturbance_fmu_under_simulate_fmu_gives_eq_34_of_its_inputs(fmu_paths):
    inputs = {"X[1]": 0.01, "dX[3]": -0.2, "Xd[2]": 0.005}
    result = simulate_fmu(
        str(fmu_paths["WDPRDisturbance"]),
        stop_time=0.005,
        step_size=5e-4,
        start_values={**inputs, "d1": 0.5, "axis_scales[4]": 0.1},
        output=[f"w[{k}]" for k in range(1, 7)],
    )
    vec = {n: np.zeros(6) for n in ("Xd", "dXd", "X", "dX")}
    for name, value in inputs.items():
        vec[name[: name.index("[")]][int(name[-2]) - 1] = value
    expected = np.zeros(6)
    scales = np.array([1.0, 1.0, 1.0, 0.1, 1.0, 1.0])
    disturbance_into(
        vec["Xd"], vec["dXd"], vec["X"], vec["dX"], 0.5, 2.0, 3.0, 0.0, scales, expected
    )
    for k in range(6):
        np.testing.assert_array_equal(result[f"w[{k + 1}]"], expected[k])
