"""FmuComponent's lean per-step calls read what FMPy's own getters read, of every type."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.fmu_component import FmuComponent


def _fmpy_outputs(comp: FmuComponent) -> np.ndarray:
    """Every output through FMPy's API (its own argument conversion), in output order."""
    values = []
    for name in comp.outputs:
        var = comp.variables[name]
        getter = {"Real": comp._fmu.getReal, "Integer": comp._fmu.getInteger, "Boolean": comp._fmu.getBoolean}[var.type]
        values.append(float(getter([var.valueReference])[0]))
    return np.array(values)


@pytest.mark.parametrize("limit_N_m, saturated", [(100.0, 0.0), (1e-4, 1.0)])
def test_controller_outputs_of_every_type_match_fmpys_getters(built_fmus, limit_N_m, saturated):
    comp = FmuComponent("controller", built_fmus["RBFAdaptivePD"], {"torque_limit_N_m": limit_N_m})
    comp.initialize(0.0)
    try:
        rng = np.random.default_rng(5)
        pose = {"X[3]": -0.582, "Xd[3]": -0.582}
        base = np.array([pose.get(n, 0.0) for n in comp.inputs])
        for k in range(5):
            comp.in_values[:] = base + 1e-3 * rng.normal(size=len(comp.inputs))
            comp.advance(k * 1e-3, 1e-3)
            np.testing.assert_array_equal(comp.out_values, _fmpy_outputs(comp))
        flags = {n: comp.out_values[comp.outputs.index(n)] for n in ("saturated", "tensions_feasible")}
        assert flags == {"saturated": saturated, "tensions_feasible": 1.0}  # each flag in its own place
    finally:
        comp.terminate()


def test_plant_outputs_of_every_type_match_fmpys_getters_while_wires_go_slack(built_fmus):
    comp = FmuComponent("plant", built_fmus["WDPRPlant"], {"wire_model": "elastic"})
    comp.initialize(0.0)
    try:
        hold = np.array([comp.out_values[comp.outputs.index(f"tau_hold[{i}]")] for i in range(1, 9)])
        comp.in_values[[comp.inputs.index(f"tau[{i}]") for i in range(1, 9)]] = hold
        comp.in_values[comp.inputs.index("tau[3]")] = -0.05  # drive 3 pays out wire hard
        slack = []
        for k in range(40):
            comp.advance(k * 1e-3, 1e-3)
            np.testing.assert_array_equal(comp.out_values, _fmpy_outputs(comp))
            slack.append(comp.out_values[comp.outputs.index("n_slack")])
        assert max(slack) >= 1  # the Integer output was exercised with values other than 0
    finally:
        comp.terminate()
