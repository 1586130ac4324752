import numpy as np
import pytest

from component_api.errors import ScenarioError
from orchestrator.cosim.run import make_components
from orchestrator.cosim.scenario import check_wiring, load_scenario
from tests.orchestrator.conftest import short_scenario


def _load(tmp_path, fmus, **replace):
    return load_scenario(short_scenario(tmp_path, "prototype-1dof", fmus, **replace))


def _wire(scenario):
    comps = make_components(scenario, None, None)
    return check_wiring(scenario, {n: (c.inputs, c.outputs) for n, c in comps.items()})


def test_packaged_scenarios_load_and_wire(built_fmus, tmp_path):
    for name in (
        "paper-6dof",
        "paper-6dof-literal",
        "paper-6dof-honest",
        "prototype-1dof",
        "ablation",
    ):
        links = _wire(load_scenario(short_scenario(tmp_path, name, built_fmus)))
        assert len(links) >= 19  # 3 x 6 reference + pose + torques ...


def test_unknown_keys_and_components_are_named_with_suggestions(built_fmus, tmp_path):
    with pytest.raises(ScenarioError) as info:
        _load(
            tmp_path,
            built_fmus,
            **{
                'algorithm = "gauss-seidel"': 'algoritm = "gauss-seidel"',
                '"controller.tau -> plant.tau"': '"controler.tau -> plant.tau"',
            },
        )
    text = str(info.value)
    assert "prototype-1dof-short.toml: unknown key 'algoritm' (did you mean 'algorithm'?)" in text
    assert "no component 'controler' (did you mean 'controller'?)" in text


def test_every_input_must_be_driven_exactly_once(built_fmus, tmp_path):
    with pytest.raises(ScenarioError) as info:
        _wire(_load(tmp_path, built_fmus, **{'unconnected = ["plant.w_ext"]': "unconnected = []"}))
    assert (
        "inputs plant.w_ext [1], [2], [3], [4], [5], [6] are not driven "
        "(connect them or list them in unconnected)" in str(info.value)
    )
    with pytest.raises(ScenarioError) as info:
        _wire(
            _load(
                tmp_path,
                built_fmus,
                **{
                    '"controller.tau -> plant.tau",': '"controller.tau -> plant.tau", "controller.tau -> plant.tau",'
                },
            )
        )
    assert "input plant.tau[1] is driven 2 times" in str(info.value)


def test_port_names_are_checked_with_suggestions(built_fmus, tmp_path):
    with pytest.raises(ScenarioError) as info:
        _wire(
            _load(
                tmp_path, built_fmus, **{'"plant.X -> controller.X"': '"plant.XX -> controller.X"'}
            )
        )
    assert "plant has no output 'XX'" in str(info.value)


def test_bad_values_are_refused(built_fmus, tmp_path):
    with pytest.raises(
        ScenarioError, match=r"algorithm = 'seidel' is not one of \('gauss-seidel', 'jacobi'\)"
    ):
        _load(tmp_path, built_fmus, **{'algorithm = "gauss-seidel"': 'algorithm = "seidel"'})
    with pytest.raises(ScenarioError, match=r"step_s = -0.001 must be a finite number > 0"):
        _load(tmp_path, built_fmus, **{"step_s = 5e-4": "step_s = -0.001"})
    with pytest.raises(
        ScenarioError, match=r"'mass' is not a parameter of WDPRPlant \(did you mean 'mass_kg'\?\)"
    ):
        make_components(
            _load(
                tmp_path,
                built_fmus,
                **{
                    'geometry = "feasible", wire_model = "rigid"': 'mass = 2.0, wire_model = "rigid"'
                },
            ),
            None,
            None,
        )
    with pytest.raises(
        ScenarioError, match="scenario 'paper-6doff' is neither a file nor a packaged scenario"
    ):
        load_scenario("paper-6doff")
    with pytest.raises(
        ScenarioError,
        match=r"prototype-1dof-short.toml: log_compression = 'gzip' must be one of \['zstd', 'lz4'\]",
    ):
        _load(
            tmp_path,
            built_fmus,
            **{
                'algorithm = "gauss-seidel"': 'algorithm = "gauss-seidel"\nlog_compression = "gzip"'
            },
        )
    with pytest.raises(
        ScenarioError, match=r"log_compression = \['lz4'\] must be one of \['zstd', 'lz4'\]"
    ):
        _load(
            tmp_path,
            built_fmus,
            **{
                'algorithm = "gauss-seidel"': 'algorithm = "gauss-seidel"\nlog_compression = ["lz4"]'
            },
        )


def test_a_variant_with_an_unknown_option_of_a_block_is_named_with_a_suggestion(
    built_fmus, tmp_path
):
    with pytest.raises(ScenarioError) as info:
        load_scenario(
            short_scenario(
                tmp_path,
                "prototype-1dof-pmac",
                built_fmus,
                **{
                    'plant = { mode = "lockstep", command_delay_cycles = 1 }': "plant = "
                    '{ mode = "lockstep", command_delay_cycle = 1 }'
                },
            )
        )
    assert (
        "variants.lockstep-latency.plant: unknown key 'command_delay_cycle' for a pmac component "
        "(did you mean 'command_delay_cycles'?)" in str(info.value)
    )


@pytest.mark.parametrize(
    ("option", "kind"),
    [
        ("rt_priority = 10", "trajectory"),
        ("faults = []", "trajectory"),
        ("fmu = 'x'", "trajectory"),
    ],
)
def test_an_option_another_component_type_declares_is_refused(built_fmus, tmp_path, option, kind):
    # each type declares its options (component_api.component.Component.OPTIONS): a trajectory
    # block given the PMAC adapter's rt_priority used to run and ignore it
    path = short_scenario(
        tmp_path,
        "prototype-1dof",
        built_fmus,
        **{'trajectory = "prototype-1dof"\n': f'trajectory = "prototype-1dof"\n{option}\n'},
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    key = option.split(" ")[0]
    assert f"components.trajectory: unknown key {key!r} for a {kind} component" in str(info.value)


def test_parameters_are_refused_for_a_signal_block(built_fmus, tmp_path):
    path = short_scenario(
        tmp_path,
        "prototype-1dof",
        built_fmus,
        **{
            'trajectory = "prototype-1dof"\n': 'trajectory = "prototype-1dof"\n'
            "parameters = { gamma = 1.0 }\n"
        },
    )
    with pytest.raises(ScenarioError, match="unknown key 'parameters' for a trajectory component"):
        load_scenario(path)


def test_disturbance_options_that_are_not_finite_numbers_are_named():
    from orchestrator.cosim.blocks import DisturbanceBlock

    for options, named in (
        ({"scale": "big"}, r"components\.disturbance\.scale = 'big' must be a finite number"),
        (
            {"coefficients": [1.0, "x", 3.0]},
            r"components\.disturbance\.coefficients = 'x' must be a finite",
        ),
        (
            {"coefficients": [1.0, 2.0]},
            r"components\.disturbance\.coefficients = \[1\.0, 2\.0\] must be 3",
        ),
        (
            {"mass_kg": float("nan")},
            r"components\.disturbance\.mass_kg = nan must be a finite number",
        ),
        (
            {"mass_kg": -1.0},
            r"components\.disturbance\.mass_kg = -1\.0 must be a finite number of kg >= 0",
        ),
        ({"moment_scale": None}, r"components\.disturbance\.moment_scale = None must be a finite"),
        (
            {"axis_scales": [1.0] * 5},
            r"components\.disturbance\.axis_scales = .* must be 6 numbers",
        ),
        ({"axis_scales": [1.0] * 6, "force_scale": 0.1}, r"either axis_scales or force_scale"),
    ):
        with pytest.raises(ScenarioError, match=named):
            DisturbanceBlock("disturbance", options)
    assert DisturbanceBlock("disturbance", {"scale": 0.1}).scales.tolist() == [0.1] * 6


def test_disturbance_scales_act_axis_by_axis():
    from orchestrator.cosim.blocks import DisturbanceBlock

    block = DisturbanceBlock(
        "disturbance", {"scale": 2.0, "force_scale": 0.1, "moment_scale": 0.01}
    )
    block.in_values[12:18] = [
        1e-3,
        0,
        0,
        0,
        0,
        0,
    ]  # X - Xd = 1 mm on x: delta = 1 + 2e-3 on every axis
    block.advance(0.0, 5e-4)
    np.testing.assert_allclose(
        block.out_values, 2.0 * 1.002 * np.array([0.1, 0.1, 0.1, 0.01, 0.01, 0.01])
    )
    axis = DisturbanceBlock("disturbance", {"axis_scales": [1, 2, 3, 4, 5, 6]})
    axis.advance(0.0, 5e-4)
    np.testing.assert_allclose(axis.out_values, [1, 2, 3, 4, 5, 6])


@pytest.mark.parametrize(
    "replace, named, not_named",
    [
        (
            {"stop_time_s = 0.2": "stop_time_s = inf"},
            "stop_time_s = inf must be a finite number > 0",
            None,
        ),
        (
            {"stop_time_s = 0.2": "stop_time_s = -1.0"},
            "stop_time_s = -1.0 must be a finite number > 0",
            "is longer than",
        ),
        ({"step_s = 5e-4": "step_s = nan"}, "step_s = nan must be a finite number > 0", None),
        (
            {
                'order = ["trajectory", "controller", "plant"]': 'order = ["trajectory", '
                '"controller", "plant", "plant"]'
            },
            "order names 'plant' 2 times; each component steps once a step",
            None,
        ),
    ],
)
def test_scenario_times_and_order_are_checked_with_one_line_each(
    built_fmus, tmp_path, replace, named, not_named
):
    with pytest.raises(ScenarioError) as info:
        _load(tmp_path, built_fmus, **replace)
    assert named in str(info.value)
    if not_named:
        assert not_named not in str(info.value)
