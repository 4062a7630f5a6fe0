"""SSP 1.0 export and import (master/ssp.py): schema, round trip, same run as the master."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from master import scenarios
from master.engine.cosim import simulate
from master.engine.slave import stderr_sink
from master.interop import ssp

QUIET = stderr_sink(min_status=3)


@pytest.fixture(scope="module")
def archives(fmu_dir: Path, tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("ssp")
    paths = {
        "passive": ssp.export("passive", "ftc", out / "passive.ssp", fmu_dir),
        "passive_c0_ssv": ssp.export("passive_c0", "ftc", out / "passive_c0_ssv.ssp",
                                     fmu_dir, bindings="ssv"),
        "bump": ssp.export("bump", "ftc", out / "bump_ftc.ssp", fmu_dir),
    }
    return paths


def test_archives_validate_against_the_ssp_schema(archives):
    """fmpy's SSP 1.0 schema (lxml) accepts every archive; the FMUs are inside."""
    from fmpy.ssp.ssd import read_ssd

    for name, path in archives.items():
        doc = read_ssd(str(path), validate=True)
        assert doc.version == "1.0"
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
        for el in doc.system.elements:
            assert el.source in names, (name, el.source)


def test_algorithm_annotations_for_libcosim_and_omsimulator(archives):
    with zipfile.ZipFile(archives["passive"]) as zf:
        text = zf.read(ssp.SSD_NAME).decode()
    assert 'type="com.opensimulationplatform"' in text
    assert '<osp:FixedStepAlgorithm baseStepSize="0.001"' in text
    assert '<oms:FixedStepMaster description="oms-ma" stepSize="0.001"' in text
    _, exp = ssp.read(archives["passive"])
    assert (exp.start, exp.stop, exp.step) == (0.0, scenarios.STOP_TIME, scenarios.STEP)


def test_round_trip_keeps_instances_start_values_and_connections(archives, fmu_dir, tmp_path):
    original = ssp.scenario_system("passive_c0", "ftc", fmu_dir)
    system, _ = ssp.read(archives["passive_c0_ssv"], tmp_path)  # .ssv bindings
    assert [i.name for i in system.instances] == [i.name for i in original.instances]
    for a, b in zip(system.instances, original.instances):
        assert a.fmu.name == Path(b.fmu).name
        assert a.start_values == b.start_values
    assert system.connections == original.connections


@pytest.mark.parametrize("key", ["passive", "bump"])
def test_inline_bindings_round_trip(archives, fmu_dir, tmp_path, key):
    original = ssp.scenario_system(key, "ftc", fmu_dir)
    system, _ = ssp.read(archives[key], tmp_path)
    assert [(i.name, i.start_values) for i in system.instances] == \
        [(i.name, i.start_values) for i in original.instances]
    assert system.connections == original.connections
    ctrl = [i for i in system.instances if i.name == "controller"]
    if key == "bump":
        assert ctrl[0].start_values["fault_tolerant"] is True


def test_ssp_run_is_bit_identical_to_the_scenario_run(archives, fmu_dir):
    """Reading the .ssp back gives the same system: same trajectories, to the bit."""
    ref = simulate(ssp.scenario_system("passive", "ftc", fmu_dir), 2.0, 1e-3, sink=QUIET)
    res = ssp.simulate_file(archives["passive"], stop=2.0, sink=QUIET)
    for sig in ("plant.zs", "plant.zdef", "plant.F_tire"):
        np.testing.assert_array_equal(res[sig], ref[sig])


def test_ssd_file_and_unpacked_folder_are_read_too(archives, tmp_path):
    with zipfile.ZipFile(archives["passive"]) as zf:
        zf.extractall(tmp_path)
    for path in (tmp_path, tmp_path / ssp.SSD_NAME):
        system, exp = ssp.read(path)
        assert [i.name for i in system.instances] == ["plant", "road", "fault"]
        assert all(i.fmu.is_file() for i in system.instances)
        assert exp.step == scenarios.STEP


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("<ssd:Connection startElement=\"road\" startConnector=\"zr\" "
                         "endElement=\"plant\" endConnector=\"zr\" />",
                         "<ssd:Connection startElement=\"road\" startConnector=\"zr\" "
                         "endElement=\"plant\" endConnector=\"zr\"><ssc:LinearTransformation "
                         "factor=\"2\" /></ssd:Connection>"), "linear transformation"),
    (lambda t: t.replace('version="1.0">', 'version="9.9">', 1), "version"),
    (lambda t: t.replace('source="resources/RoadProfile.fmu"', 'source="resources/No.fmu"'),
     "not found"),
])
def test_unsupported_or_broken_files_fail_with_a_reason(archives, tmp_path, edit, message):
    with zipfile.ZipFile(archives["passive"]) as zf:
        zf.extractall(tmp_path)
    ssd = tmp_path / ssp.SSD_NAME
    text = ssd.read_text()
    edited = edit(text)
    assert edited != text
    ssd.write_text(edited)
    with pytest.raises(ssp.SspError, match=message):
        ssp.read(tmp_path)


def test_unknown_scenario_or_mode():
    with pytest.raises(ssp.SspError, match="scenario"):
        ssp.scenario_system("nope", "ftc", Path("."))
    with pytest.raises(ssp.SspError, match="mode"):
        ssp.scenario_system("bump", "fast", Path("."))
