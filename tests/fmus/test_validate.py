"""Every built FMU passes `fmpy validate` and declares what docs/models.md states: a unit and
a description on every variable, the true output dependencies, a default experiment."""

import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmus.build import SPECS, is_current


@pytest.mark.parametrize("model", [s.model for s in SPECS])
def test_fmpy_validate_is_clean(fmu_dir, model):
    assert validate_fmu(str(fmu_dir / f"{model}.fmu")) == []


@pytest.mark.parametrize("model", [s.model for s in SPECS])
def test_every_variable_has_unit_and_description(fmu_dir, model):
    md = read_model_description(str(fmu_dir / f"{model}.fmu"))
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit, v.name
    assert float(md.defaultExperiment.stopTime) == 6.0
    assert float(md.defaultExperiment.stepSize) == 1e-3
    assert len(md.initialUnknowns) == len(md.outputs) > 0


def test_quarter_car_dependencies_are_true(fmu_dir):
    md = read_model_description(str(fmu_dir / "QuarterCar.fmu"))
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert deps["zs"] == [] and deps["zdef_dot"] == []
    assert deps["F_sa"] == ["F_req", "alpha"]
    assert deps["zs_ddot"] == ["F_req", "alpha"]
    # the road extrapolated over the step (QuarterCar.road_now) until the next road input
    assert deps["F_tire"] == ["zr", "zr_dot"]
    assert deps["zus_ddot"] == ["F_req", "alpha", "zr", "zr_dot"]


def test_unique_module_names_and_staleness(fmu_dir):
    names = set()
    for s in SPECS:
        path = fmu_dir / f"{s.model}.fmu"
        assert is_current(path, s)
        with zipfile.ZipFile(path) as z:
            names.add(z.read("resources/slavemodule.txt").decode())
    assert len(names) == len(SPECS)
