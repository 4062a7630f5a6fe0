"""Every FMU in two independent C hosts that know nothing about Python, in a clean
environment (no LD_PRELOAD, PYTHONHOME, PYTHONPATH): the FMI Compliance Checker
(``fmuCheck.linux64``, driven by an input file so the plant sees alpha = 0.5 and a bump)
and the Modelica Association's reference simulator ``fmusim`` (with its FMI call log).

Tools: ``$SFTC_FMUCHECK`` / ``$SFTC_FMUSIM``, else ``../shared/tools/fmi-checkers/`` beside
the checkout (``master.interop.hosts.shared_tool``; docs/tools.md says where to get them).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from master.interop import cross_check as cc
from master.interop.hosts import clean_env
from tests.checkers import (
    FMUCHECK,
    FMUCHECK_WHERE,
    FMUSIM,
    FMUSIM_WHERE,
    MODELS,
    fmucheck_command,
    fmucheck_summary,
    fmusim_command,
    input_files,
    is_clean,
    read,
)

pytestmark = [pytest.mark.interop, pytest.mark.needs_tools]


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, env=clean_env(), capture_output=True, text=True,
                          timeout=600, stdin=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def inputs(fmu_dir, tmp_path_factory) -> dict[str, tuple[Path | None, cc.Experiment]]:
    return input_files(fmu_dir, tmp_path_factory.mktemp("checker_inputs"))


def _fmpy_reference(fmu: Path, exp: cc.Experiment, in_csv: Path | None, outputs):
    table = None
    if in_csv is not None:
        names, data = read(in_csv)
        table = np.zeros(len(data), dtype=[(n, "f8") for n in names])
        for i, n in enumerate(names):
            table[n] = data[:, i]
    return cc._simulate(fmu, {"StartTime": exp.start, "StopTime": exp.stop,
                              "StepSize": exp.step}, table, outputs)


@pytest.mark.skipif(FMUCHECK is None, reason=f"fmuCheck.linux64 not found: {FMUCHECK_WHERE}")
@pytest.mark.parametrize("model", MODELS)
def test_fmucheck_clean_environment(fmu_dir, inputs, tmp_path, model):
    in_csv, exp = inputs[model]
    out = tmp_path / "out.csv"
    r = _run(fmucheck_command(fmu_dir / f"{model}.fmu", exp, in_csv, out, tmp_path), tmp_path)
    text = r.stdout + r.stderr
    assert r.returncode == 0, text[-3000:]
    assert is_clean(fmucheck_summary(text)), fmucheck_summary(text)
    names, data = read(out)
    assert len(data) == len(exp.times), len(data)
    # the C host in a clean environment computes what fmpy computes in-process
    _, _, outputs = cc._variables(fmu_dir / f"{model}.fmu")
    ref = _fmpy_reference(fmu_dir / f"{model}.fmu", exp, in_csv, outputs)
    for name in outputs:
        y = data[:, names.index(name)]
        scale = max(1.0, float(np.max(np.abs(ref[name]))))
        assert np.max(np.abs(y - ref[name])) <= 1e-9 * scale, name
    if model == "QuarterCar":  # the leak and the bump were exercised
        assert 0.02 < np.max(data[:, names.index("zs")]) < 0.05


@pytest.mark.skipif(FMUSIM is None, reason=f"fmusim not found: {FMUSIM_WHERE}")
@pytest.mark.parametrize("model", MODELS)
def test_fmusim_clean_environment(fmu_dir, inputs, tmp_path, model):
    in_csv, exp = inputs[model]
    out, calls, log = tmp_path / "out.csv", tmp_path / "calls.log", tmp_path / "fmu.log"
    r = _run(fmusim_command(fmu_dir / f"{model}.fmu", exp, in_csv, out, calls, log), tmp_path)
    text = r.stdout + r.stderr
    if r.returncode == 127 and "error while loading shared libraries" in text:
        pytest.fail(f"fmusim's run-time libraries are missing (Debian libxml2, libminizip1; "
                    f"scripts/test.sh installs them): {text.strip()}")
    assert r.returncode == 0, text[-3000:]
    assert not re.search(r"(?i)warning|error", text), text[-3000:]
    fmu_log = log.read_text() if log.exists() else ""
    assert not re.search(r"(?i)warning|error|fatal", fmu_log), fmu_log[-3000:]
    lines = calls.read_text().splitlines()
    assert lines[0].startswith("fmi2Instantiate(") and lines[0].endswith("-> OK"), lines[0]
    assert lines[-2:] == ["fmi2Terminate() -> OK", "fmi2FreeInstance() -> OK"], lines[-2:]
    bad = [ln for ln in lines if not ln.endswith("-> OK")]
    assert not bad, bad[:5]
    steps = [ln for ln in lines if ln.startswith("fmi2DoStep(")]
    assert len(steps) == len(exp.times) - 1
    names, data = read(out)
    assert len(data) == len(exp.times)
    if model == "QuarterCar":
        assert 0.02 < np.max(data[:, names.index("zs")]) < 0.05
