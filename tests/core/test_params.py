import numpy as np
import pytest

from wdpr.errors import ParameterError
from wdpr.geometry import available_geometries, load_geometry
from wdpr.params import DEFAULT_PHYSICAL_FILE, load_physical_params, with_overrides


def test_every_packaged_parameter_names_its_source(params):
    import dataclasses

    n_fields = sum(
        len(dataclasses.fields(getattr(params, f.name)))
        for f in dataclasses.fields(params)
        if f.name != "sources"
    )
    assert len(params.sources) == n_fields == 18
    assert all(s.strip() for s in params.sources.values())


def test_bad_parameter_file_reports_every_problem_with_key_value_and_range(tmp_path):
    text = DEFAULT_PHYSICAL_FILE.read_text()
    text = text.replace("mass_kg          = { value = 1.5,", "mass_kg          = { value = -2.0,")
    text = text.replace(
        "screw_lead_m                = { value = 0.005,",
        "screw_lead_m                = { value = nan,",
    )
    text = text.replace(
        "tension_max_N        = { value = 500.0,", "tension_max_N        = { value = 4.0,"
    )
    bad = tmp_path / "bad.toml"
    bad.write_text(text + "\n[typo_section]\nx = 1\n")
    with pytest.raises(ParameterError) as info:
        load_physical_params(bad)
    message = str(info.value)
    assert f"{bad}: end_effector.mass_kg = -2.0 is out of range; allowed (0, 1000] kg" in message
    assert "drive.screw_lead_m = nan is not finite; allowed (0, 0.1] m" in message
    assert "wire.tension_min_N = 5.0 must be below wire.tension_max_N = 4.0" in message
    assert "unknown section [typo_section]" in message
    assert len(info.value.problems) == 4


def test_parameter_without_source_is_rejected(tmp_path):
    text = DEFAULT_PHYSICAL_FILE.read_text().replace(
        'gravity_m_per_s2 = { value = 9.81, source = "standard gravity, acting along -z (ERRATA.md)" }',
        'gravity_m_per_s2 = { value = 9.81, source = "" }',
    )
    bad = tmp_path / "nosource.toml"
    bad.write_text(text)
    with pytest.raises(ParameterError, match=r"environment\.gravity_m_per_s2 has no source"):
        load_physical_params(bad)


def test_overrides_are_validated_and_unknown_names_suggested(params):
    assert with_overrides(params, {"end_effector.mass_kg": 5.0}).end_effector.mass_kg == 5.0
    with pytest.raises(
        ParameterError,
        match=r"wire.axial_stiffness_EA_N = 0.0 is out of range; allowed \(0, 1e\+09\] N",
    ):
        with_overrides(params, {"wire.axial_stiffness_EA_N": 0.0})
    with pytest.raises(ParameterError, match=r"'end_effector\.mass' is not a parameter"):
        with_overrides(params, {"end_effector.mass": 5.0})


def test_geometry_variants_load_and_table1_has_the_printed_duplicate_points():
    assert {"table1", "table1-corrected", "feasible"} <= set(available_geometries())
    printed = load_geometry("table1")
    np.testing.assert_array_equal(printed.platform_points_m[5], printed.platform_points_m[0])
    corrected = load_geometry("table1-corrected")
    np.testing.assert_allclose(corrected.platform_points_m[5], [-0.030, 0.019, 0.019])
    with pytest.raises(ValueError):
        printed.frame_points_m[0, 0] = 1.0  # geometry is immutable


def test_bad_geometry_file_names_wire_and_coordinate(tmp_path):
    text = load_geometry.__globals__["GEOMETRY_DIR"].joinpath("table1.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace("frame_point_m = [0.472, 0.815, -0.129]", "frame_point_m = [0.472, 0.815]")
    )
    with pytest.raises(
        ParameterError, match=r"wire 1 frame_point_m = \[0\.472, 0\.815\] must be a list of 3"
    ):
        load_geometry(bad)
    with pytest.raises(ParameterError, match="geometry 'nope' is unknown; available"):
        load_geometry("nope")
