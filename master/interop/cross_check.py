"""FMI cross-check artefacts for every FMU, and their replay.

The layout and files follow the FMI Cross-Check rules (modelica/fmi-cross-check,
``FMI-CROSS-CHECK-RULES.md`` 9.1.4, 9.1.5 and appendix B "CSV Rules", and its README):

    fmus/2.0/cs/<platform>/semiactive-ftc/<version>/<Model>/
        <Model>.fmu         the FMU as built
        <Model>_ref.opt     StartTime, StopTime, StepSize, RelTol (``Name, value`` lines)
        <Model>_in.csv      the input trajectories (only for FMUs with inputs)
        <Model>_ref.csv     every output, computed by simulating the FMU with fmpy
        README.md           what the FMU is, where the inputs come from, how to replay

CSV files: comma separated, first line the quoted variable names with ``"time"`` first,
numbers unquoted as C floating point literals (``repr`` of a float), time monotonically
increasing, no comments, below 1 MB.

Inputs are sampled on the communication grid of ``_ref.opt`` (1 ms), so an importer that
only samples inputs at communication points and one that interpolates linearly (as the
rules require) set the same values. The experiments are at most 1000 communication steps
long because fmpy's own cross-check runner (``python -m fmpy.cross_check --simulate``)
passes only ``step_size`` to ``simulate_fmu``, which for co-simulation takes the default
experiment's step and doubles it until there are at most 1000 output points: within 1000
steps it simulates exactly the ``StepSize`` of the ``_ref.opt``.
"""

from __future__ import annotations

import math
import shutil
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FMI_VERSION = "2.0"
FMI_TYPE = "cs"
TOOL_ID = "semiactive-ftc"  # not in fmi-standard.org's tools.csv: the README says so
REL_TOL = 1e-4  # required by the rules; informative only for these fixed-step FMUs
MAX_CSV_BYTES = 1_000_000  # rules, appendix B
DEFAULT_RTOL = 1e-9  # replay: largest allowed deviation relative to the signal's range


@dataclass(frozen=True)
class Experiment:
    start: float
    stop: float
    step: float

    @property
    def times(self) -> np.ndarray:
        n = int(round((self.stop - self.start) / self.step))
        return self.start + self.step * np.arange(n + 1)


# Bump of the input trajectories: 3 cm raised cosine on [0.1, 0.6] s (the paper's bump,
# earlier so that the dynamic FMUs need only 1 s = 1000 steps of 1 ms).
BUMP = {"height": 0.03, "start": 0.1, "duration": 0.5}
LOOP_ALPHA = 0.5  # the leaking damper of the paper's section 5
DYNAMIC = Experiment(0.0, 1.0, 1e-3)
# RoadProfile has no inputs; its default bump is on [1, 1.5] s, so it needs 2 s, at the
# 2 ms step fmpy's runner picks for 2 s (the road has no dynamics to resolve).
ROAD = Experiment(0.0, 2.0, 2e-3)
EXPERIMENTS = {"QuarterCar": DYNAMIC, "RoadProfile": ROAD, "FafeEstimator": DYNAMIC,
               "LpvFtcController": DYNAMIC, "PassiveDamper": DYNAMIC, "Sensors": DYNAMIC,
               "FaultProfile": ROAD, "BaselineController": DYNAMIC}


def _loop_trajectory(exp: Experiment) -> dict[str, np.ndarray]:
    """The LPV-FTC closed loop over the bump (synthesis/closed_loop.py, no FMUs)."""
    from fmus.core.road import bump
    from synthesis.artifact import load
    from synthesis.closed_loop import simulate

    r = simulate(load(), alpha=LOOP_ALPHA, mode="ftc", h=exp.step,
                 t_end=exp.stop - exp.start, **BUMP)
    t = exp.times
    zr_dot = np.array([bump(float(ti), BUMP["height"], BUMP["start"], BUMP["duration"])[1]
                       for ti in t])
    return {"time": t, "zr": r["zr"], "zr_dot": zr_dot, "F_req": r["F_req"],
            "alpha": np.full_like(t, LOOP_ALPHA), "zs": r["zs"], "zs_dot": r["zs_dot"],
            "zus": r["zus"], "zus_dot": r["zus_dot"], "zdef": r["zdef"],
            "zdef_dot": r["zs_dot"] - r["zus_dot"], "alpha_hat": r["alpha_hat"],
            "zs_ddot": r["zs_ddot"], "zus_ddot": r["zus_ddot"],
            # the estimator's and controller's sensors-mode inputs (ignored in their
            # default paper mode)
            "zdef_m": r["zdef"], "zs_ddot_m": r["zs_ddot"], "zus_ddot_m": r["zus_ddot"]}


INPUT_NOTES = {
    "QuarterCar": "zr, zr_dot: the bump; F_req: the LPV-FTC controller's request in that "
                  f"loop; alpha = {LOOP_ALPHA} (a 50 % oil leak) throughout.",
    "FafeEstimator": "zdef, zdef_dot (= zs_dot - zus_dot) and F_req of that loop (mode 1, "
                     "paper; the sensors-mode inputs zdef_m, zs_ddot_m, zus_ddot_m carry the "
                     "loop's true zdef, zs_ddot, zus_ddot and are ignored in that mode).",
    "LpvFtcController": "the plant's zs, zs_dot, zus, zus_dot, the road's zr and the "
                        "estimator's alpha_hat of that loop (measurements = 1, paper; the "
                        "sensor inputs carry the true zdef, zs_ddot, zus_ddot, ignored).",
    "PassiveDamper": "zdef_dot (= zs_dot - zus_dot) of that loop.",
    "BaselineController": "the loop's true zdef, zs_ddot and zus_ddot as its sensor "
                          "inputs and the estimator's alpha_hat (law 1, skyhook, without "
                          "FTC).",
    "Sensors": "the true zdef, zs_ddot and zus_ddot of that loop (default noise, seed 1).",
}


def _variables(fmu: Path) -> tuple[list, list[str], list[str]]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu), validate=True)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    return md, inputs, outputs


def _input_table(names: list[str], traj: dict[str, np.ndarray], md) -> np.ndarray:
    """Structured array ``time`` + ``names``; checks each value against its declared range."""
    by_name = {v.name: v for v in md.modelVariables}
    t = traj["time"]
    table = np.zeros(len(t), dtype=[("time", "f8")] + [(n, "f8") for n in names])
    table["time"] = t
    for n in names:
        y = np.asarray(traj[n], dtype=float)
        v = by_name[n]
        lo = float(v.min) if v.min is not None else -math.inf
        hi = float(v.max) if v.max is not None else math.inf
        if not (np.all(np.isfinite(y)) and y.min() >= lo and y.max() <= hi):
            raise ValueError(f"{md.modelName}: input {n} leaves its range [{lo}, {hi}]")
        table[n] = y
    return table


def _csv_text(table: np.ndarray) -> str:
    names = table.dtype.names
    if any('"' in n or "," in n for n in names):
        raise ValueError(f"variable names must not contain quotes or commas: {names}")
    lines = [",".join(f'"{n}"' for n in names)]
    for row in table:
        values = [float(row[n]) for n in names]
        if not all(math.isfinite(x) for x in values):
            raise ValueError(f"non-finite value in row {values}")
        lines.append(",".join(repr(x) for x in values))
    return "\n".join(lines) + "\n"


def _write_csv(path: Path, table: np.ndarray) -> None:
    from master.engine.results import atomic_write

    text = _csv_text(table)
    if len(text.encode()) > MAX_CSV_BYTES:
        raise ValueError(f"{path.name} would be {len(text)} bytes, above the rules' 1 MB")
    atomic_write(path, text)


def _opt_text(exp: Experiment) -> str:
    # fmpy.util.read_ref_opt_file reads every line "Name, number" (exactly one comma) and
    # requires these four; a non-numeric optional element (SolverType) would break it.
    return (f"StartTime, {exp.start!r}\nStopTime, {exp.stop!r}\nStepSize, {exp.step!r}\n"
            f"RelTol, {REL_TOL!r}\n")


def _simulate(fmu: Path, opts: dict, inputs: np.ndarray | None, outputs: list[str]):
    from fmpy import simulate_fmu

    step = opts["StepSize"]
    return simulate_fmu(str(fmu), start_time=opts["StartTime"], stop_time=opts["StopTime"],
                        step_size=step, output_interval=step, input=inputs,
                        output=outputs, validate=True)


def _readme(model: str, md, exp: Experiment, inputs: list[str], outputs: list[str],
            version: str) -> str:
    if inputs:
        source = ("Inputs (`_in.csv`, one row per communication point, linear interpolation "
                  "in between as the rules require) are the LPV-FTC closed loop of "
                  "`synthesis/closed_loop.py` (no FMUs) over a "
                  f"{BUMP['height'] * 100:g} cm raised-cosine bump on "
                  f"[{BUMP['start']:g}, {BUMP['start'] + BUMP['duration']:g}] s with the "
                  f"damper at alpha = {LOOP_ALPHA}: {INPUT_NOTES[model]}")
    else:
        source = ("No inputs; the FMU's default parameters give the paper's 3 cm bump on "
                  "[1, 1.5] s at 30 km/h.")
    return f"""# {model}

{md.description or model}

FMI {md.fmiVersion} co-simulation FMU exported by semiactive-ftc {version} with
{md.generationTool} (a Python FMU: the host needs a CPython 3.11 with numpy; see the
project's docs/fmus.md, "Using the FMUs in other tools"). `semiactive-ftc` is not a tool listed in
fmi-standard.org's `tools.csv`, so this folder follows the cross-check layout and rules
but is not a submission to the public repository.

## Experiment (`{model}_ref.opt`)

Start {exp.start:g} s, stop {exp.stop:g} s, fixed communication step {exp.step:g} s, all
parameters at their start values. `RelTol` is required by the rules; the FMU ignores it
(its internal methods are fixed-step).

## Signals

{source}

`{model}_ref.csv`: every output ({", ".join(outputs)}) at every communication point,
computed with fmpy `simulate_fmu` (step {exp.step:g} s).

## Replay

    python -m fmpy.cross_check --fmus_dir <this tree's fmus folder> --simulate

or `master.interop.cross_check.replay(<this folder>)`, which also reports the largest deviations.
Generated by `semiactive-ftc cross-check`.
"""


def generate(out_dir: Path, fmu_dir: Path) -> list[Path]:
    """Write the cross-check folder of every FMU in ``fmu_dir``; return the folders.

    ``fmu_dir`` must hold every FMU of ``fmus.build.SPECS`` (``semiactive-ftc build``); the
    folders are ``out_dir/fmus/2.0/cs/<platform>/semiactive-ftc/<version>/<Model>/``.
    """
    import fmpy

    from fmus import provenance
    from fmus.build import SPECS

    out_dir, fmu_dir = Path(out_dir), Path(fmu_dir)
    version = provenance.package_version()
    root = out_dir / "fmus" / FMI_VERSION / FMI_TYPE / fmpy.platform / TOOL_ID / version
    loops: dict[Experiment, dict[str, np.ndarray]] = {}
    folders = []
    for spec in SPECS:
        model = spec.model
        fmu = fmu_dir / f"{model}.fmu"
        if not fmu.is_file():
            raise FileNotFoundError(f"{fmu} is missing; run `semiactive-ftc build`")
        md, inputs, outputs = _variables(fmu)
        exp = EXPERIMENTS[model]
        folder = root / model
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        shutil.copy2(fmu, folder / f"{model}.fmu")
        (folder / f"{model}_ref.opt").write_text(_opt_text(exp))
        table = None
        if inputs:
            if exp not in loops:
                loops[exp] = _loop_trajectory(exp)
            table = _input_table(inputs, loops[exp], md)
            _write_csv(folder / f"{model}_in.csv", table)
        opts = {"StartTime": exp.start, "StopTime": exp.stop, "StepSize": exp.step}
        result = _simulate(folder / f"{model}.fmu", opts, table, outputs)
        if len(result) != len(exp.times) or not np.allclose(result["time"], exp.times,
                                                            rtol=0, atol=1e-9):
            raise RuntimeError(f"{model}: fmpy did not step on the {exp.step} s grid")
        ref = np.zeros(len(result), dtype=[("time", "f8")] + [(n, "f8") for n in outputs])
        for n in ref.dtype.names:
            ref[n] = result[n]
        _write_csv(folder / f"{model}_ref.csv", ref)
        (folder / "README.md").write_text(_readme(model, md, exp, inputs, outputs, version))
        folders.append(folder)
    return folders


def replay(folder: Path, rtol: float = DEFAULT_RTOL) -> dict:
    """Re-simulate the FMU in ``folder`` from its ``_ref.opt``/``_in.csv``; compare.

    Returns ``model``; ``fmpy_outliers`` (``fmpy.util.validate_result``: the largest
    fraction of samples outside fmpy's epsilon band over all signals; fmpy's cross-check
    marks a result passed below 0.1 and fully green at 0); ``fmpy_problem``
    (``fmpy.cross_check.validate_result``, None if none); ``max_abs`` and ``max_rel``
    per output (the largest |result - reference| on the reference's time points, and that
    over the reference signal's range, or over 1 if the reference is constant 0);
    ``passed``: no fmpy problem, no outlier and every ``max_rel`` <= ``rtol``.
    """
    from fmpy.cross_check import validate_result as validate_cc
    from fmpy.util import read_csv, read_ref_opt_file, validate_result

    folder = Path(folder)
    model = folder.name
    opts = read_ref_opt_file(str(folder / f"{model}_ref.opt"))
    in_csv = folder / f"{model}_in.csv"
    inputs = read_csv(str(in_csv)) if in_csv.is_file() else None
    reference = read_csv(str(folder / f"{model}_ref.csv"))
    outputs = list(reference.dtype.names[1:])
    result = _simulate(folder / f"{model}.fmu", opts, inputs, outputs)
    rel_out = float(validate_result(result, reference, stop_time=opts["StopTime"]))
    with warnings.catch_warnings():  # fmpy imports scipy.ndimage.filters (deprecated)
        warnings.simplefilter("ignore", DeprecationWarning)
        problem = validate_cc(result=result, reference=reference,
                              t_start=opts["StartTime"], t_stop=opts["StopTime"])
    t_ref, t_res = reference["time"], result["time"]
    max_abs, max_rel = {}, {}
    for n in outputs:
        y = np.interp(t_ref, t_res, result[n])
        dev = float(np.max(np.abs(y - reference[n])))
        span = float(np.ptp(reference[n])) or (abs(float(reference[n][0])) or 1.0)
        max_abs[n], max_rel[n] = dev, dev / span
    passed = (problem is None and rel_out == 0.0
              and all(v <= rtol for v in max_rel.values()))
    return {"model": model, "fmpy_outliers": rel_out, "fmpy_problem": problem,
            "max_abs": max_abs, "max_rel": max_rel, "samples": int(len(result)),
            "passed": bool(passed)}
