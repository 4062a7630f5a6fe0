"""The two C checkers the tests run FMUs in, and their inputs: the FMI Compliance Checker
(``fmuCheck.linux64``, driven by an input file so the plant sees alpha = 0.5 and a bump)
and the Modelica Association's reference simulator ``fmusim`` (with its FMI call log).

Tools: ``$SFTC_FMUCHECK`` / ``$SFTC_FMUSIM``, else ``../shared/tools/fmi-checkers/`` beside
the checkout (``master.interop.hosts.shared_tool``; docs/tools.md says where to get them).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from fmus.build import SPECS
from master.interop import cross_check as cc
from master.interop.hosts import shared_tool

MODELS = [s.model for s in SPECS]
FMUCHECK, FMUCHECK_WHERE = shared_tool("SFTC_FMUCHECK", "fmi-checkers/fmuCheck.linux64")
FMUSIM, FMUSIM_WHERE = shared_tool("SFTC_FMUSIM", "fmi-checkers/fmusim")


def read(path: Path) -> tuple[list[str], np.ndarray]:
    """(column names, values) of a checker's CSV."""
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r]
    return [c.strip().strip('"') for c in rows[0]], np.array(rows[1:], dtype=float)


def input_files(fmu_dir: Path, folder: Path) -> dict[str, tuple[Path | None, cc.Experiment]]:
    """Per model: its input CSV from the LPV-FTC loop over the bump with alpha = 0.5 (the
    cross-check trajectories, ``master.interop.cross_check``; None for an FMU without
    inputs) and its experiment."""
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


def fmucheck_command(fmu: Path, exp: cc.Experiment, in_csv: Path | None, out: Path,
                     tmp: Path) -> list[str]:
    cmd = [FMUCHECK, "-h", repr(exp.step), "-s", repr(exp.stop), "-n", "0", "-l", "3",
           "-o", out, "-t", tmp]
    return [str(c) for c in cmd + (["-i", in_csv] if in_csv is not None else []) + [fmu]]


def fmusim_command(fmu: Path, exp: cc.Experiment, in_csv: Path | None, out: Path,
                   calls: Path, log: Path) -> list[str]:
    cmd = [FMUSIM, "--interface-type", "cs", "--stop-time", repr(exp.stop),
           "--output-interval", repr(exp.step), "--logging-on", "--log-level", "warning",
           "--log-file", log, "--log-fmi-calls", "--fmi-log-file", calls,
           "--output-file", out]
    return [str(c) for c in cmd + (["--input-file", in_csv] if in_csv is not None else [])
            + [fmu]]


def fmucheck_summary(text: str) -> str:
    """The checker's summary; a clean run has ``0 warning(s) and error(s)`` from the FMU
    and ``0 Warning(s)``, ``0 Error(s)`` from the checker (see :func:`is_clean`)."""
    return text[text.find("FMU check summary"):]


def is_clean(summary: str) -> bool:
    import re

    return ("0 warning(s) and error(s)" in summary
            and bool(re.search(r"\b0 Warning\(s\)", summary))
            and bool(re.search(r"\b0 Error\(s\)", summary)))
