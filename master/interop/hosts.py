"""Run an ``.ssp`` in third-party masters: libcosim (``libcosimpy``), Ecos (``ecospy``
in-process, and the ``ecos`` command-line host) and our own fmpy master, and compare.

All tools return a :class:`~master.engine.results.Result` with ``time`` and the requested
``instance.variable`` signals sampled at every communication point from the start time.

Coupling schemes (read from the sources of libcosim and Ecos, checked numerically here):
both step every instance with the inputs of the previous communication point (Jacobi)
and transfer every connection once after the step, from outputs read right after each
FMU's own ``doStep`` (before its new inputs are set). Our master's ``algorithm="jacobi"``
is the same scheme provided every direct feed-through output is read before its FMU's
inputs are updated in the propagation (true of the scenarios' stepping orders, where the
plant comes first).

A third-party host may crash the process (a segfault inside native code);
:func:`run_isolated` runs one tool in a subprocess so that a crash becomes an
:class:`InteropError` instead.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import site
import stat
import subprocess
import sys
import sysconfig
import tempfile
import time as _time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fmus.errors import InteropError
from fmus.libpython import shared_libpython

from ..engine.results import Result, read_csv, write
from ..engine.system import Connection

TOOLS = ("ours", "libcosim", "ecospy", "ecos-cli", "omsimulator-cli", "omsimulator-python")
PARAMETER_SET = "initialValues"  # master.interop.ssp.PARAMETER_SET; Ecos applies sets by name only


# -- environment for non-Python hosts ---------------------------------------------------


def libpython() -> Path:
    """The shared libpython of the running interpreter (what a C/C++ host must preload)."""
    lib = shared_libpython()
    if lib is not None:
        return lib
    raise InteropError("this Python has no shared libpython (built without "
                       "--enable-shared): pythonfmu FMUs cannot run in a non-Python host")


def python_path() -> list[str]:
    """Folders a host's embedded Python needs: site-packages (numpy, pythonfmu) and any
    non-standard sys.path entry (.pth additions such as editable installs). Not
    ``sys.path[0]``: the running script's folder (``.venv/bin`` for the console script) or
    the working directory, which says nothing about where the packages are."""
    std = {sysconfig.get_path("stdlib"), sysconfig.get_path("platstdlib")}
    paths: list[str] = []
    for p in [*site.getsitepackages(), *sys.path[1:]]:
        if not p or p in paths or not Path(p).is_dir() or p in std:
            continue
        if Path(p).name == "lib-dynload" or p.endswith(".zip"):
            continue
        paths.append(p)
    return paths


def host_env() -> dict[str, str]:
    """``semiactive-ftc host-env``: LD_PRELOAD, PYTHONHOME and PYTHONPATH with which a
    C/C++ FMI host (ecos, cosim, OMSimulator, ...) runs our pythonfmu FMUs in this
    installation's Python. Optional: the FMUs' loader finds the Python recorded at build
    time by itself; this is for a host that wants to choose the Python."""
    return {
        "LD_PRELOAD": str(libpython()),
        "PYTHONHOME": sys.base_prefix,
        "PYTHONPATH": os.pathsep.join(python_path()),
    }


def host_env_lines(shell: bool = True) -> str:
    """``host_env()`` as ``export NAME='value'`` lines (or plain ``NAME=value``)."""
    env = host_env()
    if shell:
        return "\n".join(f"export {k}='{v}'" for k, v in env.items())
    return "\n".join(f"{k}={v}" for k, v in env.items())


# -- third-party tools on this machine -----------------------------------------------------

ROOT = Path(__file__).resolve().parents[2]
# where third-party tools are looked for when their variable is unset: ../shared/tools
# beside the checkout (docs/tools.md says where to get and how to build each)


def _main_checkout(root: Path) -> Path:
    """The checkout a git worktree ``root`` belongs to (``root`` itself otherwise): its
    ``.git`` file names the worktree's git dir, whose ``commondir`` is the main one's."""
    dotgit = root / ".git"
    try:
        if dotgit.is_file():
            gitdir = Path(dotgit.read_text().split("gitdir:", 1)[1].strip())
            common = (gitdir / (gitdir / "commondir").read_text().strip()).resolve()
            return common.parent
    except (OSError, IndexError):
        pass
    return root


# beside the checkout, or beside the main checkout of a worktree
SHARED_TOOLS = tuple(dict.fromkeys(r.parent / "shared" / "tools"
                                   for r in (ROOT, _main_checkout(ROOT))))


def shared_tool(env_var: str, relative: str) -> tuple[Path | None, str]:
    """A third-party tool: ``$env_var`` if set, else ``<shared>/tools/<relative>``; returns
    (path or None, where it was looked for) for a skip reason."""
    if os.environ.get(env_var):
        p = Path(os.environ[env_var])
        return (p if p.exists() else None), f"${env_var} = {p}"
    for base in SHARED_TOOLS:
        if (base / relative).exists():
            return base / relative, str(base / relative)
    return None, (f"${env_var} (unset) or " + " or ".join(str(b / relative)
                                                       for b in SHARED_TOOLS))


def clean_env(**extra: str) -> dict[str, str]:
    """The environment of a user who set nothing up: ``env -i PATH=/usr/bin:/bin HOME``."""
    env = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME") or str(Path.home())}
    env.update(extra)
    return env


# -- Ecos binaries -------------------------------------------------------------------------


def ecos_binaries() -> Path:
    """The folder of ecospy's bundled ``ecos`` / ``proxyfmu`` executables."""
    import importlib.util

    spec = importlib.util.find_spec("ecospy")
    if spec is None or spec.origin is None:
        raise InteropError("ecospy is not installed (pip install 'semiactive-ftc[interop]')")
    return Path(spec.origin).parent / "binaries"


def ensure_executable() -> list[Path]:
    """Restore the run bit of ecospy's bundled executables (its wheel ships them without
    it); returns the ones changed."""
    changed = []
    for name in ("ecos", "proxyfmu"):
        p = ecos_binaries() / name
        if p.is_file() and not os.access(p, os.X_OK):
            try:
                p.chmod(p.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
            except OSError as e:
                raise InteropError(f"{p} is not executable and cannot be made so: {e}") from e
            changed.append(p)
    return changed


# -- one run per tool -------------------------------------------------------------------------


def _default_experiment(ssp: Path, stop: float | None, step: float | None
                        ) -> tuple[float, float, float]:
    from ..scenarios import STEP, STOP_TIME
    from . import ssp as sspmod

    with tempfile.TemporaryDirectory() as tmp:
        _, exp = sspmod.read(ssp, Path(tmp))
    step = step if step is not None else (exp.step or STEP)
    stop = stop if stop is not None else (exp.stop if exp.stop is not None else STOP_TIME)
    return exp.start, stop, step


def _steps(start: float, stop: float, step: float) -> int:
    n = round((stop - start) / step)
    if n < 1 or abs(start + n * step - stop) > 1e-9 * max(1.0, abs(stop)):
        raise InteropError(f"stop time {stop} s is not a whole number of {step} s steps")
    return n


def run_ours(ssp: Path, signals: list[str], stop: float | None = None,
             step: float | None = None, algorithm: str = "jacobi", **options) -> Result:
    """Our fmpy master on the SSP (Jacobi by default, the scheme of libcosim and Ecos);
    ``options`` go to :func:`master.engine.cosim.simulate`."""
    from ..engine.slave import stderr_sink
    from .ssp import simulate_file

    start, stop, step = _default_experiment(Path(ssp), stop, step)
    res = simulate_file(Path(ssp), step, stop, algorithm, record=list(signals),
                        sink=stderr_sink(min_status=3), **options)
    names = list(signals)
    table = np.column_stack([res["time"]] + [res[n] for n in names])
    meta = dict(res.metadata, tool="ours")
    return Result.from_table(names, table, meta)


def run_libcosim(ssp: Path, signals: list[str], stop: float | None = None,
                 step: float | None = None) -> Result:
    """libcosim through libcosimpy: ``cosim_ssp_fixed_step_execution_create`` on the
    archive, a time-series observer on every signal, ``simulate_until(stop)``."""
    from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32

    from libcosimpy import _internal
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    start, stop, step = _default_experiment(Path(ssp), stop, step)
    n = _steps(start, stop, step)
    ns = round(step * 1e9)
    wall0 = _time.perf_counter()
    try:
        ex = CosimExecution.from_ssp_file(str(ssp), step_size=ns)
    except AssertionError as e:
        raise InteropError(f"libcosim cannot load {ssp}: "
                           f"{_internal.get_last_error_message()}") from e
    obs = CosimObserver.create_time_series(buffer_size=n + 2)
    ex.add_observer(obs)
    refs: list[tuple[int, int]] = []
    for sig in signals:
        inst, var = Connection.split(sig)
        idx = ex.slave_index_from_instance_name(inst)
        if idx is None or idx < 0:
            raise InteropError(f"libcosim: no instance {inst!r}")
        vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}.get(var)
        if vr is None:
            raise InteropError(f"libcosim: {inst} has no variable {var!r}")
        if not obs.start_time_series(idx, vr, CosimVariableType.REAL):
            raise InteropError(f"libcosim: cannot observe {sig}")
        refs.append((idx, vr))
    if not ex.simulate_until(round((start + n * step) * 1e9)):
        raise InteropError(f"libcosim simulation failed: {_internal.get_last_error_message()}")
    wall = _time.perf_counter() - wall0
    # libcosimpy's time_series_real_samples drops samples (it trims by counting step
    # number 0): call the C function directly.
    get = _internal.wrap_function(
        lib=_internal.libcosimc(), funcname="cosim_observer_slave_get_real_samples",
        argtypes=[POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t,
                  POINTER(c_double), POINTER(c_int64), POINTER(c_int64)],
        restype=c_int64)
    cols = []
    times = None
    for idx, vr in refs:
        vals, steps_, tps = (c_double * (n + 1))(), (c_int64 * (n + 1))(), (c_int64 * (n + 1))()
        got = get(obs.ptr(), idx, vr, 0, n + 1, vals, steps_, tps)
        if got != n + 1:
            raise InteropError(f"libcosim returned {got} samples instead of {n + 1}")
        cols.append(np.array(vals[:]))
        if times is None:
            times = np.array(tps[:], dtype=float) * 1e-9
    table = np.column_stack([times] + cols)
    meta = {"tool": "libcosim", "step": step, "stop_time": stop, "start_time": start,
            "complete": True, "wall_time": wall, "algorithm": "jacobi (fixed_step_algorithm)"}
    return Result.from_table(list(signals), table, meta)


def run_ecospy(ssp: Path, signals: list[str], stop: float | None = None,
               step: float | None = None) -> Result:
    """Ecos through ecospy: ``EcosSimulation(ssp_path=...)``, ``init`` with the
    :data:`PARAMETER_SET` parameter set, one ``step()`` and ``get_real`` per point."""
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level("err")
    start, stop, step = _default_experiment(Path(ssp), stop, step)
    n = _steps(start, stop, step)
    ids = [sig.replace(".", "::", 1) for sig in signals]
    wall0 = _time.perf_counter()
    sim = EcosSimulation(step_size=step, ssp_path=str(ssp))
    try:
        if not sim.init(start, PARAMETER_SET):
            raise InteropError(f"ecos init failed: {EcosLib.get_last_error()}")
        table = np.empty((n + 1, len(ids) + 1))
        table[0] = [start] + [sim.get_real(i) for i in ids]
        for k in range(1, n + 1):
            sim.step()
            table[k, 0] = start + k * step
            table[k, 1:] = [sim.get_real(i) for i in ids]
        t_end = sim.get_time()
        sim.terminate()
    finally:
        sim.free()
    wall = _time.perf_counter() - wall0
    meta = {"tool": "ecospy", "step": step, "stop_time": stop, "start_time": start,
            "complete": True, "wall_time": wall, "ecos_end_time": t_end,
            "algorithm": "jacobi (fixed_step_algorithm)"}
    return Result.from_table(list(signals), table, meta)


def ecos_cli_command(ssp: Path, stop: float, step: float, start: float = 0.0,
                     csv_config: Path | None = None) -> list[str]:
    """The ``ecos simulate`` command line for an SSP (run it with :func:`host_env`)."""
    cmd = [str(ecos_binaries() / "ecos"), "simulate", "--path", str(ssp),
           "--startTime", repr(float(start)), "--stopTime", repr(float(stop)),
           "--stepSize", repr(float(step)), "--parameterSet", PARAMETER_SET,
           "--noParallel", "--logLevel", "warn"]
    if csv_config is not None:
        cmd += ["--csvConfig", str(csv_config)]
    return cmd


def run_ecos_cli(ssp: Path, signals: list[str], stop: float | None = None,
                 step: float | None = None, env: dict[str, str] | None = None,
                 timeout: float = 900.0) -> Result:
    """The ``ecos`` C++ command-line host in a clean environment (:func:`clean_env`: the
    FMUs' loader finds their Python itself); ``env`` instead runs it in this process's
    environment without LD_PRELOAD / PYTHONHOME / PYTHONPATH, plus ``env`` (e.g.
    :func:`host_env`, for a host that chooses its Python).

    It writes ``<ssp stem>.csv`` in its working folder with ``std::to_string`` (6
    decimals), so its values are quantised to 1e-6. It steps while ``t + h <= stop`` with
    ``t`` accumulated by repeated addition, which skips the last step of e.g. 6 s at 1 ms:
    the command gets ``--stopTime stop + h/2``.
    """
    ensure_executable()
    start, stop, step = _default_experiment(Path(ssp), stop, step)
    n = _steps(start, stop, step)
    ssp = Path(ssp).resolve()
    with tempfile.TemporaryDirectory(prefix="ecos_cli_") as tmp:
        work = Path(tmp)
        cfg = work / "csv_config.xml"
        by_inst: dict[str, list[str]] = {}
        for sig in signals:
            inst, var = Connection.split(sig)
            by_inst.setdefault(inst, []).append(var)
        comps = "".join(
            f'<ecos:component name="{i}">'
            + "".join(f'<ecos:variable name="{v}"/>' for v in vs) + "</ecos:component>"
            for i, vs in by_inst.items())
        cfg.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<ecos:CsvConfig '
                       'xmlns:ecos="http://github.com/Ecos-platform/ecos">'
                       f"<ecos:components>{comps}</ecos:components></ecos:CsvConfig>\n")
        if env is None:
            full_env = clean_env()
        else:
            full_env = {k: v for k, v in os.environ.items()
                        if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
            full_env.update(env)
        wall0 = _time.perf_counter()
        proc = subprocess.run(ecos_cli_command(ssp, stop + 0.5 * step, step, start, cfg),
                              cwd=work,
                              env=full_env, capture_output=True, text=True,
                              timeout=timeout, stdin=subprocess.DEVNULL)
        wall = _time.perf_counter() - wall0
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
            raise InteropError(f"ecos exited with status {proc.returncode}: "
                               + " | ".join(tail))
        out = work / f"{ssp.stem}.csv"
        if not out.is_file():
            raise InteropError(f"ecos wrote no {out.name}: {proc.stdout[-500:]}")
        table, names = _read_ecos_csv(out)
    cols = []
    for sig in signals:
        key = sig.replace(".", "::", 1) + "[REAL]"
        if key not in names:
            raise InteropError(f"ecos CSV has no column {key}; columns: {names}")
        cols.append(table[:, names.index(key)])
    data = np.column_stack([table[:, names.index("time")]] + cols)
    if data.shape[0] != n + 1:
        raise InteropError(f"ecos wrote {data.shape[0]} rows instead of {n + 1}")
    meta = {"tool": "ecos-cli", "step": step, "stop_time": stop, "start_time": start,
            "complete": True, "wall_time": wall, "algorithm": "jacobi (fixed_step_algorithm)",
            "command": ecos_cli_command(ssp, stop, step, start)}
    return Result.from_table(list(signals), data, meta)


def _read_ecos_csv(path: Path) -> tuple[np.ndarray, list[str]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    names = [c.strip() for c in rows[0]]
    table = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float)
    return table, names


# -- OMSimulator (CLI and Python package), built for this machine in shared/tools ----------


def omsimulator_home() -> Path:
    """OMSimulator's install folder (``bin/OMSimulator``, ``lib/x86_64-linux-gnu``):
    ``$SFTC_OMSIMULATOR``, else ``shared/tools/omsimulator``."""
    home, where = shared_tool("SFTC_OMSIMULATOR", "omsimulator")
    if home is None or not (home / "bin" / "OMSimulator").is_file():
        raise InteropError(f"OMSimulator not found ({where})")
    return home


def _oms_fail(tool: str, proc: subprocess.CompletedProcess) -> InteropError:
    tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
    return InteropError(f"{tool} exited with status {proc.returncode}: " + " | ".join(tail))


def _complete_rows(tool: str, data: np.ndarray, n: int, log: str) -> None:
    """OMSimulator reports success (status ok, exit 0) after an FMU discarded a step: it
    just stops. A short result is that failure; the FMU's own message is in its log."""
    if data.shape[0] != n + 1:
        last = float(data[-1, 0]) if data.size else float("nan")
        errors = [ln.strip() for ln in log.splitlines() if "error" in ln.lower()][:3]
        raise InteropError(f"{tool} stopped after {data.shape[0]} of {n + 1} points (last "
                           f"t = {last:g} s) although it reported success: "
                           + (" | ".join(errors) or "no error in its log"))


def run_omsimulator_cli(ssp: Path, signals: list[str], stop: float | None = None,
                        step: float | None = None, timeout: float = 900.0,
                        launcher: Sequence[str] = (), env: dict[str, str] | None = None
                        ) -> Result:
    """The ``OMSimulator`` C++ command line in a clean environment (or ``env``), started
    through ``launcher`` (a command prefix, e.g. a mount namespace) if given. It ignores
    the archive's stop time (default 1 s), so ``--stopTime`` is always given,
    ``--stepSize`` too; ``--stripRoot=true`` gives the plain ``instance.variable`` names
    (without it: a doubled system prefix, ``bump_ftc.bump_ftc.plant.zs``). CSV values carry
    12 digits."""
    home = omsimulator_home()
    start, stop, step = _default_experiment(Path(ssp), stop, step)
    n = _steps(start, stop, step)
    ssp = Path(ssp).resolve()
    with tempfile.TemporaryDirectory(prefix="oms_cli_") as tmp:
        cmd = [str(home / "bin" / "OMSimulator"), str(ssp), f"--startTime={start!r}",
               f"--stopTime={stop!r}", f"--stepSize={step!r}", "--stripRoot=true",
               "--resultFile=result.csv", f"--tempDir={tmp}"]
        wall0 = _time.perf_counter()
        proc = subprocess.run([*launcher, *cmd], cwd=tmp,
                              env=clean_env() if env is None else env, capture_output=True,
                              text=True, timeout=timeout, stdin=subprocess.DEVNULL)
        wall = _time.perf_counter() - wall0
        if proc.returncode != 0:
            raise _oms_fail("OMSimulator", proc)
        out = Path(tmp) / "result.csv"
        if not out.is_file():
            raise InteropError(f"OMSimulator wrote no result: {proc.stdout[-500:]}")
        table, names = _read_ecos_csv(out)
    table = table.reshape(-1, len(names))
    # After a change of some output it writes a point twice: right after the steps, then
    # after the propagation; the second row is the consistent one (what others record).
    keep = np.r_[table[1:, 0] != table[:-1, 0], True]
    table = table[keep]
    _complete_rows("OMSimulator", table, n, proc.stdout + proc.stderr)
    missing = [s for s in signals if s not in names]
    if missing:
        raise InteropError(f"OMSimulator's result has no {missing}; columns: {names}")
    data = np.column_stack([table[:, 0]] + [table[:, names.index(s)] for s in signals])
    meta = {"tool": "omsimulator-cli", "step": step, "stop_time": stop, "start_time": start,
            "complete": True, "wall_time": wall, "algorithm": "omsimulator (ma)",
            "command": cmd}
    return Result.from_table(list(signals), data, meta)


# Runs in OMSimulator's Python package (a subprocess of the calling Python, no host-env):
# the archive's own parameter bindings, stepUntil every communication point, getValue.
_OMS_PY_DRIVER = r"""
import json, sys
from OMSimulator import SSP, CRef
ssp_path, out, start, stop, step, n = sys.argv[1:7]
signals = sys.argv[7:]
start, stop, step, n = float(start), float(stop), float(step), int(n)
model = SSP(ssp_path).instantiate()
root = next(k for k, v in model.mappedCrefs.items() if v == "model.root")
model.setStopTime(stop)
model.initialize()
crefs = [CRef(root, *s.split(".", 1)) for s in signals]
rows = [[model.getTime()] + [model.getValue(c) for c in crefs]]
for k in range(1, n + 1):
    # its time is accumulated by addition: aiming at t_k itself, an ulp below it, would
    # take one step more
    model.stepUntil(start + (k - 0.5) * step)
    rows.append([model.getTime()] + [model.getValue(c) for c in crefs])
model.terminate()
model.delete()
json.dump(rows, open(out, "w"))
"""


def run_omsimulator_python(ssp: Path, signals: list[str], stop: float | None = None,
                           step: float | None = None, timeout: float = 900.0) -> Result:
    """OMSimulator's Python package, imported by this Python (a Python host: the FMUs use
    its interpreter) in a subprocess whose environment is clean except for the package's
    own PYTHONPATH and LD_LIBRARY_PATH. The package ignores the archive's step annotation
    (its default step is 1 ms); every point is reached with ``stepUntil``."""
    home = omsimulator_home()
    start, stop, step = _default_experiment(Path(ssp), stop, step)
    n = _steps(start, stop, step)
    lib = home / "lib" / "x86_64-linux-gnu"
    with tempfile.TemporaryDirectory(prefix="oms_py_") as tmp:
        out = Path(tmp) / "rows.json"
        cmd = [sys.executable, "-c", _OMS_PY_DRIVER, str(Path(ssp).resolve()), str(out),
               repr(start), repr(stop), repr(step), str(n), *signals]
        wall0 = _time.perf_counter()
        proc = subprocess.run(cmd, cwd=tmp, env=clean_env(PYTHONPATH=str(lib),
                                                          LD_LIBRARY_PATH=str(lib)),
                              capture_output=True, text=True, timeout=timeout,
                              stdin=subprocess.DEVNULL)
        wall = _time.perf_counter() - wall0
        if proc.returncode != 0 or not out.is_file():
            raise _oms_fail("OMSimulator (Python)", proc)
        data = np.array(json.loads(out.read_text()), dtype=float)
    times = start + step * np.arange(n + 1)
    if np.max(np.abs(data[:, 0] - times)) > 1e-9 * max(1.0, abs(stop)):
        raise InteropError(f"OMSimulator (Python) did not reach every communication point "
                           f"(worst: t = {data[np.argmax(np.abs(data[:, 0] - times)), 0]!r} "
                           f"for {times[np.argmax(np.abs(data[:, 0] - times))]!r})")
    data[:, 0] = times
    meta = {"tool": "omsimulator-python", "step": step, "stop_time": stop,
            "start_time": start, "complete": True, "wall_time": wall,
            "algorithm": "omsimulator (ma)"}
    return Result.from_table(list(signals), data, meta)


RUNNERS = {"ours": run_ours, "libcosim": run_libcosim, "ecospy": run_ecospy,
           "ecos-cli": run_ecos_cli, "omsimulator-cli": run_omsimulator_cli,
           "omsimulator-python": run_omsimulator_python}


def run(tool: str, ssp: Path, signals: list[str], stop: float | None = None,
        step: float | None = None) -> Result:
    """Run ``ssp`` in ``tool`` (one of :data:`TOOLS`) in this process."""
    if tool not in RUNNERS:
        raise InteropError(f"tool {tool!r} is not known; choose one of {TOOLS}")
    return RUNNERS[tool](Path(ssp), list(signals), stop, step)


def run_isolated(tool: str, ssp: Path, signals: list[str], stop: float | None = None,
                 step: float | None = None, timeout: float = 900.0) -> Result:
    """:func:`run` in a fresh Python subprocess: a crash of the tool (segfault, abort) or a
    hang becomes an :class:`InteropError` naming the exit status and the last lines."""
    with tempfile.TemporaryDirectory(prefix=f"interop_{tool}_") as tmp:
        out = Path(tmp) / "result.csv"
        cmd = [sys.executable, "-m", "master.interop.hosts", tool, str(Path(ssp).resolve()),
               "--out", str(out), "--signals", *signals]
        if stop is not None:
            cmd += ["--stop", repr(float(stop))]
        if step is not None:
            cmd += ["--step", repr(float(step))]
        root = str(Path(__file__).resolve().parent.parent)
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [root, env.get("PYTHONPATH")]))
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                                  env=env, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired as e:
            raise InteropError(f"{tool} did not finish within {timeout:g} s") from e
        if proc.returncode != 0 or not out.is_file():
            how = (f"was killed by signal {-proc.returncode}" if proc.returncode < 0
                   else f"exited with status {proc.returncode}")
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
            raise InteropError(f"{tool} {how}: " + " | ".join(tail))
        return read_csv(out)


def max_differences(a: Result, b: Result, signals: list[str]) -> dict[str, float]:
    """Largest absolute difference per signal over the common time grid (which must
    agree to 1e-9 s)."""
    if len(a.data) != len(b.data):
        raise InteropError(f"different sample counts: {len(a.data)} and {len(b.data)}")
    dt = float(np.max(np.abs(a["time"] - b["time"])))
    if dt > 1e-9:
        raise InteropError(f"time grids differ by up to {dt:g} s")
    return {s: float(np.max(np.abs(a[s] - b[s]))) for s in signals}


def main(argv: list[str] | None = None) -> int:
    """``python -m master.interop.hosts TOOL SSP --out FILE.csv --signals ...`` (used by
    :func:`run_isolated`); also ``python -m master.interop.hosts host-env``."""
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["host-env"]:
        print(host_env_lines())
        return 0
    p = argparse.ArgumentParser(prog="python -m master.interop.hosts")
    p.add_argument("tool", choices=TOOLS)
    p.add_argument("ssp")
    p.add_argument("--out", required=True)
    p.add_argument("--signals", nargs="+", required=True)
    p.add_argument("--stop", type=float, default=None)
    p.add_argument("--step", type=float, default=None)
    args = p.parse_args(argv)
    try:
        res = run(args.tool, Path(args.ssp), args.signals, args.stop, args.step)
    except Exception as e:
        print(f"{args.tool}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    write(res, Path(args.out))
    print(json.dumps({"tool": args.tool, "wall_time": res.metadata.get("wall_time")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
