"""The base of every semiactive-ftc FMU class: the FMI lifecycle around a numerical core.

An FMU class declares its variables (``VARIABLES``, a tuple of :class:`Var`), the steps it
is validated for (``VALID_STEP``), its ``description`` and, if it needs a call after some
inputs are set, ``ON_SET`` (a :class:`SetHook`); it defines the hooks ``_starts`` (start
values known only at instantiation), ``_configure`` (the core from the parameters, in
``self.core``), ``_advance`` (one step of the core) and ``compute_outputs`` (every output
at once; ``output`` too if one output is cheaper alone). The concerns around it, one module
each: the variables and Real access (variables.py), the error reporting (reporting.py), the
FMU state (fmu_state.py), pythonfmu's defects contained (pythonfmu_fixes.py) and the offer
to the loader's fast path (fast_path.py).

Error policy (reporting.py): nothing raises out of an FMI callback. A bad parameter, input
or step is logged (status error, naming the variable, its value and the allowed range) and
the next fmi2DoStep returns fmi2Discard; a call that is itself wrong returns fmi2Error
through the loader and changes nothing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, ClassVar

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from ..core import native
from ..core.design import Design
from . import fast_path, pythonfmu_fixes
from .fmu_state import FmuState
from .pythonfmu_fixes import SafeAccess
from .reporting import CALL_ERROR
from .variables import RealVariables, SetHook, Var

__all__ = ["CALL_ERROR", "DESIGN_RESOURCE", "TIME_TOLERANCE", "FtcSlave", "SetHook", "Var"]

DESIGN_RESOURCE = "artifact.json"  # synthesis output, bundled under resources/
BINARIES = Path("binaries") / "linux64"  # beside resources/ in an FMU: the loader and
# pythonfmu's library (<model>.so, <model>.pythonfmu.so; fmus/build.py)

# fmi2DoStep's communication point must equal the FMU's own time to within this many
# seconds times max(1, |t|) (libcosim's points, from integer nanoseconds, differ by an ulp).
TIME_TOLERANCE = 1e-9


class FtcSlave(FmuState, RealVariables, SafeAccess, Fmi2Slave):
    """Base of the FMU classes: declared variables, input checks, safe callbacks."""

    # Communication steps [s] this FMU's results are validated for (None: any); written
    # into modelDescription.xml (VendorAnnotations) for masters, warned about once here.
    VALID_STEP: ClassVar[tuple[float, float] | None] = None
    # The GUID of the modelDescription.xml built with this code: declared by the class in
    # a built FMU's entry script (fmus/build.py); None for a class used directly, which
    # then neither contains pythonfmu's defects nor offers itself to a loader.
    BUILD_GUID: ClassVar[str | None] = None
    author = "semiactive-ftc developers"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        model = type(self).__name__
        root = Path(self.resources).parent if self.resources else None
        if self.BUILD_GUID is not None:
            pythonfmu_fixes.hold_entry_dict(type(self).__module__)
            try:
                if root is not None:
                    pythonfmu_fixes.finalize_before_exit(
                        root / BINARIES / f"{model}.pythonfmu.so")
            except Exception as e:  # never fail instantiation over the work-around
                self.log(f"could not register the pythonfmu exit work-around: {e}",
                         Fmi2Status.warning)
        self.time = 0.0
        self._phase = "instantiated"  # -> initialization -> stepping -> terminated
        self._error: str | None = None
        self._step_warned = False
        self._register_variables(self._starts())
        self._step_ok: float | None = None  # a step size already checked (see do_step)
        self._configure()
        if self.BUILD_GUID is not None and root is not None:
            mismatch = pythonfmu_fixes.guid_mismatch(root / "modelDescription.xml",
                                                     self.BUILD_GUID)
            if mismatch is not None:
                self._fail(mismatch)  # a persistent error
            fast_path.offer(root / BINARIES / f"{model}.so", self._fast_path_offer())
            if native.KERNELS is None:  # the FMU ships them: say why they did not load
                self.log(f"the compiled kernels did not load ({native.REASON}): running "
                         "the Python reference code (same results, several times slower)",
                         Fmi2Status.warning)

    def _fast_path_offer(self) -> fast_path.FastPathOffer:
        """What the loader needs to serve get_real, set_real and do_step in C."""
        return fast_path.FastPathOffer(
            namespace=self.__dict__, cache_key="_values",
            compute_outputs=self._output_values, output_vrs=self._output_vrs,
            input_names=dict(self._plain_inputs), on_set=self._on_set,
            on_set_vrs=tuple(sorted(self._on_set_vrs)), log_queue=self.log_queue,
            do_step=self.do_step)

    # -- hooks for subclasses ----------------------------------------------------------
    def _starts(self) -> dict[str, float | bool]:
        """Start values known only at instantiation (e.g. from a design resource)."""
        return {}

    def _configure(self) -> None:
        """Build the numerical core from the parameters; raise ValueError if invalid."""

    def _advance(self, t: float, h: float) -> None:
        """Advance the numerical core from t to t + h."""
        raise NotImplementedError

    # -- checks -------------------------------------------------------------------------
    def _in_phase(self, function: str, *allowed: str) -> bool:
        if self._phase in allowed:
            return True
        why = {"instantiated": "before fmi2EnterInitializationMode",
               "initialization": "in initialization mode",
               "stepping": "after initialization",
               "terminated": "after fmi2Terminate"}[self._phase]
        self._reject(f"{function} is not allowed {why} (call fmi2Reset to start again)"
                     if self._phase == "terminated" else f"{function} is not allowed {why}")
        return False

    def input_problems(self) -> list[str]:
        """Non-finite or out-of-range inputs, one message per variable."""
        out = []
        for v in self._real_inputs:
            x = getattr(self, v.name)
            if not math.isfinite(x):
                out.append(f"input {v.name} = {x!r} is not allowed: must be finite")
            elif (v.min is not None and x < v.min) or (v.max is not None and x > v.max):
                out.append(
                    f"input {v.name} = {x!r} is outside the allowed range "
                    f"[{v.min if v.min is not None else '-inf'}, "
                    f"{v.max if v.max is not None else 'inf'}] {v.unit}".rstrip()
                )
        return out

    # -- FMI callbacks --------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        if not self._in_phase("fmi2SetupExperiment", "instantiated"):
            return
        if not math.isfinite(start_time):
            self._reject(f"fmi2SetupExperiment: startTime = {start_time!r} s must be finite")
            return
        self.time = float(start_time)
        self._values = None

    def enter_initialization_mode(self) -> None:
        if self._in_phase("fmi2EnterInitializationMode", "instantiated"):
            self._phase = "initialization"

    def terminate(self) -> None:
        if self._in_phase("fmi2Terminate", "stepping", "initialization"):
            self._phase = "terminated"

    def exit_initialization_mode(self) -> None:
        if not self._in_phase("fmi2ExitInitializationMode", "initialization"):
            return
        self._phase = "stepping"
        self._values = None
        self._step_ok = None
        try:
            self._configure()
        except ValueError as e:
            self._fail(f"invalid parameters: {e}")
        except Exception as e:  # never let an exception become fmi2Fatal
            self._fail(f"initialization failed: {type(e).__name__}: {e}")

    def do_step(self, current_time: float, step_size: float) -> bool:
        # Fast path: stepping, no pending error, a step size checked before, the FMU's own
        # time (within the checked path's tolerance: a master's t = k h differs from the
        # sum of the steps by rounding in about one step in ten), every input in its range
        # (one comparison each; NaN and inf fail it). Any doubt: the checked path below,
        # which logs why.
        try:
            now = self.time
            fast = (self._phase == "stepping" and self._error is None
                    and step_size == self._step_ok
                    and (current_time == now or abs(current_time - now)
                         <= TIME_TOLERANCE * (now if now > 1.0 else 1.0)))
            if fast:  # the inputs are attributes in __dict__ (a missing one: checked path)
                d = self.__dict__
                for name, lo, hi in self._input_bounds:
                    if not lo <= d[name] <= hi:
                        fast = False
                        break
        except Exception:
            fast = False
        if not fast:
            return self._do_step_checked(current_time, step_size)
        return self._commit_step(current_time, step_size)

    def _commit_step(self, current_time: float, step_size: float) -> bool:
        """Advance the core over a checked step; a failure is logged, never fmi2Fatal."""
        try:
            self._values = None
            self._advance(current_time, step_size)
            self.time = current_time + step_size
            return True
        except Exception as e:  # never let an exception become fmi2Fatal
            self.log(f"step from t = {current_time:g} s failed: {type(e).__name__}: {e}",
                     Fmi2Status.error)
            return False

    def _do_step_checked(self, current_time: float, step_size: float) -> bool:
        try:
            if not self._in_phase("fmi2DoStep", "stepping"):
                return False
            if not (math.isfinite(current_time)
                    and abs(current_time - self.time)
                    <= TIME_TOLERANCE * max(1.0, abs(self.time))):
                self._reject(f"fmi2DoStep: the communication point {current_time!r} s is not "
                             f"this FMU's time {self.time!r} s (allowed difference "
                             f"{TIME_TOLERANCE:g} s x max(1, |t|)): steps must follow each "
                             "other; use fmi2SetFMUstate to go back")
                return False
            if self._error is not None:
                self.log(f"cannot step at t = {current_time:g} s: {self._error}",
                         Fmi2Status.error)
                return False
            if not (math.isfinite(step_size) and step_size > 0.0):
                self.log(f"communication step size = {step_size!r} s is not allowed: "
                         f"must be finite and > 0 (at t = {current_time:g} s)", Fmi2Status.error)
                return False
            rng = self.VALID_STEP
            if rng is not None and not self._step_warned and not (
                    rng[0] * (1 - 1e-9) <= step_size <= rng[1] * (1 + 1e-9)):
                self._step_warned = True
                self.log(f"communication step {step_size:g} s is outside the range "
                         f"[{rng[0]:g}, {rng[1]:g}] s this FMU is validated for: its results "
                         "are not validated at this step", Fmi2Status.warning)
            problems = self.input_problems()
            if problems:
                for msg in problems:
                    self.log(f"{msg} (at t = {current_time:g} s)", Fmi2Status.error)
                return False
            self._step_ok = step_size  # checked (and warned about, if outside VALID_STEP)
        except Exception as e:  # never let an exception become fmi2Fatal
            self.log(f"step check at t = {current_time:g} s failed: "
                     f"{type(e).__name__}: {e}", Fmi2Status.error)
            return False
        return self._commit_step(current_time, step_size)

    def parameter(self, name: str) -> float:
        """Current value of a declared parameter, as float."""
        return float(getattr(self, name))

    def design(self) -> Design:
        """The synthesis artifact bundled in the FMU's resources (``artifact.json``)."""
        if getattr(self, "_design_cache", None) is None:
            if not self.resources:
                raise ValueError("no resources folder: the synthesis artifact is missing")
            path = Path(self.resources) / DESIGN_RESOURCE
            self._design_cache = Design.from_dict(json.loads(path.read_text()))
        return self._design_cache
