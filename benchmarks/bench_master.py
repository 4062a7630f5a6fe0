"""Benchmark of the co-simulation masters on the 6 s bump system (LPV-FTC, alpha = 0.5).

    .venv/bin/python benchmarks/bench_master.py [--reps 3] [--profile] [--out FILE.md]

Every measurement runs in its own fresh Python process (``--worker KIND``), ``--reps``
times, interleaved, and the wall time is taken inside the worker around one whole run
(load, instantiate, initialize, step, record, free; interpreter start excluded):

* ``gs``, ``jacobi``: our fmpy master, ``master.cosim.simulate`` at 1 ms;
* ``floor``: the same pythonfmu slave classes (``fmus.slaves.*``) instantiated directly in
  the process and driven in the Gauss-Seidel order with their own ``get_real`` /
  ``set_real`` / ``do_step``, with the same links and recording: the master without FMI
  (no ctypes, no C++ pythonfmu layer, no fmpy);
* ``libcosim``, ``ecospy``: the exported ``.ssp`` in libcosimpy and ecospy at 1 ms
  (``master.interop``), observing the same signals;
* ``adaptive``: ``master.adaptive.simulate_adaptive``, with its macro-step count.

Accuracy of ``gs`` and ``adaptive`` against the monolithic reference at 0.1 ms
(``master.convergence.reference``) is computed in the parent. Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

STOP, STEP, ALPHA = 6.0, 1e-3, 0.5
ADAPTIVE = {"rtol": 1e-2, "atol": 1e-9, "h0": 1e-3, "h_min": 5e-4, "h_max": 1e-3}
KINDS = ("gs", "jacobi", "floor", "libcosim", "ecospy", "adaptive")
ERR_SIGNALS = (("zs", "plant.zs"), ("zdef", "plant.zdef"), ("alpha_hat", "estimator.alpha_hat"))


def _system():
    from fmus.build import DEFAULT_OUT, build_all
    from master.scenarios import bump_system

    build_all(DEFAULT_OUT)
    return bump_system(DEFAULT_OUT, ALPHA, True, "bench")


def floor_run(system) -> tuple[float, np.ndarray]:
    """The system's slave classes driven directly in Python, Gauss-Seidel at 1 ms."""
    import importlib

    from fmus.build import ARTIFACT, SPECS
    from master.system import Connection

    wall0 = time.perf_counter()
    by_model = {s.model: s for s in SPECS}
    objs = {}
    for inst in system.instances:
        spec = by_model[Path(inst.fmu).stem]
        cls = getattr(importlib.import_module(f"fmus.slaves.{spec.module}"), spec.cls)
        objs[inst.name] = cls(instance_name=inst.name, resources=str(ARTIFACT.parent))
    vr = {n: {v.name: k for k, v in o.vars.items()} for n, o in objs.items()}
    for inst in system.instances:
        o = objs[inst.name]
        o.setup_experiment(0.0, STOP)
        o.enter_initialization_mode()
        for k, v in inst.start_values.items():
            setattr(o, k, v)
        o.exit_initialization_mode()
    grouped: dict[str, dict[str, list[tuple[str, str]]]] = {}
    for c in system.connections:
        (s, sv), (d, dv) = Connection.split(c.src), Connection.split(c.dst)
        grouped.setdefault(d, {}).setdefault(s, []).append((sv, dv))
    plan = [(objs[i.name], [(objs[s], [vr[s][a] for a, _ in p], objs[i.name],
                             [vr[i.name][b] for _, b in p])
                            for s, p in grouped.get(i.name, {}).items()])
            for i in system.instances]
    refs = system.recorded()
    groups: dict[str, tuple[list[int], list[int]]] = {}
    for col, ref in enumerate(refs):
        i, v = Connection.split(ref)
        g = groups.setdefault(i, ([], []))
        g[0].append(vr[i][v])
        g[1].append(col + 1)
    rec = [(objs[i], vrs, cols) for i, (vrs, cols) in groups.items()]
    n = round(STOP / STEP)
    table = np.full((n + 1, len(refs) + 1), np.nan)

    def propagate():
        for _, ls in plan:
            for src, svr, dst, dvr in ls:
                dst.set_real(dvr, src.get_real(svr))

    def record(k, t):
        row = table[k]
        row[0] = t
        for o, vrs, cols in rec:
            row[cols] = o.get_real(vrs)

    t = 0.0
    propagate()
    record(0, t)
    for k in range(n):
        for o, ls in plan:
            for src, svr, dst, dvr in ls:
                dst.set_real(dvr, src.get_real(svr))
            if not o.do_step(t, STEP):
                raise RuntimeError(f"{o.instance_name}: do_step failed at t = {t}")
        t = (k + 1) * STEP
        propagate()
        record(k + 1, t)
    for o in objs.values():
        o.terminate()
    return time.perf_counter() - wall0, table


def worker(kind: str, out: Path) -> None:
    """One measurement in this process; writes wall time (and signals) as JSON + npz."""
    system = _system()
    signals = [ref for _, ref in ERR_SIGNALS]
    extra: dict = {}
    if kind in ("gs", "jacobi"):
        from master.cosim import simulate

        res = simulate(system, STOP, STEP, algorithm="gauss-seidel" if kind == "gs"
                       else "jacobi", sink=lambda *a: None)
        wall, data = res.metadata["wall_time"], res
    elif kind == "adaptive":
        from master.adaptive import simulate_adaptive

        res = simulate_adaptive(system, STOP, sink=lambda *a: None, **ADAPTIVE)
        wall, data = res.metadata["wall_time"], res
        extra = {k: res.metadata[k] for k in ("steps_accepted", "steps_rejected",
                                               "steps_forced", "step_min", "step_max",
                                               "macro_steps")}
    elif kind == "floor":
        wall, table = floor_run(system)
        refs = system.recorded()
        data = {"time": table[:, 0], **{r: table[:, refs.index(r) + 1] for r in signals}}
    else:
        from master import interop, ssp

        path = Path(tempfile.mkdtemp(prefix="bench_ssp_")) / "bump_ftc.ssp"
        ssp.write(system, path, STEP, STOP)
        run = interop.run_libcosim if kind == "libcosim" else interop.run_ecospy
        res = run(path, system.recorded(), STOP, STEP)
        wall, data = res.metadata["wall_time"], res
    np.savez(out.with_suffix(".npz"), time=np.asarray(data["time"]),
             **{r: np.asarray(data[r]) for r in signals})
    out.write_text(json.dumps({"kind": kind, "wall": wall, **extra}))


def _spawn(kind: str, tmp: Path, rep: int) -> dict:
    out = tmp / f"{kind}_{rep}.json"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT),
                                                                    os.environ.get("PYTHONPATH")])))
    proc = subprocess.run([sys.executable, __file__, "--worker", kind, "--out", str(out)],
                          capture_output=True, text=True, env=env, stdin=subprocess.DEVNULL)
    if proc.returncode != 0 or not out.is_file():
        return {"kind": kind, "error": (proc.stderr or proc.stdout).strip()[-300:]}
    return json.loads(out.read_text()) | {"npz": str(out.with_suffix(".npz"))}


def _errors(npz: str, ref: dict) -> dict[str, float]:
    d = np.load(npz)
    t = d["time"]
    return {k: float(np.max(np.abs(d[c] - np.interp(t, ref["t"], ref[k]))))
            for k, c in ERR_SIGNALS}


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


def profile(top: int = 15) -> str:
    """cProfile of one Gauss-Seidel run at 1 ms: top functions by tottime and cumtime."""
    import cProfile
    import io
    import pstats

    from master.cosim import simulate

    system = _system()
    pr = cProfile.Profile()
    pr.enable()
    simulate(system, STOP, STEP, sink=lambda *a: None)
    pr.disable()
    buf = io.StringIO()
    for key in ("tottime", "cumulative"):
        pstats.Stats(pr, stream=buf).sort_stats(key).print_stats(top)
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    p.add_argument("--profile", action="store_true", help="also cProfile one GS run")
    p.add_argument("--out", type=Path, default=None, help="also write the table here")
    p.add_argument("--worker", choices=KINDS, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        worker(args.worker, args.out)
        return 0
    from master.convergence import reference

    ref = reference(ALPHA, "ftc")
    runs: dict[str, list[dict]] = {k: [] for k in args.kinds}
    with tempfile.TemporaryDirectory(prefix="bench_master_") as tmp:
        for rep in range(args.reps):
            for kind in args.kinds:
                r = _spawn(kind, Path(tmp), rep)
                if "error" in r:
                    print(f"{kind}: failed: {r['error']}", file=sys.stderr)
                else:
                    r["errors"] = _errors(r.pop("npz"), ref)
                runs[kind].append(r)
                print(f"  rep {rep + 1}/{args.reps} {kind}: {r.get('wall', float('nan')):.3f} s",
                      file=sys.stderr)
    med = {k: statistics.median(r["wall"] for r in rs if "wall" in r)
           for k, rs in runs.items() if any("wall" in r for r in rs)}
    label = {"gs": "ours, Gauss-Seidel, 1 ms", "jacobi": "ours, Jacobi, 1 ms",
             "floor": "floor: slave classes in-process, no FMI (GS, 1 ms)",
             "libcosim": "libcosimpy, .ssp, 1 ms (Jacobi)",
             "ecospy": "ecospy, .ssp, 1 ms (Jacobi)",
             "adaptive": "ours, adaptive (GS, rtol {rtol:g}, h {h_min:g}..{h_max:g} s)"
             .format(**ADAPTIVE)}
    base = med.get("gs")
    lines = [f"Bump 6 s, LPV-FTC, alpha = {ALPHA:g}; median of {args.reps} runs, each in its "
             f"own process; {machine()}", "",
             "| master | wall (s) | / ours GS | macro steps | max err zs (m) | "
             "max err zdef (m) | max err alpha_hat |", "|---|---|---|---|---|---|---|"]
    for k in args.kinds:
        if k not in med:
            lines.append(f"| {label[k]} | failed | | | | | |")
            continue
        ok = [r for r in runs[k] if "wall" in r]
        e = ok[0]["errors"]
        steps = ok[0].get("macro_steps", round(STOP / STEP))
        if k == "adaptive":
            steps = (f"{ok[0]['steps_accepted']} + {ok[0]['steps_rejected']} rejected "
                     f"(h {ok[0]['step_min'] * 1e3:g}..{ok[0]['step_max'] * 1e3:g} ms)")
        ratio = f"{med[k] / base:.2f}" if base else "-"
        lines.append(f"| {label[k]} | {med[k]:.3f} | {ratio} | {steps} | {e['zs']:.2e} | "
                     f"{e['zdef']:.2e} | {e['alpha_hat']:.3g} |")
    table = "\n".join(lines)
    print(table)
    if args.out:
        args.out.write_text(table + "\n")
    if args.profile:
        print(profile())
    return 0


if __name__ == "__main__":
    sys.exit(main())
