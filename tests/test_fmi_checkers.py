"""Every FMU in two independent C hosts that know nothing about Python, in a clean
environment (no LD_PRELOAD, PYTHONHOME, PYTHONPATH): the FMI Compliance Checker
(``fmuCheck.linux64``, driven by an input file so the plant sees alpha = 0.5 and a bump)
and the Modelica Association's reference simulator ``fmusim`` (with its FMI call log).

Tools: ``$SFTC_FMUCHECK`` / ``$SFTC_FMUSIM``, else ``../shared/tools/fmi-checkers/`` beside
the checkout (``master.interop.hosts.shared_tool``; docs/tools.md says where to get them).
"""

from __future__ import annotations

import csv
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fmus.build import SPECS
from master.interop import cross_check as cc
from master.interop.hosts import clean_env, shared_tool

MODELS = [s.model for s in SPECS]
FMUCHECK, FMUCHECK_WHERE = shared_tool("SFTC_FMUCHECK", "fmi-checkers/fmuCheck.linux64")
FMUSIM, FMUSIM_WHERE = shared_tool("SFTC_FMUSIM", "fmi-checkers/fmusim")


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=clean_env(),
                          capture_output=True, text=True, timeout=600,
                          stdin=subprocess.DEVNULL)


def _read(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r]
    return [c.strip().strip('"') for c in rows[0]], np.array(rows[1:], dtype=float)


@pytest.fixture(scope="module")
def inputs(fmu_dir, tmp_path_factory) -> dict[str, tuple[Path | None, cc.Experiment]]:
    """Input CSVs from the LPV-FTC loop over the bump with alpha = 0.5 (the cross-check
    trajectories, ``master.interop.cross_check``)."""
    folder = tmp_path_factory.mktemp("checker_inputs")
    traj = {}
    out = {}
    for model in MODELS:
        md, names, _ = cc._variables(fmu_dir / f"{model}.fmu")
        exp = cc.EXPERIMENTS[model]
        path = None
        if names:
            if exp not in traj:
                traj[exp] = cc._loop_trajectory(exp)
            path = folder / f"{model}_in.csv"
            path.write_text(cc._csv_text(cc._input_table(names, traj[exp], md)))
        out[model] = (path, exp)
    return out


def _fmpy_reference(fmu: Path, exp: cc.Experiment, in_csv: Path | None, outputs):
    table = None
    if in_csv is not None:
        names, data = _read(in_csv)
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
    cmd = [FMUCHECK, "-h", repr(exp.step), "-s", repr(exp.stop), "-n", "0", "-l", "3",
           "-o", out, "-t", tmp_path]
    if in_csv is not None:
        cmd += ["-i", in_csv]
    r = _run(cmd + [fmu_dir / f"{model}.fmu"], tmp_path)
    text = r.stdout + r.stderr
    assert r.returncode == 0, text[-3000:]
    summary = text[text.find("FMU check summary"):]
    assert "0 warning(s) and error(s)" in summary, summary
    assert re.search(r"\b0 Warning\(s\)", summary) and re.search(r"\b0 Error\(s\)", summary), \
        summary
    names, data = _read(out)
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
    cmd = [FMUSIM, "--interface-type", "cs", "--stop-time", repr(exp.stop),
           "--output-interval", repr(exp.step), "--logging-on", "--log-level", "warning",
           "--log-file", log, "--log-fmi-calls", "--fmi-log-file", calls,
           "--output-file", out]
    if in_csv is not None:
        cmd += ["--input-file", in_csv]
    r = _run(cmd + [fmu_dir / f"{model}.fmu"], tmp_path)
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
    names, data = _read(out)
    assert len(data) == len(exp.times)
    if model == "QuarterCar":
        assert 0.02 < np.max(data[:, names.index("zs")]) < 0.05
