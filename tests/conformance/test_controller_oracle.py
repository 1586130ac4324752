"""Oracle: the controller FMU's outputs equal a direct call of wdpr.controller.control_step."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conformance.conftest import CASES
from tests.conformance.harness import Loaded
from wdpr.controller import control_step, make_gains
from wdpr.controller_options import PAPER_KD, PAPER_KP
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.params import load_physical_params, with_overrides
from wdpr.uncertainty import new_memory

OUTPUT_GROUPS = ("tau", "T_cmd", "z_hat", "e", "zeta")


@pytest.mark.parametrize(
    "mode, handling", [("rbf_pd", "bounded"), ("rbf_pd", "pseudo_inverse"), ("pd", "bounded")]
)
def test_controller_fmu_outputs_equal_a_direct_core_call(fmu_paths, mode, handling):
    inst = (
        Loaded(fmu_paths["RBFAdaptivePD"])
        .instantiate()
        .init(
            {
                "mode": mode,
                "tension_handling": handling,
                "nominal_mass_kg": 1.7,
                "motor_damping_N_m_s_per_rad": 0.05,
            }
        )
    )
    case = CASES["RBFAdaptivePD"]
    params = with_overrides(load_physical_params(), {"end_effector.mass_kg": 1.7})
    model = build_model(load_geometry("feasible"), params)
    gains = make_gains(
        PAPER_KP,
        PAPER_KD,
        50.0,
        2e-3,
        2e-2,
        np.full(5, 0.05),
        20.0,
        0.0,
        0.64,
        mode,
        handling,
        5.0,
        500.0,
        True,
        1.0,
        0.05,
    )
    xi, memory = np.zeros((5, 6)), new_memory()
    out = {g: np.zeros(8 if g in ("tau", "T_cmd") else 6) for g in OUTPUT_GROUPS}
    names = [f"{g}[{i + 1}]" for g in OUTPUT_GROUPS for i in range(len(out[g]))]
    memo: dict = {}
    t, h = 0.0, case.step_s
    for _ in range(100):
        values = case.inputs(inst, t, memo)
        inst.fmu.setReal(inst.refs(values), list(values.values()))
        inst.fmu.doStep(t, h)
        vec = {
            k: np.array([values[f"{k}[{i}]"] for i in range(1, 7)])
            for k in ("Xd", "dXd", "ddXd", "X", "dX")
        }
        vec["dtheta"] = np.array([values[f"dtheta[{i}]"] for i in range(1, 9)])
        saturated, feasible, _, _, _ = control_step(
            vec["Xd"],
            vec["dXd"],
            vec["ddXd"],
            vec["X"],
            vec["dX"],
            vec["dtheta"],
            xi,
            memory,
            gains,
            model,
            h,
            out["tau"],
            out["T_cmd"],
            out["z_hat"],
            out["e"],
            out["zeta"],
        )
        np.testing.assert_allclose(
            inst.get(names), np.concatenate([out[g] for g in OUTPUT_GROUPS]), rtol=0, atol=1e-12
        )
        # the same references every step
        flags = inst.fmu.getBoolean(inst.refs(["saturated", "tensions_feasible"]))
        assert [bool(f) for f in flags] == [saturated, feasible]
        assert inst.get(["weight_norm"])[0] == pytest.approx(np.linalg.norm(xi), abs=1e-12)
        t += h
    if mode == "rbf_pd":
        assert np.linalg.norm(xi) > 0  # the weights really moved
    inst.close()
