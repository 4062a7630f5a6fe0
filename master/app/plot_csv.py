"""``semiactive-ftc plot``: any result CSV as a PNG, one subplot per unit.

A result CSV (:mod:`master.engine.results`) holds ``time`` and then ``instance.variable``
columns. Units come from the ``modelDescription.xml`` of the FMUs in a folder (by default
the build folder, when it exists; nothing is built): a column gets the unit its variable
name is declared with, when every FMU that declares that name agrees on it.
"""

from __future__ import annotations

import fnmatch
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fmus.errors import InputError, UsageError

from ..engine.results import Result, read_csv

MAX_DEFAULT = 32  # columns plotted when --vars is not given
UNKNOWN = "unit unknown"


def units_from_fmus(folder: Path | None) -> dict[str, str]:
    """Variable name -> unit over every FMU in ``folder`` (names with conflicting units are
    left out); empty if there is no such folder."""
    if folder is None or not Path(folder).is_dir():
        return {}
    from fmpy import read_model_description

    seen: dict[str, set[str]] = {}
    for fmu in sorted(Path(folder).glob("*.fmu")):
        try:
            md = read_model_description(str(fmu), validate=False)
        except Exception:
            continue  # not an FMU we can read: its columns stay without a unit
        for v in md.modelVariables:
            if v.type == "Real":
                seen.setdefault(v.name, set()).add(v.unit or "")
    return {name: units.pop() for name, units in seen.items() if len(units) == 1}


def column_unit(column: str, units: dict[str, str]) -> str:
    """The unit of ``instance.variable`` (or of a bare variable name), or :data:`UNKNOWN`."""
    var = column.partition(".")[2] or column
    unit = units.get(var)
    return UNKNOWN if not unit else unit


def select(columns: Sequence[str], patterns: Sequence[str] | None,
           results: Sequence[Result] = ()) -> tuple[list[str], int]:
    """The columns to plot and how many the default left out.

    ``patterns``: names or shell patterns (``plant.z*``), each may hold several separated by
    commas; each must match a column. None: every column that is not constant in some
    result, at most :data:`MAX_DEFAULT`."""
    if patterns:
        chosen: dict[str, None] = {}
        for item in patterns:
            for pat in filter(None, (p.strip() for p in item.split(","))):
                hits = fnmatch.filter(columns, pat)
                if not hits:
                    raise UsageError(f"--vars {pat!r} matches no column; the columns are: "
                                     f"{', '.join(columns)}")
                chosen.update(dict.fromkeys(hits))
        return list(chosen), 0
    varying = [c for c in columns
               if any(c in r.names and len(r[c]) and np.ptp(r[c]) > 0 for r in results)]
    picked = varying or list(columns)
    return picked[:MAX_DEFAULT], max(0, len(picked) - MAX_DEFAULT)


def groups(columns: Sequence[str], units: dict[str, str]) -> list[tuple[str, list[str]]]:
    """(unit, columns) in order of first appearance; a column of unknown unit is alone."""
    out: dict[str, list[str]] = {}
    for c in columns:
        unit = column_unit(c, units)
        key = f"{UNKNOWN}: {c}" if unit == UNKNOWN else unit
        out.setdefault(key, []).append(c)
    return [(UNKNOWN if k.startswith(UNKNOWN) else k, cols) for k, cols in out.items()]


def read(path: Path) -> Result:
    """A result CSV, or :class:`InputError` naming the file."""
    if not path.is_file():
        raise InputError(f"{path}: no such file" if not path.exists() else
                         f"{path}: not a file")
    what = "not a result CSV (time, then instance.variable columns, one row or more)"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's "input contained no data": said below
            res = read_csv(path)
    except (ValueError, OSError, IndexError) as e:
        raise InputError(f"{path}: {what}: {e}") from None
    with open(path) as f:
        header = f.readline().strip().split(",")
    if header[0] != "time" or len(header) < 2 or res.data.size == 0:
        raise InputError(f"{path}: {what}")
    return res


def in_result_set(out: Path) -> Path | None:
    """The folder of ``out`` if it is a run's result set (it holds ``metrics.json``),
    which the next ``run`` into it replaces as a whole."""
    folder = Path(out).parent
    return folder if (folder / "metrics.json").is_file() else None


def _ylabel(unit: str) -> str:
    return "dimensionless" if unit == "1" else unit


def plot(csvs: Sequence[Path], out: Path | None = None, variables: Sequence[str] | None = None,
         fmu_dir: Path | None = None) -> Path:
    """Plot ``variables`` (default: see :func:`select`) of the result CSVs ``csvs`` against
    time, overlaid, one subplot per unit; write ``out`` (default: the first CSV with
    ``.png``) and return its path."""
    from .plots import plt, save

    if not csvs:
        raise UsageError("no result CSV given")
    if fmu_dir is None:
        from fmus.build import DEFAULT_OUT

        fmu_dir = DEFAULT_OUT
    paths = [Path(p) for p in csvs]
    results = [read(p) for p in paths]
    columns = list(dict.fromkeys(n for r in results for n in r.names[1:]))
    chosen, left_out = select(columns, variables, results)
    if left_out:
        print(f"semiactive-ftc plot: {left_out} more columns not shown; choose with --vars",
              file=sys.stderr)
    units = units_from_fmus(fmu_dir)
    panels = groups(chosen, units)
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.2 * len(panels) + 0.9),
                             sharex=True, squeeze=False)
    styles = ("-", "--", ":", "-.")
    for ax, (unit, cols) in zip(axes[:, 0], panels):
        k = 0
        for i, (path, res) in enumerate(zip(paths, results)):
            t = res[res.names[0]]
            for j, c in enumerate(cols):  # colour: the column; line style: the file
                if c not in res.names:
                    continue
                label = c if len(paths) == 1 else f"{path.stem}: {c}"
                ax.plot(t, res[c], label=label, lw=1.1, color=f"C{j % 10}",
                        ls=styles[(i + j // 10) % len(styles)])
                k += 1
        ax.set_ylabel(_ylabel(unit))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small", ncol=1 if k <= 4 else 2)
    axes[-1, 0].set_xlabel(f"{results[0].names[0]} (s)")
    notes = [f"{p.name}: incomplete ({(r.metadata.get('error') or 'no error recorded')[:90]})"
             for p, r in zip(paths, results) if r.metadata and not r.complete]
    fig.suptitle(", ".join(p.name for p in paths)
                 + ("".join(f"\n{n}" for n in notes) if notes else ""), fontsize="medium")
    fig.tight_layout()
    out = Path(out) if out is not None else paths[0].with_suffix(".png")
    folder = in_result_set(out)
    if folder is not None:
        print(f"semiactive-ftc plot: {folder}/ is a run's result set; the next run into "
              "it replaces the folder, this figure with it (--out to keep it elsewhere)",
              file=sys.stderr)
    return save(fig, out)
