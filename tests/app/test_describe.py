"""``semiactive-ftc describe SCENARIO``: what --set can set, as --set itself decides."""

from __future__ import annotations

import pytest

from master.app.cli import main
from master.scenarios import SCENARIOS, overrides


def _listed(capsys, scenario: str, fmu_dir) -> dict[str, list[str]]:
    assert main(["describe", scenario, "--fmus", str(fmu_dir)]) == 0
    rows = {}
    for line in capsys.readouterr().out.splitlines():
        cells = line.split()
        if line.startswith("  ") and cells and "." in cells[0] and ":" not in cells[0]:
            rows[cells[0]] = cells
    return rows


@pytest.mark.parametrize("scenario", ["bump", "passive", "rough_realistic"])
def test_describe_lists_exactly_what_set_accepts(capsys, fmu_dir, scenario):
    rows = _listed(capsys, scenario, fmu_dir)
    runs = SCENARIOS[scenario](fmu_dir)
    accepted = set()
    for inst in {(i.name, i.fmu): i for r in runs for i in r.system.instances}.values():
        for name, v in overrides.declared(inst.fmu).items():
            ref = f"{inst.name}.{name}"
            value = {"Boolean": "true", "Integer": v.start or "1"}.get(v.type, v.start or "0")
            try:
                overrides.resolve([f"{ref}={value}"], [r.system for r in runs])
            except overrides.OverrideError:
                continue
            accepted.add(ref)
    only = {ref: cells[-1].removesuffix(")") for ref, cells in rows.items()
            if "elsewhere:" in cells}
    assert set(rows) - set(only) == accepted
    for ref, qualified in only.items():  # connected in some runs: addressed to the others
        run = qualified.partition(":")[0]
        assert "|" not in run and qualified.endswith(f":{ref}")
        overrides.apply_to_runs(SCENARIOS[scenario](fmu_dir), [f"{qualified}=0"])


def test_describe_gives_type_default_range_unit_and_the_scenario_values(capsys, fmu_dir):
    rows = _listed(capsys, "bump", fmu_dir)
    assert rows["road.speed"][:6] == ["road.speed", "Real", "30", "[1e-06,", "inf)", "km/h"]
    assert rows["road.seed"][:5] == ["road.seed", "Integer", "1", "[0,", "2147483647]"]
    assert " ".join(rows["fault.alpha0"][6:]) == (
        "0.5 (nominal, ftc, passive_c0, passive_cmin), 1 (nominal_healthy, ftc_healthy, "
        "passive_c0_healthy)")
    assert rows["plant.ms"][3] == "[1e-06,"  # 0 is refused by the range itself
    assert "plant.alpha" not in rows  # connected to fault.alpha


def test_describe_names_the_runs_that_pin_an_instance(capsys, fmu_dir):
    assert main(["describe", "bump", "--fmus", str(fmu_dir)]) == 0
    out = capsys.readouterr().out
    assert "fault: nominal_healthy, ftc_healthy, passive_c0_healthy" in out
    assert "fault (FaultProfile), in every run; pinned in nominal_healthy" in out
