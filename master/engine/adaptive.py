"""Variable communication step with error control and rollback.

Error estimate: the **input defect** of the coupling. Over a macro step [t, t + h] every
connected input is held at the value written before ``fmi2DoStep`` (Gauss-Seidel: the
source's value at t + h if the source stepped before, else at t; Jacobi: at t). After the
step the connections are propagated at t + h and each input's held value is compared with
the value its source actually has there: ``d = |u(t + h) - u_held|``. This is the error of
the zero-order-hold input approximation at the end of the step, the part of the error the
master introduces and controls; it costs nothing beyond the propagation the master does
anyway, is exactly zero on Gauss-Seidel edges whose source is already at t + h, and is
generic (no model knowledge). Step doubling (one 2h step against two h steps) would cost
three macro steps per two and also measure each FMU's internal integration error, which
the FMUs already control themselves (RK4 sub-steps, exact discretizations).

Scaled error: ``err = max_i d_i / (atol_i + rtol * max(|u_held|, |u_new|, peak_i))`` with
``peak_i`` the largest |u_i| seen so far (a nominal value learned on the fly, so that a
decaying signal is judged against its own size, not against zero). ``err > 1``: the step
is rejected, every FMU is restored with ``fmi2SetFMUstate`` to the state saved at t, and
the step is retried with the step halved (at ``h_min`` a step is accepted regardless and
counted as forced). ``err < grow_below`` (default 0.25; err is about proportional to h)
on an accepted step: the next step is doubled, up to ``h_max``.

Tolerances in practice: the peak-relative scale suits signals judged against their own
size; an FMU that judges its inputs against absolute levels (the fault estimator against
its noise levels r_zdef, r_zdef_dot) needs per-input absolute tolerances and a negligible
``rtol``. On the 6 s bump, ``atol`` = 40 um on positions, 0.4 mm/s on rates, 2 N on forces,
0.004 on alpha_hat (the estimator's inputs 4x tighter), ``rtol`` = 1e-6, h 1..16 ms reaches
the accuracy of the 1 ms fixed step with 1.8x fewer macro steps
(``benchmarks/bench_master.py``): 1 ms while the car moves, up to 16 ms before the bump and
in the tail. Steps longer than 1 ms while the car still moves cost the estimator's
alpha_hat much more than the plant: it needs its measurements at about 1 kHz.

Steps are ``h_min * 2**k``, and the time is an integer count of ``h_min`` ticks: every
communication point is exact (no accumulated rounding), a doubled step starts only on a
multiple of itself, and the FMUs' caches of discretizations keyed by h (estimator,
controller) see only a handful of distinct steps.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np
from fmpy.fmi1 import FMICallException

from fmus import provenance
from fmus.errors import MasterError

from .cosim import (
    ALGORITHMS,
    Progress,
    _Network,
    _partial,
    _Recorder,
    check_steps,
    defer_signals,
    initialize,
    raise_signal,
    stopped,
)
from .results import Result
from .slave import LogSink, Slave, stderr_sink
from .system import System

ERROR_ESTIMATE = "zero-order-hold input defect |u(t+h) - u_held| at every connected input"


def _ticks(x: float, base: float, what: str) -> int:
    n = round(x / base)
    if n < 1 or abs(n * base - x) > 1e-9 * max(abs(x), base):
        raise MasterError(f"{what} {x!r} s is not a whole number of h_min = {base!r} s steps")
    return n


def simulate_adaptive(system: System, stop_time: float, *, rtol: float = 1e-3,
                      atol: float | dict[str, float] = 1e-9, h0: float = 1e-3,
                      h_min: float = 1.25e-4, h_max: float = 6.4e-2, start_time: float = 0.0,
                      algorithm: str = "gauss-seidel", grow_below: float = 0.25,
                      sink: LogSink | None = None,
                      progress: Progress | None = None, strict: bool = False) -> Result:
    """Run ``system`` with an error-controlled communication step (see the module doc).

    ``atol``: one absolute tolerance, or per connected input ``"instance.variable"`` (the
    destination) with key ``"*"`` for the rest. Statistics in ``metadata``:
    ``steps_accepted``, ``steps_rejected``, ``steps_forced``, ``step_min``, ``step_max``.
    """
    if algorithm not in ALGORITHMS:
        raise MasterError(f"algorithm {algorithm!r} is not known; choose one of {ALGORITHMS}")
    for name, v in (("rtol", rtol), ("h0", h0), ("h_min", h_min), ("h_max", h_max)):
        if not (math.isfinite(v) and v > 0.0):
            raise MasterError(f"{name} = {v!r} is not allowed: must be finite and > 0")
    if not (math.isfinite(stop_time) and stop_time > start_time):
        raise MasterError(f"stop time {stop_time!r} s must be finite and > start time "
                          f"{start_time!r} s")
    if not h_min <= h0 <= h_max:
        raise MasterError(f"need h_min <= h0 <= h_max, got {h_min}, {h0}, {h_max}")
    total = _ticks(stop_time - start_time, h_min, "run length")
    m_max = 1 << int(math.floor(math.log2(h_max / h_min) + 1e-9))
    m = min(m_max, 1 << int(math.floor(math.log2(h0 / h_min) + 1e-9)))
    sink = sink or stderr_sink()
    meta: dict = {"system": system.name, "algorithm": f"adaptive ({algorithm})",
                  "error_estimate": ERROR_ESTIMATE, "rtol": rtol, "atol": atol, "h0": h0,
                  "h_min": h_min, "h_max": m_max * h_min, "start_time": start_time,
                  "stop_time": stop_time, "complete": False, "error": None,
                  "environment": provenance.environment().as_dict()}
    stats = {"steps_accepted": 0, "steps_rejected": 0, "steps_forced": 0,
             "step_min": math.inf, "step_max": 0.0}
    slaves: dict[str, Slave] = {}
    saved: list = []
    recorder: _Recorder | None = None
    t = start_time
    current = ""
    wall0 = _time.perf_counter()
    interrupted, restore_signals = defer_signals()

    def free_saved() -> None:
        for s, st in saved:
            s.fmu.freeFMUstate(st)
        saved.clear()

    try:
        for inst in system.instances:
            if inst.name in slaves:
                raise MasterError(f"instance name {inst.name!r} is used twice")
            current = inst.name
            slaves[inst.name] = Slave(inst.name, inst.fmu, sink)
            cs = slaves[inst.name].md.coSimulation
            if not cs.canGetAndSetFMUstate:
                raise MasterError(f"instance {inst.name!r}: the FMU cannot get and set its "
                                  f"state; a step with rollback needs canGetAndSetFMUstate")
        net = _Network(system, slaves)
        net.refuse_loops(False)
        check_steps(slaves, h_min, m_max * h_min, sink, meta, strict)
        recorder = net.recorder
        order = [slaves[i.name] for i in system.instances]
        initialize(system, slaves, start_time, stop_time)
        current = ""
        plan = net.plan
        # Absolute tolerance per held input (links in plan order, then driven signals).
        dst_names = net.input_names
        if isinstance(atol, dict):
            unknown = set(atol) - set(dst_names) - {"*"}
            if unknown:
                raise MasterError(f"atol for unknown inputs {sorted(unknown)}; "
                                  f"connected inputs: {dst_names}")
            atol_v = np.array([atol.get(n, atol.get("*", 1e-9)) for n in dst_names])
        else:
            atol_v = np.full(len(dst_names), float(atol))
        if not (np.all(np.isfinite(atol_v)) and np.all(atol_v > 0.0)):
            # atol = 0 makes 0/0 for an input at rest: no usable error estimate
            raise MasterError(f"atol = {atol!r} is not allowed: every absolute tolerance "
                              f"must be finite and > 0")
        peak = np.zeros(len(dst_names))
        # Every held input value, in one buffer: after propagate(t) the values at t; after
        # the Gauss-Seidel updates of a step the values each destination stepped with.
        values = np.frombuffer(net.values, dtype=np.float64, count=net.n_values)

        def propagate(time: float) -> np.ndarray:
            net.propagate(time)
            return values.copy()

        jacobi = algorithm == "jacobi"
        propagate(t)
        recorder.record(t)
        n = 0
        while n < total:
            m = min(m, total - n)
            h = m * h_min
            if m > 1:  # a step at h_min is never rejected: no state to save
                for s in order:
                    current = s.name
                    saved.append((s, s.fmu.getFMUstate()))
                current = ""
            for port, inputs in plan:
                if inputs is not None and not jacobi:  # sources stepped before: t + h
                    inputs.update()
                port.step(t, h)
            u_held = values.copy()  # Jacobi: nothing written since propagate(t)
            t_new = start_time + (n + m) * h_min
            new = propagate(t_new)
            scale = atol_v + rtol * np.maximum(np.maximum(np.abs(u_held), np.abs(new)), peak)
            err = float(np.max(np.abs(new - u_held) / scale)) if len(new) else 0.0
            if not math.isfinite(err):  # a NaN input cannot be judged: never accept it
                err = math.inf
            if err > 1.0 and m > 1:
                stats["steps_rejected"] += 1
                for s, st in saved:
                    current = s.name
                    s.fmu.setFMUstate(st)
                current = ""
                free_saved()
                net.touch()
                # err is about proportional to h: jump straight to a step that should pass.
                m = max(1, m >> max(1, math.ceil(math.log2(min(err, 2.0**62)))))
                propagate(t)
                continue
            free_saved()
            if err > 1.0:
                stats["steps_forced"] += 1
            stats["steps_accepted"] += 1
            stats["step_min"] = min(stats["step_min"], h)
            stats["step_max"] = max(stats["step_max"], h)
            peak = np.maximum(peak, np.abs(new))
            n += m
            t = t_new
            if interrupted:
                raise_signal(interrupted)
            recorder.record(t)
            if err < grow_below and 2 * m <= m_max and n % (2 * m) == 0:
                m *= 2
            if progress is not None:
                progress(t - start_time, stop_time - start_time)
        meta["complete"] = True
    except (Exception, KeyboardInterrupt) as e:
        err = stopped(e, current, slaves, t, meta,
                      lambda: _partial(recorder, _stats(meta, stats), wall0))
        if err is e:
            raise
        raise err from (None if isinstance(e, FMICallException | KeyboardInterrupt) else e)
    finally:
        restore_signals()
        try:
            for s, st in saved:
                if s.fmu is not None:
                    s.fmu.freeFMUstate(st)
        except Exception:
            pass
        saved.clear()
        for s in slaves.values():
            s.free()
    meta["wall_time"] = _time.perf_counter() - wall0
    return recorder.result(_stats(meta, stats))


def _stats(meta: dict, stats: dict) -> dict:
    meta.update(stats)
    if not math.isfinite(meta["step_min"]):
        meta["step_min"] = None
    meta["macro_steps"] = stats["steps_accepted"] + stats["steps_rejected"]
    return meta


def summary(result: Result) -> str:
    """One line of run statistics for the screen."""
    m = result.metadata

    def ms(x: float | None) -> str:
        return "-" if x is None else f"{x * 1e3:g} ms"

    return (f"{m.get('system')}: {m['steps_accepted']} steps accepted, "
            f"{m['steps_rejected']} rejected and retried, {m['steps_forced']} forced at "
            f"h_min; step {ms(m['step_min'])} .. {ms(m['step_max'])}; "
            f"rtol {m['rtol']:g}; {m.get('wall_time', float('nan')):.2f} s wall")
