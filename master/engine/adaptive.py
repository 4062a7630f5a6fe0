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
from dataclasses import dataclass, field

import numpy as np

from fmus.errors import MasterError

from .cosim import ALGORITHMS
from .exchange import Network, Stage
from .fmi import CallsFactory
from .results import Result
from .run import Progress, Run, check_times
from .slave import LogSink, Slave
from .system import System

ERROR_ESTIMATE = "zero-order-hold input defect |u(t+h) - u_held| at every connected input"


def _ticks(x: float, base: float, what: str) -> int:
    if not math.isfinite(x / base):
        raise MasterError(f"{what} {x!r} s is not a finite number of h_min = {base!r} s steps")
    n = round(x / base)
    if n < 1 or abs(n * base - x) > 1e-9 * max(abs(x), base):
        raise MasterError(f"{what} {x!r} s is not a whole number of h_min = {base!r} s steps")
    return n


@dataclass(frozen=True)
class Ladder:
    """The steps ``h_min * m`` with m a power of two up to ``m_max``; ``total`` ticks of
    ``h_min`` from ``start`` to the stop time; ``m0`` the first step's."""

    start: float
    h_min: float
    total: int
    m0: int
    m_max: int

    @classmethod
    def of(cls, start_time: float, stop_time: float, rtol: float, h0: float, h_min: float,
           h_max: float) -> Ladder:
        """Checked: positive finite tolerances and steps, h_min <= h0 <= h_max, a run
        length that is a whole number of h_min."""
        for name, v in (("rtol", rtol), ("h0", h0), ("h_min", h_min), ("h_max", h_max)):
            if not (math.isfinite(v) and v > 0.0):
                raise MasterError(f"{name} = {v!r} is not allowed: must be finite and > 0")
        check_times(start_time, stop_time)
        if not h_min <= h0 <= h_max:
            raise MasterError(f"need h_min <= h0 <= h_max, got {h_min}, {h0}, {h_max}")
        total = _ticks(stop_time - start_time, h_min, "run length")
        m_max = 1 << int(math.floor(math.log2(h_max / h_min) + 1e-9))
        m0 = min(m_max, 1 << int(math.floor(math.log2(h0 / h_min) + 1e-9)))
        return cls(start_time, h_min, total, m0, m_max)


@dataclass
class InputDefect:
    """The scaled error of a step (module doc): ``max_i d_i / (atol_i + rtol * max(
    |u_held|, |u_new|, peak_i))``, with ``peak`` the largest |u_i| of the accepted steps."""

    atol: np.ndarray
    rtol: float
    peak: np.ndarray

    @classmethod
    def of(cls, atol: float | dict[str, float], rtol: float, names: list[str]) -> InputDefect:
        """``atol``: one value, or per input name with key ``"*"`` for the rest."""
        if isinstance(atol, dict):
            unknown = set(atol) - set(names) - {"*"}
            if unknown:
                raise MasterError(f"atol for unknown inputs {sorted(unknown)}; "
                                  f"connected inputs: {names}")
            atol_v = np.array([atol.get(n, atol.get("*", 1e-9)) for n in names])
        else:
            atol_v = np.full(len(names), float(atol))
        if not (np.all(np.isfinite(atol_v)) and np.all(atol_v > 0.0)):
            # atol = 0 makes 0/0 for an input at rest: no usable error estimate
            raise MasterError(f"atol = {atol!r} is not allowed: every absolute tolerance "
                              f"must be finite and > 0")
        return cls(atol_v, rtol, np.zeros(len(names)))

    def error(self, held: np.ndarray, new: np.ndarray) -> float:
        """inf for a NaN input: it cannot be judged, never accept it."""
        scale = self.atol + self.rtol * np.maximum(np.maximum(np.abs(held), np.abs(new)),
                                                   self.peak)
        err = float(np.max(np.abs(new - held) / scale)) if len(new) else 0.0
        return err if math.isfinite(err) else math.inf

    def accept(self, new: np.ndarray) -> None:
        self.peak = np.maximum(self.peak, np.abs(new))


@dataclass
class StepStats:
    """Accepted, rejected and forced (accepted at h_min above tolerance) macro steps."""

    accepted: int = 0
    rejected: int = 0
    forced: int = 0
    step_min: float = math.inf
    step_max: float = 0.0

    def add(self, h: float, forced: bool) -> None:
        self.accepted += 1
        self.forced += forced
        self.step_min = min(self.step_min, h)
        self.step_max = max(self.step_max, h)

    def metadata(self) -> dict:
        return {"steps_accepted": self.accepted, "steps_rejected": self.rejected,
                "steps_forced": self.forced,
                "step_min": self.step_min if math.isfinite(self.step_min) else None,
                "step_max": self.step_max, "macro_steps": self.accepted + self.rejected}


@dataclass
class States:
    """The FMU states saved at the start of a macro step, for its rollback; freed by
    :meth:`free`, or on leaving the ``with`` block whatever happens."""

    run: Run
    slaves: list[Slave]
    saved: list = field(default_factory=list)

    def save(self) -> None:
        for s in self.slaves:
            self.run.current = s.name
            self.saved.append((s, s.fmu.getFMUstate()))
        self.run.current = ""

    def restore(self) -> None:
        for s, st in self.saved:
            self.run.current = s.name
            s.fmu.setFMUstate(st)
        self.run.current = ""
        self.free()

    def free(self) -> None:
        for s, st in self.saved:
            s.fmu.freeFMUstate(st)
        self.saved.clear()

    def __enter__(self) -> States:
        return self

    def __exit__(self, *exc) -> None:
        try:
            for s, st in self.saved:
                if s.fmu is not None:
                    s.fmu.freeFMUstate(st)
        except Exception:
            pass
        self.saved.clear()


def simulate_adaptive(system: System, stop_time: float, *, rtol: float = 1e-3,
                      atol: float | dict[str, float] = 1e-9, h0: float = 1e-3,
                      h_min: float = 1.25e-4, h_max: float = 6.4e-2, start_time: float = 0.0,
                      algorithm: str = "gauss-seidel", grow_below: float = 0.25,
                      sink: LogSink | None = None,
                      progress: Progress | None = None, strict: bool = False,
                      calls: CallsFactory | None = None) -> Result:
    """Run ``system`` with an error-controlled communication step (see the module doc).

    ``atol``: one absolute tolerance, or per connected input ``"instance.variable"`` (the
    destination) with key ``"*"`` for the rest. Statistics in ``metadata``:
    ``steps_accepted``, ``steps_rejected``, ``steps_forced``, ``step_min``, ``step_max``.
    ``calls``: as for :func:`~master.engine.cosim.simulate`.
    """
    if algorithm not in ALGORITHMS:
        raise MasterError(f"algorithm {algorithm!r} is not known; choose one of {ALGORITHMS}")
    ladder = Ladder.of(start_time, stop_time, rtol, h0, h_min, h_max)
    stats = StepStats()
    run = Run(system, f"adaptive ({algorithm})", start_time, stop_time,
              {"error_estimate": ERROR_ESTIMATE, "rtol": rtol, "atol": atol, "h0": h0,
               "h_min": h_min, "h_max": ladder.m_max * h_min}, sink=sink, progress=progress,
              calls=calls, statistics=stats.metadata)
    with run:
        net = run.connect(h_min, ladder.m_max * h_min, strict=strict, needs_state=True)
        run.initialize()
        defect = InputDefect.of(atol, rtol, net.input_names)
        _step(run, net, ladder, defect, algorithm == "gauss-seidel", grow_below, stats)
    return run.result()


def _macro_step(plan: list[Stage], t: float, h: float, gauss_seidel: bool) -> None:
    for port, inputs in plan:
        if gauss_seidel and inputs is not None:  # sources stepped before: t + h
            inputs.update()
        port.step(t, h)


def _step(run: Run, net: Network, ladder: Ladder, defect: InputDefect, gauss_seidel: bool,
          grow_below: float, stats: StepStats) -> None:
    """The loop: macro steps, each accepted, or rolled back and retried smaller."""
    # Every held input value, in one buffer: after propagate(t) the values at t; after
    # the Gauss-Seidel updates of a step the values each destination stepped with.
    values = np.frombuffer(net.values, dtype=np.float64, count=net.n_values)

    def propagate(time: float) -> np.ndarray:
        net.propagate(time)
        return values.copy()

    t, n, m = ladder.start, 0, ladder.m0
    propagate(t)
    net.recorder.record(t)
    with States(run, [run.slaves[i.name] for i in run.system.instances]) as states:
        while n < ladder.total:
            m = min(m, ladder.total - n)
            h = m * ladder.h_min
            if m > 1:  # a step at h_min is never rejected: no state to save
                states.save()
            _macro_step(net.plan, t, h, gauss_seidel)
            held = values.copy()  # Jacobi: nothing written since propagate(t)
            t_new = ladder.start + (n + m) * ladder.h_min
            new = propagate(t_new)
            err = defect.error(held, new)
            if err > 1.0 and m > 1:
                stats.rejected += 1
                states.restore()
                net.touch()
                # err is about proportional to h: jump straight to a step that should pass.
                m = max(1, m >> max(1, math.ceil(math.log2(min(err, 2.0**62)))))
                propagate(t)
                continue
            states.free()
            stats.add(h, forced=err > 1.0)
            defect.accept(new)
            n += m
            t = t_new
            run.reached(t)
            net.recorder.record(t)
            if err < grow_below and 2 * m <= ladder.m_max and n % (2 * m) == 0:
                m *= 2
            run.report(t)


def summary(result: Result) -> str:
    """One line of run statistics for the screen."""
    m = result.metadata

    def ms(x: float | None) -> str:
        return "-" if x is None else f"{x * 1e3:g} ms"

    return (f"{m.get('system')}: {m['steps_accepted']} steps accepted, "
            f"{m['steps_rejected']} rejected and retried, {m['steps_forced']} forced at "
            f"h_min; step {ms(m['step_min'])} .. {ms(m['step_max'])}; "
            f"rtol {m['rtol']:g}; {m.get('wall_time', float('nan')):.2f} s wall")
