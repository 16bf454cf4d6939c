"""The package's import surface, version, errors and value types."""

import importlib.metadata

import numpy as np
import pytest

import drift_rc
from drift_rc import DriftError, ParameterError, ScenarioError, Tire, VehicleParams

PUBLIC = {
    "Controller",
    "DriftError",
    "EnvBatch",
    "ParameterError",
    "ScenarioError",
    "Tire",
    "Vehicle",
    "VehicleParams",
    "__version__",
    "builtin_scenario",
    "drift_equilibria",
    "identify",
    "simulate",
    "trace_columns",
}


def test_import_surface_is_explicit():
    assert set(drift_rc.__all__) == PUBLIC
    for name in PUBLIC:
        assert hasattr(drift_rc, name), name


def test_version_matches_the_distribution():
    assert drift_rc.__version__ == importlib.metadata.version("drift-rc")
    assert drift_rc.__version__.count(".") == 2


def test_error_hierarchy():
    assert issubclass(ParameterError, DriftError)
    assert issubclass(ScenarioError, DriftError)
    assert issubclass(DriftError, Exception)
    assert not issubclass(ParameterError, ScenarioError)


def test_presets_round_trip_through_dicts():
    for params in (VehicleParams.fullsize(), VehicleParams.rc10()):
        d = params.to_dict()
        assert set(d) == {
            "mass", "yaw_inertia", "lf", "lr", "wheel_radius_front", "wheel_radius_rear",
            "cg_height", "gravity", "slip_speed_floor",
        }
        assert VehicleParams.from_dict(d) == params
        assert VehicleParams(**d) == params
    full = VehicleParams.fullsize()
    assert full.mass == 2220.0 and full.lf == 1.446 and full.lr == 1.408
    assert full.wheelbase == pytest.approx(2.854)
    assert VehicleParams.rc10().mass == 3.74


def test_slip_speed_floor_is_optional():
    d = VehicleParams.fullsize().to_dict()
    del d["slip_speed_floor"]
    assert VehicleParams.from_dict(d).slip_speed_floor == 0.1


@pytest.mark.parametrize(
    ("field", "value"),
    [("mass", -1.0), ("yaw_inertia", 0.0), ("lr", float("nan")), ("cg_height", -0.1)],
)
def test_bad_parameters_name_the_field_and_value(field, value):
    d = VehicleParams.fullsize().to_dict() | {field: value}
    with pytest.raises(ParameterError, match=f"`{field}`") as info:
        VehicleParams.from_dict(d)
    assert info.value.field == field
    assert info.value.value == pytest.approx(value, nan_ok=True)
    with pytest.raises(ParameterError, match=f"`{field}`"):
        VehicleParams(**d)
    with pytest.raises(ParameterError, match=f"`{field}`"):
        drift_rc.Vehicle(d)


def test_mass_minus_one_message():
    d = VehicleParams.fullsize().to_dict() | {"mass": -1}
    with pytest.raises(ParameterError) as info:
        VehicleParams.from_dict(d)
    assert str(info.value) == "invalid parameter `mass` = -1: must be finite and > 0"


def test_unknown_and_missing_keys_are_parameter_errors():
    with pytest.raises(ParameterError, match="masss"):
        VehicleParams.from_dict(VehicleParams.fullsize().to_dict() | {"masss": 1.0})
    d = VehicleParams.fullsize().to_dict()
    del d["mass"]
    with pytest.raises(ParameterError, match="mass"):
        VehicleParams.from_dict(d)


def test_tires():
    assert Tire.snow() == Tire.pacejka(5.0, 2.0, 0.3)
    assert Tire.ice().to_dict() == {"kind": "pacejka", "b": 4.0, "c": 2.0, "d": 0.15}
    assert Tire.rc_floor().peak == 0.4
    assert Tire.constant(0.12).to_dict() == {"kind": "constant", "mu": 0.12}
    assert Tire.from_dict({"kind": "constant", "mu": 0.5}) == Tire.constant(0.5)
    assert Tire.snow().coefficient(0.2) == pytest.approx(0.3, abs=1e-15)
    assert "Tire.pacejka" in repr(Tire.snow())
    with pytest.raises(ParameterError, match="`c`") as info:
        Tire.pacejka(5.0, 2.5, 0.3)
    assert info.value.field == "c"
    with pytest.raises(ParameterError, match="`mu`"):
        Tire.constant(float("nan"))


def test_a_tire_that_would_tip_the_car_is_rejected():
    car = drift_rc.Vehicle("fullsize")
    with pytest.raises(ParameterError, match="cg_height"):
        car.derivative(np.zeros(6), 0.0, 0.0, tire=Tire.constant(3.0))
    with pytest.raises(ParameterError, match="tire"):
        car.check_tire("gravel")
