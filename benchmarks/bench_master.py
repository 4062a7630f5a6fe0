"""Benchmark of the co-simulation masters on the 6 s bump system (LPV-FTC, alpha = 0.5).

    .venv/bin/python benchmarks/bench_master.py [--reps 5] [--configs paper realistic]
        [--synthesis] [--sweep] [--sweep-before DIR] [--profile] [--out FILE.md]

Every measurement runs in its own fresh Python process, ``--reps`` times, interleaved
(kind after kind, configuration after configuration, then the next repetition); the table
gives the median and the minimum (ecospy is bimodal, see benchmarks/README.md). In-process
kinds (``--worker KIND``) take the wall time inside the worker around one whole run (load,
instantiate, initialize, step, record, free; interpreter start excluded):

* ``gs``, ``jacobi``: our fmpy master, ``master.engine.cosim.simulate`` at 1 ms;
  ``gs_plain``: the same with ``compile_steps=False`` (every step through the exchange);
* ``cores``: the FMU cores alone (``fmus.core``, the compiled kernels and their Python
  wrappers), in the one loop of ``synthesis.closed_loop.simulate`` (the monolithic
  reference the FMUs are tested bit-identical against): no FMI, no slave classes;
* ``floor``: the same pythonfmu slave classes (``fmus.slaves.*``) instantiated directly in
  the process and driven by the engine (Gauss-Seidel) with their own ``get_real`` /
  ``set_real`` / ``do_step`` as its per-step calls: the master without FMI (no ctypes, no
  C++ pythonfmu layer, no fmpy);
* ``libcosim``, ``ecospy``: the exported ``.ssp`` in libcosimpy and ecospy at 1 ms
  (``master.interop``), observing the same signals;
* ``adaptive``: ``master.engine.adaptive.simulate_adaptive``, with its macro-step count;
* ``calls``: the cost of one FMI call: ``fmi2GetReal`` of the plant's outputs through the
  master's own prototypes, less the same ``get_real`` called on the slave class directly
  (the crossing: ctypes and pythonfmu's C++ layer), for the model of where the time goes;
* ``fmu_time``: the time spent inside the slave classes' ``do_step`` / ``get_real`` /
  ``set_real`` during a floor run (timers around each call, their cost taken off): the
  FMUs' own Python per run;
* ``fmi_time``: our GS run with a timer around every FMI call (their cost taken off): the
  time inside the FMUs (crossing + their Python); the stepping time outside it is the
  master's own work;
* ``master``, ``master_plain``: the master's own work alone: a GS run whose per-step calls
  are no-ops (the same calls made; their own cost taken off), with the step program and
  without it: what the step program saves.

Whole processes, timed by this script around the child (interpreter start, imports,
writing the result CSV included): ``process``: ``semiactive-ftc simulate SYSTEM.ssp
--quiet``; ``ecospy_process``: benchmarks/ecospy_run.py (a plain ecospy script writing the
same signals with Ecos' CSV writer) on the same archive. Both with Python's bytecode cache
on (``PYTHONDONTWRITEBYTECODE`` removed, one warm-up each), as on a user's machine.

``--synthesis``: benchmarks/bench_synthesis.py once. ``--sweep``: ``semiactive-ftc sweep
sweeps/smoke.toml --workers 2`` as a whole process, runs per second (and with
``--sweep-before DIR`` the same from another checkout, e.g. ``git archive main``, alternated).

Accuracy of the paper configuration against the monolithic reference at 0.1 ms
(``master.app.convergence.reference``) is computed in the parent. Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

STOP, STEP, ALPHA = 6.0, 1e-3, 0.5
# Variable step: absolute tolerances per connected input, rtol negligible, h 1..16 ms.
# "adaptive": 40 um on positions, 0.4 mm/s on rates, 2 N on forces, 0.004 on alpha_hat,
# the estimator's inputs 4x tighter (its noise levels): alpha_hat follows the reference
# everywhere. "adaptive_max": the estimator's inputs as loose as the rest: the same max
# errors with fewer steps, but alpha_hat drifts in the tail (error at 6 s in the table).
_POS, _RATE, _FORCE = 4e-5, 4e-4, 2.0


def _adaptive(est: float) -> dict:
    return {"rtol": 1e-6, "h0": 1e-3, "h_min": 1e-3, "h_max": 1.6e-2, "atol": {
        "*": _POS, "plant.zr_dot": _RATE, "plant.F_req": _FORCE,
        "estimator.zdef": _POS * est, "estimator.zdef_dot": _RATE * est,
        "estimator.F_req": _FORCE * est, "controller.zs_dot": _RATE,
        "controller.zus_dot": _RATE,
        "controller.alpha_hat": 4e-3}}


ADAPTIVE = {"adaptive": _adaptive(0.25), "adaptive_max": _adaptive(1.0),
            "adaptive_default": {}}  # the last: simulate_adaptive's default tolerances
WINDOW = (1.0, 3.0)  # [s] alpha_hat is being identified: the estimator wants 1 kHz here
KINDS = ("cores", "floor", "gs", "gs_plain", "jacobi", "libcosim", "ecospy", "adaptive",
         "adaptive_max", "adaptive_default", "calls", "fmu_time", "fmi_time", "master",
         "master_plain", "process", "ecospy_process")
# the accuracy study: the paper system only
PAPER_ONLY = ("jacobi", "adaptive", "adaptive_max", "adaptive_default")
PROCESS = ("process", "ecospy_process")
CONFIGS = ("paper", "realistic")
EQUAL = 1.05  # "equal accuracy": max errors at most 5 % above the 1 ms fixed step's
ERR_KEYS = ("zs", "zdef", "alpha_hat")
ERR_SIGNALS = (("zs", "plant.zs"), ("zdef", "plant.zdef"), ("alpha_hat", "estimator.alpha_hat"))


def _system(config: str = "paper"):
    from fmus.build import DEFAULT_OUT, build_all
    from master.scenarios import bump_system

    build_all(DEFAULT_OUT)
    return bump_system(DEFAULT_OUT, ALPHA, True, "bench", config)


class _InProcess:
    """One slave class (``fmus.slaves.*``) instantiated in this process, as the engine's
    :class:`~master.engine.run.Run` sees an instance: its model description, variables,
    initialisation and start values, without FMI (no fmpy, ctypes or C++ pythonfmu)."""

    def __init__(self, name: str, fmu: Path):
        import importlib

        from fmpy import read_model_description

        from fmus.build import ARTIFACT, SPECS

        spec = next(s for s in SPECS if s.model == Path(fmu).stem)
        cls = getattr(importlib.import_module(f"fmus.slaves.{spec.module}"), spec.cls)
        self.obj = cls(instance_name=name, resources=str(ARTIFACT.parent))
        self.name, self.path, self.fmu = name, Path(fmu), self
        self.md = read_model_description(str(fmu))
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.initialized, self.valid_step = False, None

    def variable(self, name: str, causality: set[str] | None = None):
        from master.engine.slave import Slave

        return Slave.variable(self, name, causality)  # the same checks

    def setupExperiment(self, startTime: float, stopTime: float) -> None:  # noqa: N802, N803
        self.obj.setup_experiment(startTime, stopTime)

    def enterInitializationMode(self) -> None:  # noqa: N802
        self.obj.enter_initialization_mode()

    def exitInitializationMode(self) -> None:  # noqa: N802
        self.obj.exit_initialization_mode()

    def set_value(self, name: str, value) -> None:
        setattr(self.obj, name, value)

    def last_error(self) -> str:
        return ""


class _InProcessPool:
    """Instances for the engine's Run (the part of SlavePool it uses): in-process slave
    classes, terminated when the run gives them back."""

    def acquire(self, name: str, fmu: Path, sink) -> _InProcess:
        return _InProcess(name, fmu)

    def release(self, inst: _InProcess) -> None:
        inst.obj.terminate()


def _in_process_calls(inst: _InProcess):
    """The per-step calls of the engine as the slave class's own get_real / set_real /
    do_step (status fmi2Error for a failed step)."""
    from master.engine.fmi import Calls

    obj = inst.obj

    def get(c, vrs, n, values) -> int:
        values[:n] = obj.get_real(vrs[:n])
        return 0

    def set_(c, vrs, n, values) -> int:
        obj.set_real(vrs[:n], values[:n])
        return 0

    def step(c, t, h, no_set_prior) -> int:
        return 0 if obj.do_step(t, h) else 3

    return Calls(None, get, set_, step)


def floor_run(system):
    """The system's slave classes driven directly in Python by the engine (its Run,
    exchange and step program, Gauss-Seidel at 1 ms), their own get_real / set_real /
    do_step as the per-step calls: the master minus FMI (no fmpy, ctypes or C++ pythonfmu
    layer). Returns the result."""
    from master.engine.cosim import simulate

    return simulate(system, STOP, STEP, pool=_InProcessPool(), calls=_in_process_calls,
                    sink=lambda *a: None)


def _direct_get_cost(system, n: int = 20000) -> float:
    """Seconds per ``get_real`` of every plant output, called on the slave class (an
    initialised and stepped plant)."""
    plant = next(i for i in system.instances if i.name == "plant")
    slave = _InProcess(plant.name, plant.fmu).obj
    slave.setup_experiment(0.0, STOP)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    slave.do_step(0.0, STEP)
    vrs = [k for k, v in slave.vars.items() if v.causality.name == "output"]
    get = slave.get_real
    t0 = time.perf_counter()
    for _ in range(n):
        get(vrs)
    return (time.perf_counter() - t0) / n


def _timed(spent: list, f):
    clock = time.perf_counter

    def call(*a):
        t0 = clock()
        r = f(*a)
        spent[0] += clock() - t0
        spent[1] += 1
        return r
    return call


def _call_cost(f, n: int = 100000) -> float:
    """Seconds per call of ``f`` with four arguments."""
    t0 = time.perf_counter()
    for _ in range(n):
        f(1, 2, 3, 4)
    return (time.perf_counter() - t0) / n


def fmu_time(system) -> float:
    """Seconds spent inside the slave classes' do_step / get_real / set_real during a floor
    run (timers around every call, their own cost measured on a no-op and taken off)."""
    import importlib

    from fmus.build import SPECS

    spent = [0.0, 0]
    for spec in SPECS:
        cls = getattr(importlib.import_module(f"fmus.slaves.{spec.module}"), spec.cls)
        for name in ("do_step", "get_real", "set_real"):
            setattr(cls, name, _timed(spent, getattr(cls, name)))
    floor_run(system)
    total, calls = spent
    return total - calls * _call_cost(_timed([0.0, 0], lambda *a: None))


def fmi_time(system) -> dict:
    """Our master's GS run with a timer around every FMI call it makes (fmi2GetReal,
    fmi2SetReal, fmi2DoStep: the engine's ``calls``; the timers' own cost measured on a
    no-op call and taken off): the stepping time, and the part of it spent inside the
    FMUs (crossing + their Python); the rest is the master's own work."""
    from master.engine.cosim import simulate
    from master.engine.fmi import Calls

    spent = [0.0, 0]

    def timed_calls(slave) -> Calls:
        c = Calls.of(slave)
        return Calls(c.component, _timed(spent, c.get), _timed(spent, c.set),
                     _timed(spent, c.step))

    res = simulate(system, STOP, STEP, sink=lambda *a: None, calls=timed_calls)
    total, calls = spent
    probe = [0.0, 0]
    timer_cost = calls * _call_cost(_timed(probe, lambda *a: 0))
    return {"stepping": res.metadata["stepping_time"], "inside": total - timer_cost,
            "timer_cost": timer_cost}


def master_time(system, compiled: bool) -> dict:
    """The engine's own work in a GS run at 1 ms: every per-step call a no-op (the FMUs
    initialised but never stepped, read or set; the same calls are made), the stepping
    time less the no-op calls' own cost (measured on the same no-op). ``compiled``: with
    the step program, else every step through the exchange."""
    from master.engine.cosim import simulate
    from master.engine.fmi import Calls

    count = [0]

    def noop(*a) -> int:
        count[0] += 1
        return 0

    res = simulate(system, STOP, STEP, sink=lambda *a: None, compile_steps=compiled,
                   calls=lambda slave: Calls(None, noop, noop, noop))
    calls = count[0]
    cost = calls * _call_cost(noop)
    return {"stepping": res.metadata["stepping_time"], "calls": calls, "call_cost": cost,
            "own": res.metadata["stepping_time"] - cost}


def _fmi_get_cost(system, n: int = 20000) -> float:
    """Seconds per ``fmi2GetReal`` of every plant output through the master's prototypes
    (master.engine.fmi.Calls), on an initialised and stepped plant."""
    import ctypes

    from master.engine.fmi import Calls
    from master.engine.slave import Slave

    inst = next(i for i in system.instances if i.name == "plant")
    s = Slave(inst.name, inst.fmu, lambda *a: None)
    try:
        s.fmu.setupExperiment(startTime=0.0, stopTime=STOP)
        s.fmu.enterInitializationMode()
        s.initialized = True
        s.fmu.exitInitializationMode()
        s.fmu.doStep(0.0, STEP)
        f = Calls.of(s)
        vrs = [v.variable.valueReference for v in s.md.outputs]
        vr = (ctypes.c_uint * len(vrs))(*vrs)
        buf = (ctypes.c_double * len(vrs))()
        get, c, k = f.get, f.component, len(vrs)
        t0 = time.perf_counter()
        for _ in range(n):
            get(c, vr, k, buf)
        return (time.perf_counter() - t0) / n
    finally:
        s.free()


# kinds that measure without a result to compare: {kind: f(system) -> {"wall": s, ...}}
MEASURES = {
    "calls": lambda system: {"wall": _fmi_get_cost(system)},
    "fmi_time": lambda system: (lambda r: {"wall": r["inside"], **r})(fmi_time(system)),
    "fmu_time": lambda system: {"wall": fmu_time(system)},
    "master": lambda system: (lambda r: {"wall": r["own"], **r})(master_time(system, True)),
    "master_plain": lambda system: (lambda r: {"wall": r["own"], **r})(
        master_time(system, False)),
}


def worker(kind: str, config: str, out: Path) -> None:
    """One measurement in this process; writes wall time (and signals) as JSON + npz."""
    system = _system(config)
    signals = [ref for _, ref in ERR_SIGNALS]
    extra: dict = {}
    if kind in MEASURES:
        out.write_text(json.dumps({"kind": kind, **MEASURES[kind](system)}))
        return
    if kind in ("gs", "jacobi", "gs_plain"):
        from master.engine.cosim import simulate

        res = simulate(system, STOP, STEP, algorithm="jacobi" if kind == "jacobi"
                       else "gauss-seidel", sink=lambda *a: None,
                       compile_steps=kind != "gs_plain")
        wall, data = res.metadata["wall_time"], res
        extra = {k: res.metadata[k] for k in ("stepping_time", "fmi_calls_per_step")
                 if k in res.metadata}
    elif kind in ADAPTIVE:
        from master.engine.adaptive import simulate_adaptive

        res = simulate_adaptive(system, STOP, sink=lambda *a: None, **ADAPTIVE[kind])
        wall, data = res.metadata["wall_time"], res
        extra = {k: res.metadata[k] for k in ("steps_accepted", "steps_rejected",
                                               "steps_forced", "step_min", "step_max",
                                               "macro_steps")}
        t = np.asarray(res["time"])
        extra["window_steps"] = int(np.count_nonzero((t > WINDOW[0]) & (t <= WINDOW[1])))
    elif kind == "cores":
        from synthesis.artifact import load
        from synthesis.closed_loop import simulate as loop

        art = load()
        t0 = time.perf_counter()
        r = loop(art, alpha=ALPHA, mode="ftc", config=config)
        wall = time.perf_counter() - t0
        data = {"time": r["t"], "plant.zs": r["zs"], "plant.zdef": r["zdef"],
                "estimator.alpha_hat": r["alpha_hat"]}
    elif kind == "floor":
        data = floor_run(system)
        wall = data.metadata["wall_time"]
        extra = {"stepping_time": data.metadata["stepping_time"],
                 "direct_get": _direct_get_cost(system)}
    else:
        from master.interop import hosts as interop
        from master.interop import ssp

        path = Path(tempfile.mkdtemp(prefix="bench_ssp_")) / "bump_ftc.ssp"
        ssp.write(system, path, STEP, STOP)
        run = interop.run_libcosim if kind == "libcosim" else interop.run_ecospy
        res = run(path, system.recorded(), STOP, STEP)
        wall, data = res.metadata["wall_time"], res
    np.savez(out.with_suffix(".npz"), time=np.asarray(data["time"]),
             **{r: np.asarray(data[r]) for r in signals})
    out.write_text(json.dumps({"kind": kind, "wall": wall, **extra}))


def _env(cache: bool = False, root: Path = ROOT) -> dict[str, str]:
    """The environment of a worker; another checkout (``--before``) goes on its path, this
    one is the installed package."""
    env = dict(os.environ)
    if root != ROOT:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(root), env.get("PYTHONPATH")]))
    if cache:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _python(root: Path) -> str:
    """The interpreter of the checkout ``root``: its own .venv if it has one."""
    own = root / ".venv" / "bin" / "python"
    return str(own) if root != ROOT and own.is_file() else sys.executable


def _spawn(kind: str, config: str, tmp: Path, rep: int, ssp: dict[str, Path],
           root: Path = ROOT) -> dict:
    """One measurement in a fresh process, by the checkout ``root``'s own benchmark."""
    tag = "" if root == ROOT else "_before"
    out = tmp / f"{kind}_{config}_{rep}{tag}.json"
    if kind in PROCESS:
        return _process(kind, ssp[config], tmp / f"{kind}_{config}_{rep}{tag}.csv", root)
    proc = subprocess.run([_python(root), str(root / "benchmarks" / "bench_master.py"),
                           "--worker", kind, "--config", config, "--out", str(out)],
                          capture_output=True, text=True, env=_env(root=root), cwd=root,
                          stdin=subprocess.DEVNULL)
    if proc.returncode != 0 or not out.is_file():
        return {"kind": kind, "error": (proc.stderr or proc.stdout).strip()[-300:]}
    r = json.loads(out.read_text())
    npz = out.with_suffix(".npz")
    return r | ({"npz": str(npz)} if npz.is_file() else {})


def _process_command(kind: str, ssp: Path, csv: Path, root: Path = ROOT) -> list[str]:
    if kind == "process":
        return [_python(root), "-m", "master.app.cli", "simulate", str(ssp), "--quiet",
                "--out", str(csv)]
    from master.interop import ssp as ssp_io

    system, _ = ssp_io.read(ssp, Path(tempfile.mkdtemp(prefix="bench_sig_")))
    return [sys.executable, str(ROOT / "benchmarks" / "ecospy_run.py"), str(ssp), str(csv),
            "--stop", repr(STOP), "--step", repr(STEP), *system.recorded()]


_COMMANDS: dict[tuple[str, Path, Path], list[str]] = {}


def _process(kind: str, ssp: Path, csv: Path, root: Path = ROOT) -> dict:
    """One whole process, timed around the child."""
    cmd = _COMMANDS.get((kind, ssp, root))
    if cmd is None:
        cmd = _COMMANDS[(kind, ssp, root)] = _process_command(kind, ssp,
                                                              csv.with_name("x.csv"), root)
    cmd = [str(csv) if c.endswith("x.csv") else c for c in cmd]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(True, root), cwd=root,
                          stdin=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    if proc.returncode != 0 or not csv.is_file():
        return {"kind": kind, "error": (proc.stderr or proc.stdout).strip()[-300:]}
    rows = sum(1 for _ in csv.open()) - 1
    csv.unlink()
    return {"kind": kind, "wall": wall, "rows": rows}


def _errors(npz: str, ref: dict) -> dict[str, float]:
    d = np.load(npz)
    t = d["time"]
    out = {k: float(np.max(np.abs(d[c] - np.interp(t, ref["t"], ref[k]))))
           for k, c in ERR_SIGNALS}
    out["alpha_hat_end"] = float(abs(d["estimator.alpha_hat"][-1] - ref["alpha_hat"][-1]))
    return out


def machine() -> str:
    cpu = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{os.cpu_count()} CPUs (nproc {len(os.sched_getaffinity(0))}), {cpu}, "
            f"Python {platform.python_version()}, {platform.system()} {platform.release()}")


def profile(config: str = "paper", top: int = 15) -> str:
    """cProfile of one Gauss-Seidel run at 1 ms: top functions by tottime and cumtime."""
    import cProfile
    import io
    import pstats

    from master.engine.cosim import simulate

    system = _system(config)
    pr = cProfile.Profile()
    pr.enable()
    simulate(system, STOP, STEP, sink=lambda *a: None)
    pr.disable()
    buf = io.StringIO()
    for key in ("tottime", "cumulative"):
        pstats.Stats(pr, stream=buf).sort_stats(key).print_stats(top)
    return buf.getvalue()


def _stat(runs: list[dict], key: str = "wall") -> tuple[float, float] | None:
    v = [r[key] for r in runs if key in r]
    return (statistics.median(v), min(v)) if v else None


def _targets(med: dict, runs: dict, configs: list[str]) -> list[str]:
    """The speed targets (benchmarks/README.md), from the medians of this run."""
    out = []

    def line(text: str, value: float, goal: str, ok: bool) -> None:
        out.append(f"- {text} = {value:.3g} (target {goal}: {'met' if ok else 'NOT met'})")

    for c in configs:
        m = {k: v[0] for (k, cc), v in med.items() if cc == c}
        mins = {k: v[1] for (k, cc), v in med.items() if cc == c}
        if "cores" in m:
            line(f"{c}: in-process floor (FMU cores, no FMI), s per 6 s run", m["cores"],
                 "<= 0.10", m["cores"] <= 0.10)
        if "floor" in m:
            out.append(f"- {c}: the slave classes in-process (their Python get_real / "
                       f"set_real / do_step, which the loader's fast path bypasses), s per "
                       f"6 s run = {m['floor']:.3g}")
        if "gs" in m:
            goal = 0.40 if c == "paper" else 0.50
            line(f"{c}: ours GS, s per 6 s run", m["gs"], f"<= {goal:.2f}", m["gs"] <= goal)
            for k, name, factor in (("ecospy", "ecospy", 1.0), ("libcosim", "libcosimpy", 0.5)):
                if k in m:
                    r = m["gs"] / m[k]
                    out.append(f"- {c}: ours GS / {name} = {r:.2f} median, "
                               f"{mins['gs'] / mins[k]:.2f} min (target <= {factor:g}: "
                               f"{'met' if r <= factor else 'NOT met'})")
        if "process" in m and "ecospy_process" in m:
            r = m["process"] / m["ecospy_process"]
            out.append(f"- {c}: whole process, simulate / ecospy script = {r:.2f} median "
                       f"(target <= 1: {'met' if r <= 1 else 'NOT met'})")
        out += [line for line in (_model(c, runs), _program(c, runs)) if line]
    if "paper" in configs:
        for kind in ADAPTIVE:
            good = [r for r in runs.get((kind, "paper"), []) if "macro_steps" in r]
            fixed = [r for r in runs.get(("gs", "paper"), []) if "errors" in r]
            if not (good and fixed):
                continue
            a, f = good[0], fixed[0]
            equal = all(a["errors"][k] <= EQUAL * f["errors"][k] for k in ERR_KEYS)
            r = round(STOP / STEP) / a["macro_steps"]
            out.append(f"- paper: macro steps, 1 ms fixed / {kind} = {round(STOP / STEP)} / "
                       f"{a['macro_steps']} = {r:.2f} at "
                       f"{'equal' if equal else 'WORSE'} accuracy (every max error within "
                       f"{100 * (EQUAL - 1):.0f} % of the fixed step's; target >= 3: "
                       f"{'met' if r >= 3 and equal else 'NOT met'}; "
                       f"{a['window_steps']} of them in {WINDOW[0]:g}..{WINDOW[1]:g} s)")
    return out


def _program(config: str, runs: dict) -> str:
    """What the step program saves: the master's own work (``master``, ``master_plain``)
    and the GS stepping time (``gs``, ``gs_plain``), medians (minimums)."""
    own, plain = (_stat(runs.get((k, config), [])) for k in ("master", "master_plain"))
    if not (own and plain):
        return ""
    saved = 1.0 - own[0] / plain[0]
    text = (f"- {config}: step program: the master's own work per 6 s run "
            f"{plain[0]:.4f} s ({plain[1]:.4f}) every step through the exchange, "
            f"{own[0]:.4f} s ({own[1]:.4f}) replayed: {100 * saved:.0f} % saved (minimums "
            f"{100 * (1.0 - own[1] / plain[1]):.0f} %; kept if >= 20 %)")
    gs, gs_plain = (_stat(runs.get((k, config), []), "stepping_time")
                    for k in ("gs", "gs_plain"))
    if gs and gs_plain:
        text += (f"; GS stepping {gs_plain[0]:.3f} s ({gs_plain[1]:.3f}) -> {gs[0]:.3f} s "
                 f"({gs[1]:.3f})")
    return text


def _model(config: str, runs: dict) -> str:
    """Where our master's stepping time goes (medians): inside the FMI calls (timed around
    each call in a separate run: ``fmi_time``), of that the FMUs' own Python (``fmu_time``)
    and the crossing (the rest; cross-checked with calls/step x the measured cost of one
    call), and the master's own work (the stepping time outside the calls)."""
    gs, calls, ft, fi = (runs.get((k, config), []) for k in ("gs", "calls", "fmu_time",
                                                                 "fmi_time"))
    loop, inside, stepping = _stat(gs, "stepping_time"), _stat(fi, "inside"), _stat(fi,
                                                                                  "stepping")
    fmu, fmi = _stat(ft), _stat(calls)
    direct = _stat(runs.get(("floor", config), []), "direct_get")
    n = next((r["fmi_calls_per_step"] for r in gs if "fmi_calls_per_step" in r), None)
    if not (loop and inside and stepping and fmu and fmi and direct and n):
        return ""
    steps = round(STOP / STEP)
    master = loop[0] - inside[0]
    per_call = max(fmi[0] - direct[0], 0.0)
    return (f"- {config}: ours GS stepping {loop[0]:.3f} s = inside the FMI calls "
            f"{inside[0]:.3f} s (FMU Python {fmu[0]:.3f} s, crossing {inside[0] - fmu[0]:.3f}"
            f" s; {n} calls/step x {steps} x {per_call * 1e6:.2f} us per call measured = "
            f"{n * steps * per_call:.3f} s) + master {master:.3f} s "
            f"({100 * master / loop[0]:.0f} %, target <= 20 %: "
            f"{'met' if master <= 0.2 * loop[0] else 'NOT met'})")


LABEL = {"gs": "ours, Gauss-Seidel, 1 ms", "jacobi": "ours, Jacobi, 1 ms",
         "gs_plain": "ours, Gauss-Seidel, 1 ms, every step through the exchange",
         "cores": "floor: the FMU cores in one loop, no FMI, no slave classes",
         "floor": "the slave classes in-process, no FMI (GS, 1 ms)",
         "libcosim": "libcosimpy, .ssp, 1 ms (Jacobi)",
         "ecospy": "ecospy, .ssp, 1 ms (Jacobi)",
         "adaptive": "ours, adaptive (GS, atol per input, h 1..16 ms)",
         "adaptive_max": "ours, adaptive, estimator inputs 4x looser (h 1..16 ms)",
         "adaptive_default": "ours, adaptive, default tolerances (rtol 1e-3, h 0.125..64 ms)",
         "process": "whole process: semiactive-ftc simulate X.ssp --quiet",
         "ecospy_process": "whole process: ecospy script on X.ssp (CSV writer)"}


def _synthesis() -> str:
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_synthesis.py"),
                           "--repeat", "3"], capture_output=True, text=True, env=_env(),
                          cwd=ROOT, stdin=subprocess.DEVNULL)
    return proc.stdout.strip() or f"synthesis benchmark failed: {proc.stderr[-300:]}"


def _sweep(root: Path, tmp: Path, tag: str) -> float | None:
    """Runs per second of ``sweep sweeps/smoke.toml --workers 2`` (whole process) run from
    the checkout ``root``."""
    import tomllib

    spec = tomllib.loads((ROOT / "sweeps" / "smoke.toml").read_text())
    runs = len(spec["sweep"]["modes"])
    for ax in spec.get("axes", {}).values():
        runs *= len(ax.get("values", ax.get("levels", [])))
    out = tmp / f"sweep_{tag}"
    shutil.rmtree(out, ignore_errors=True)
    env = _env(cache=True)
    env["PYTHONPATH"] = str(root)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "master.app.cli", "sweep",
                           str(root / "sweeps" / "smoke.toml"), "--workers", "2", "--quiet",
                           "--out", str(out)], capture_output=True, text=True, env=env,
                          cwd=root, stdin=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        print(f"sweep ({tag}) failed: {proc.stderr[-300:]}", file=sys.stderr)
        return None
    return runs / wall


def passive_study() -> list[str]:
    """The adaptive master where no sampled estimator sets the rate: the passive system
    (plant, road, fault; c_min), max error of zs and zdef against 0.1 ms, macro steps."""
    from fmus.build import DEFAULT_OUT, build_all
    from master.engine.adaptive import simulate_adaptive
    from master.engine.cosim import simulate
    from master.scenarios import passive_system

    build_all(DEFAULT_OUT)
    system = passive_system(DEFAULT_OUT, ALPHA)
    quiet = {"sink": lambda *a: None}
    fine = simulate(system, STOP, 1e-4, **quiet)

    def err(r) -> float:
        return max(float(np.max(np.abs(r[c] - np.interp(r["time"], fine["time"], fine[c]))))
                   for c in ("plant.zs", "plant.zdef"))

    fixed = err(simulate(system, STOP, STEP, **quiet))
    out = [f"- passive system, 1 ms fixed: 6000 steps, max err {fixed:.2g} m"]
    for rtol in (1e-3, 1e-2):
        r = simulate_adaptive(system, STOP, rtol=rtol, **quiet)
        n = r.metadata["steps_accepted"] + r.metadata["steps_rejected"]
        out.append(f"- passive system, adaptive rtol {rtol:g} (other settings default): {n} "
                   f"macro steps ({round(STOP / STEP) / n:.2f}x fewer), max err "
                   f"{err(r):.2g} m")
    return out


def _table(plan: list[tuple[str, str]], runs: dict, med: dict) -> list[str]:
    """The table of the masters: medians, minimums, ratio to ours GS, steps, errors."""
    lines = ["| master | config | median (s) | min (s) | / ours GS | macro steps | "
             "max err zs (m) | max err zdef (m) | max err alpha_hat | err alpha_hat at 6 s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for kind, c in plan:
        if kind in MEASURES:
            continue
        if (kind, c) not in med:
            lines.append(f"| {LABEL[kind]} | {c} | failed | | | | | | | |")
            continue
        ok = [r for r in runs[(kind, c)] if "wall" in r]
        base = med.get(("gs", c))
        ratio = f"{med[(kind, c)][0] / base[0]:.2f}" if base else "-"
        steps = ok[0].get("macro_steps", round(STOP / STEP))
        if kind in ADAPTIVE:
            steps = (f"{ok[0]['steps_accepted']} + {ok[0]['steps_rejected']} rejected "
                     f"(h {ok[0]['step_min'] * 1e3:.3g}..{ok[0]['step_max'] * 1e3:.3g} ms)")
        e = ok[0].get("errors")
        err = (f"{e['zs']:.2e} | {e['zdef']:.2e} | {e['alpha_hat']:.3g} | "
               f"{e['alpha_hat_end']:.2g}" if e else "- | - | - | -")
        lines.append(f"| {LABEL[kind]} | {c} | {med[(kind, c)][0]:.3f} | "
                     f"{med[(kind, c)][1]:.3f} | {ratio} | {steps} | {err} |")
    return lines


def _against(runs: dict, before: dict) -> list[str]:
    """This checkout against the other, kind by kind (and the stepping time where there
    is one): medians (minimums) and the ratios of both."""
    lines = ["| kind | config | before: median (min), s | after: median (min), s | "
             "after / before: median (min) |", "|---|---|---|---|---|"]
    for (kind, c), rs in before.items():
        for key, what in (("wall", ""), ("stepping_time", ", stepping")):
            b, a = _stat(rs, key), _stat(runs.get((kind, c), []), key)
            if a and b:
                lines.append(f"| {kind}{what} | {c} | {b[0]:.4f} ({b[1]:.4f}) | "
                             f"{a[0]:.4f} ({a[1]:.4f}) | {a[0] / b[0]:.3f} "
                             f"({a[1] / b[1]:.3f}) |")
    return lines


def _measure(kind: str, config: str, tmp: Path, rep: int, ssp: dict[str, Path], root: Path,
             ref: dict) -> dict | None:
    """One measurement with its errors against the reference (paper configuration); None
    if the checkout ``root`` does not know ``kind``."""
    r = _spawn(kind, config, tmp, rep, ssp, root)
    if "error" in r:
        if "invalid choice" in r["error"]:
            return None
        print(f"{kind} ({config}): failed: {r['error']}", file=sys.stderr)
    elif "npz" in r:
        e = _errors(r.pop("npz"), ref)
        if config == "paper":
            r["errors"] = e
    return r


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=CONFIGS)
    p.add_argument("--config", choices=CONFIGS, default="paper", help=argparse.SUPPRESS)
    p.add_argument("--synthesis", action="store_true", help="also time the synthesis")
    p.add_argument("--sweep", action="store_true",
                   help="also the smoke sweep on 2 workers, runs per second (2 runs)")
    p.add_argument("--sweep-before", type=Path, default=None,
                   help="another checkout (e.g. of main) to run the smoke sweep from too")
    p.add_argument("--before", type=Path, default=None,
                   help="another checkout (e.g. of main at the base of a change): its own "
                        "benchmark's workers run alternated with these, for the kinds it "
                        "knows; the table gets its medians and the ratios")
    p.add_argument("--passive", action="store_true",
                   help="also the adaptive master on the passive system (no estimator)")
    p.add_argument("--profile", action="store_true", help="also cProfile one GS run")
    p.add_argument("--out", type=Path, default=None, help="also write the table here")
    p.add_argument("--worker", choices=KINDS, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        worker(args.worker, args.config, args.out)
        return 0
    from master.app.convergence import reference
    from master.interop import ssp as ssp_io

    ref = reference(ALPHA, "ftc")
    plan = [(k, c) for c in args.configs for k in args.kinds
            if not (c != "paper" and k in PAPER_ONLY)]
    runs: dict[tuple[str, str], list[dict]] = {kc: [] for kc in plan}
    before: dict[tuple[str, str], list[dict]] = {kc: [] for kc in plan} if args.before else {}
    extra_lines = []
    with tempfile.TemporaryDirectory(prefix="bench_master_") as tmp:
        tmp = Path(tmp)
        ssp = {}
        for c in args.configs:
            ssp[c] = tmp / f"bump_ftc_{c}.ssp"
            ssp_io.write(_system(c), ssp[c], STEP, STOP)
        roots = [ROOT] + ([args.before.resolve()] if args.before else [])
        for root in roots:  # warm-up: FMUs built, bytecode and page caches
            for kind, c in plan:
                if kind in PROCESS:
                    _process(kind, ssp[c], tmp / "warm.csv", root)
            if root != ROOT:
                _spawn("gs", args.configs[0], tmp, -1, ssp, root)
        for rep in range(args.reps):
            for kind, c in plan:
                # after and before alternated, the order swapped every repetition
                for root in roots[::-1] if rep % 2 else roots:
                    side = runs if root == ROOT else before
                    if (kind, c) not in side:
                        continue
                    r = _measure(kind, c, tmp, rep, ssp, root, ref)
                    if r is None:  # a kind the other checkout does not know
                        del side[(kind, c)]
                        continue
                    side[(kind, c)].append(r)
                    which = "" if root == ROOT else " before"
                    print(f"  rep {rep + 1}/{args.reps} {kind} ({c}){which}: "
                          f"{r.get('wall', float('nan')):.4g} s", file=sys.stderr)
        if args.sweep:
            rates: dict[str, list[float]] = {"after": [], "before": []}
            for _ in range(2):
                for tag, root in (("after", ROOT), ("before", args.sweep_before)):
                    if root is not None:
                        r = _sweep(Path(root), tmp, tag)
                        if r is not None:
                            rates[tag].append(r)
            for tag, v in rates.items():
                if v:
                    extra_lines.append(f"- smoke sweep (40 runs of 2 s, 2 workers, whole "
                                       f"process incl. cluster start), {tag}: "
                                       f"{statistics.median(v):.2f} runs/s (median of "
                                       f"{len(v)}; max {max(v):.2f})")
    if args.passive:
        extra_lines += passive_study()
    if args.synthesis:
        extra_lines.append(f"- {_synthesis()} (target < 5 s)")
    med = {kc: _stat(rs) for kc, rs in runs.items() if _stat(rs)}
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    lines = [f"Bump 6 s, LPV-FTC, alpha = {ALPHA:g}; {args.reps} runs of each, each in its "
             f"own process, alternated; {machine()}; load average at the end {load}", "",
             *_table(plan, runs, med), "", *_targets(med, runs, args.configs), *extra_lines]
    if before:
        lines += ["", f"Against {args.before} (alternated with the runs above):", "",
                  *_against(runs, before)]
        lines += [f"- before: {m[2:]}" for m in (_model(c, before) for c in args.configs) if m]
    table = "\n".join(lines)
    print(table)
    if args.out:
        args.out.write_text(table + "\n")
    if args.profile:
        for c in args.configs:
            print(f"## profile, {c}\n" + profile(c))
    return 0


if __name__ == "__main__":
    sys.exit(main())
