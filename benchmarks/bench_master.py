"""Benchmark of the co-simulation masters on the 6 s bump system (LPV-FTC, alpha = 0.5).

    .venv/bin/python benchmarks/bench_master.py [--reps 3] [--profile] [--out FILE.md]

Every measurement runs in its own fresh Python process (``--worker KIND``), ``--reps``
times, interleaved, and the wall time is taken inside the worker around one whole run
(load, instantiate, initialize, step, record, free; interpreter start excluded):

* ``gs``, ``jacobi``: our fmpy master, ``master.engine.cosim.simulate`` at 1 ms;
* ``floor``: the same pythonfmu slave classes (``fmus.slaves.*``) instantiated directly in
  the process and driven in the Gauss-Seidel order with their own ``get_real`` /
  ``set_real`` / ``do_step``, with the same links and recording: the master without FMI
  (no ctypes, no C++ pythonfmu layer, no fmpy);
* ``libcosim``, ``ecospy``: the exported ``.ssp`` in libcosimpy and ecospy at 1 ms
  (``master.interop``), observing the same signals;
* ``adaptive``: ``master.engine.adaptive.simulate_adaptive``, with its macro-step count.

Accuracy of ``gs`` and ``adaptive`` against the monolithic reference at 0.1 ms
(``master.app.convergence.reference``) is computed in the parent. Not a test.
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


ADAPTIVE = {"adaptive": _adaptive(0.25), "adaptive_max": _adaptive(1.0)}
KINDS = ("gs", "jacobi", "floor", "libcosim", "ecospy", "adaptive", "adaptive_max")
EQUAL = 1.05  # "equal accuracy": max errors at most 5 % above the 1 ms fixed step's
ERR_KEYS = ("zs", "zdef", "alpha_hat")
ERR_SIGNALS = (("zs", "plant.zs"), ("zdef", "plant.zdef"), ("alpha_hat", "estimator.alpha_hat"))


def _system():
    from fmus.build import DEFAULT_OUT, build_all
    from master.scenarios import bump_system

    build_all(DEFAULT_OUT)
    return bump_system(DEFAULT_OUT, ALPHA, True, "bench")


def floor_run(system) -> tuple[float, np.ndarray]:
    """The system's slave classes driven directly in Python, Gauss-Seidel at 1 ms, with the
    master's exchange plan (``master.engine.cosim._Port`` / ``_Inputs``): per instance one
    ``get_real`` of everything read from it, again only after a change (after a set, only
    its feed-through outputs), per destination one ``set_real`` of all its connected
    inputs, only when a source changed: the same calls as ``master.engine.cosim`` minus FMI
    (no fmpy, ctypes or C++ pythonfmu layer)."""
    import importlib

    from fmus.build import ARTIFACT, SPECS
    from master.engine.system import Connection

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

    class Port:  # one instance: the master's _Port without ctypes
        def __init__(self, o, state_only: set[int]):
            self.o, self.version, self.state_version, self.seen = o, 0, 0, (-1, -1)
            self.state_only, self.vrs, self.out = state_only, [], []

        def need(self, v: int) -> None:
            if v not in self.vrs:
                self.vrs.append(v)

        def freeze(self) -> None:
            first = [v for v in self.vrs if v in self.state_only]
            self.direct = [v for v in self.vrs if v not in self.state_only]
            self.vrs = first + self.direct
            self.index = {v: i for i, v in enumerate(self.vrs)}
            self.n_first = len(first)

        def read(self):
            if self.seen[0] != self.state_version:
                self.out = self.o.get_real(self.vrs)
            elif self.seen[1] != self.version:
                if self.direct:
                    self.out[self.n_first:] = self.o.get_real(self.direct)
            else:
                return self.out
            self.seen = (self.state_version, self.version)
            return self.out

    def state_only(o) -> set[int]:  # outputs declared without feed-through
        by_name = {v.name: k for k, v in o.vars.items()}
        return {by_name[v.name] for v in o.VARIABLES
                if v.causality == "output" and not v.depends}

    ports = {n: Port(o, state_only(o)) for n, o in objs.items()}
    grouped: dict[str, dict[str, list[tuple[str, str]]]] = {}
    for c in system.connections:
        (s, sv), (d, dv) = Connection.split(c.src), Connection.split(c.dst)
        grouped.setdefault(d, {}).setdefault(s, []).append((sv, dv))
    links = []
    for i in system.instances:
        srcs, dvrs = [], []
        for s, pairs in grouped.get(i.name, {}).items():
            svrs = [vr[s][a] for a, _ in pairs]
            for v in svrs:
                ports[s].need(v)
            srcs.append((ports[s], svrs, len(dvrs)))
            dvrs += [vr[i.name][b] for _, b in pairs]
        links.append((ports[i.name], srcs, dvrs))
    refs = system.recorded()
    rec0 = []
    for col, ref in enumerate(refs):
        i, v = Connection.split(ref)
        ports[i].need(vr[i][v])
        rec0.append((ports[i], vr[i][v], col + 1))
    for port in ports.values():
        port.freeze()
    plan = []
    for port, srcs, dvrs in links:
        entries = [[src, [(src.index[v], j0 + k) for k, v in enumerate(svrs)], -1,
                    any(v not in src.state_only for v in svrs)] for src, svrs, j0 in srcs]
        plan.append((port, entries, dvrs, [0.0] * len(dvrs)))
    rec = [(port, port.index[v], col) for port, v, col in rec0]
    n = round(STOP / STEP)
    table = np.full((n + 1, len(refs) + 1), np.nan)

    def update(port, srcs, dvrs, vals):
        changed = False
        for entry in srcs:
            src = entry[0]
            version = src.version if entry[3] else src.state_version
            if version != entry[2]:
                out = src.read()
                for i, j in entry[1]:
                    vals[j] = out[i]
                entry[2] = version
                changed = True
        if changed:
            port.o.set_real(dvrs, vals)
            port.version += 1

    def propagate():
        for p in plan:
            if p[1]:
                update(*p)

    def record(k, t):
        row = table[k]
        row[0] = t
        for port, i, col in rec:
            row[col] = port.read()[i]

    t = 0.0
    propagate()
    record(0, t)
    for k in range(n):
        for p in plan:
            if p[1]:
                update(*p)
            port = p[0]
            port.version += 1
            port.state_version += 1
            if not port.o.do_step(t, STEP):
                raise RuntimeError(f"{port.o.instance_name}: do_step failed at t = {t}")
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
        from master.engine.cosim import simulate

        res = simulate(system, STOP, STEP, algorithm="gauss-seidel" if kind == "gs"
                       else "jacobi", sink=lambda *a: None)
        wall, data = res.metadata["wall_time"], res
    elif kind in ADAPTIVE:
        from master.engine.adaptive import simulate_adaptive

        res = simulate_adaptive(system, STOP, sink=lambda *a: None, **ADAPTIVE[kind])
        wall, data = res.metadata["wall_time"], res
        extra = {k: res.metadata[k] for k in ("steps_accepted", "steps_rejected",
                                               "steps_forced", "step_min", "step_max",
                                               "macro_steps")}
    elif kind == "floor":
        wall, table = floor_run(system)
        refs = system.recorded()
        data = {"time": table[:, 0], **{r: table[:, refs.index(r) + 1] for r in signals}}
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


def profile(top: int = 15) -> str:
    """cProfile of one Gauss-Seidel run at 1 ms: top functions by tottime and cumtime."""
    import cProfile
    import io
    import pstats

    from master.engine.cosim import simulate

    system = _system()
    pr = cProfile.Profile()
    pr.enable()
    simulate(system, STOP, STEP, sink=lambda *a: None)
    pr.disable()
    buf = io.StringIO()
    for key in ("tottime", "cumulative"):
        pstats.Stats(pr, stream=buf).sort_stats(key).print_stats(top)
    return buf.getvalue()


def _targets(med: dict[str, float], runs: dict[str, list[dict]]) -> list[str]:
    """The issue's targets, from the medians of this run."""
    out = []
    gs = med.get("gs")
    for k, text, goal, ok in (("ecospy", "ecospy / ours GS", ">= 1", lambda r: r >= 1.0),
                              ("libcosim", "libcosimpy / ours GS", ">= 2", lambda r: r >= 2.0),
                              ("floor", "ours GS / floor", "<= 1.5", None)):
        if gs and k in med:
            r = med[k] / gs if k != "floor" else gs / med[k]
            met = ok(r) if ok else r <= 1.5
            out.append(f"- {text} = {r:.2f} (target {goal}: {'met' if met else 'not met'})")
    for kind in ADAPTIVE:
        good = [r for r in runs.get(kind, []) if "macro_steps" in r]
        if not (good and runs.get("gs") and "errors" in runs["gs"][0]):
            continue
        a, f = good[0], runs["gs"][0]
        # equal accuracy: every max error within 5 % of the 1 ms fixed step's
        equal = all(a["errors"][k] <= EQUAL * f["errors"][k] for k in ERR_KEYS)
        r = round(STOP / STEP) / a["macro_steps"]
        out.append(f"- macro steps, 1 ms fixed / {kind} = {round(STOP / STEP)} / "
                   f"{a['macro_steps']} = {r:.2f} at "
                   f"{'equal' if equal else 'WORSE'} accuracy (every max error within "
                   f"{100 * (EQUAL - 1):.0f} % of the fixed step's; target >= 3: "
                   f"{'met' if r >= 3 and equal else 'not met'})")
    return out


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
    from master.app.convergence import reference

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
             "adaptive": "ours, adaptive (GS, atol per input, h 1..16 ms)",
             "adaptive_max": "ours, adaptive, estimator inputs 4x looser (h 1..16 ms)"}
    base = med.get("gs")
    lines = [f"Bump 6 s, LPV-FTC, alpha = {ALPHA:g}; median of {args.reps} runs, each in its "
             f"own process; {machine()}", "",
             "| master | wall (s) | / ours GS | macro steps | max err zs (m) | "
             "max err zdef (m) | max err alpha_hat | err alpha_hat at 6 s |",
             "|---|---|---|---|---|---|---|---|"]
    for k in args.kinds:
        if k not in med:
            lines.append(f"| {label[k]} | failed | | | | | | |")
            continue
        ok = [r for r in runs[k] if "wall" in r]
        e = ok[0]["errors"]
        steps = ok[0].get("macro_steps", round(STOP / STEP))
        if k in ADAPTIVE:
            steps = (f"{ok[0]['steps_accepted']} + {ok[0]['steps_rejected']} rejected "
                     f"(h {ok[0]['step_min'] * 1e3:g}..{ok[0]['step_max'] * 1e3:g} ms)")
        ratio = f"{med[k] / base:.2f}" if base else "-"
        lines.append(f"| {label[k]} | {med[k]:.3f} | {ratio} | {steps} | {e['zs']:.2e} | "
                     f"{e['zdef']:.2e} | {e['alpha_hat']:.3g} | {e['alpha_hat_end']:.2g} |")
    lines += ["", *_targets(med, runs)]
    table = "\n".join(lines)
    print(table)
    if args.out:
        args.out.write_text(table + "\n")
    if args.profile:
        print(profile())
    return 0


if __name__ == "__main__":
    sys.exit(main())
