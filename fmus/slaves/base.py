"""Thin FMI wrapper shared by every semiactive-ftc FMU.

Each FMU class declares its interface once, as a tuple of :class:`Var` (name,
causality, unit, description, start, range, direct dependencies). The same declaration
registers the pythonfmu variables at run time and completes modelDescription.xml at
build time (units, ranges, ModelStructure), so the two cannot drift apart.

Error policy (DESIGN.md): nothing raises out of an FMI callback, since pythonfmu turns a
Python exception into fmi2Fatal. A bad parameter, input or step is reported through the
FMI logger (status error, naming the variable, its value and the allowed range) and the
next fmi2DoStep returns fmi2Discard, the only non-fatal error status pythonfmu offers.

A call that is itself wrong (an unknown value reference, a call in the wrong state, a
communication point that is not the FMU's time, a malformed FMU state) is logged with
status error and the category :data:`CALL_ERROR`: the FMU's loader
(``fmus/loader/sftc_loader.c``) then returns fmi2Error for that call, which pythonfmu alone
cannot; it changes nothing in the instance.
"""

from __future__ import annotations

import ctypes
import json
import math
import operator
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from ..core import native
from ..core.design import Design


@dataclass(frozen=True)
class Var:
    """One FMU variable as declared in DESIGN.md."""

    name: str
    causality: str  # "parameter", "input" or "output"
    unit: str  # SI unit, "1" when dimensionless, "" for Booleans
    description: str
    start: float | bool | None = None
    min: float | None = None
    max: float | None = None
    type: str = "Real"  # "Real", "Integer" or "Boolean"
    depends: tuple[str, ...] = ()  # outputs: inputs/parameters with direct feed-through


# pythonfmu 0.7.0's loader (findClass in PySlaveInstance.cpp) calls Py_DECREF on the
# *borrowed* dict of the FMU's entry module at every fmi2Instantiate. Unbalanced, the
# second instance of an FMU in one process finds a freed module dict ("module has no
# attribute ..."). The entry script holds one extra reference to its own globals, and
# every instance adds one here, so the count never reaches zero.
_ENTRY_DICT_REFS: list[dict] = []

DESIGN_RESOURCE = "artifact.json"  # synthesis output, bundled under resources/

# Log category that makes the loader return fmi2Error for the current call.
CALL_ERROR = "logFmiCallError"

# fmi2DoStep's communication point must equal the FMU's own time to within this many
# seconds times max(1, |t|) (libcosim's points, from integer nanoseconds, differ by an ulp).
TIME_TOLERANCE = 1e-9

_STATE_KEYS = frozenset({"variables", "time", "error", "core"})


def _check_state(state: Any) -> None:
    """Raise ValueError unless ``state`` has the shape :meth:`FtcSlave._get_fmu_state`
    gives (checked before anything is restored)."""
    if not isinstance(state, dict) or set(state) != _STATE_KEYS:
        keys = sorted(state) if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"malformed FMU state: expected the keys {sorted(_STATE_KEYS)}, "
                         f"got {keys}")
    if not isinstance(state["variables"], dict) or not all(
            isinstance(k, str) and isinstance(v, (bool, int, float))
            for k, v in state["variables"].items()):
        raise ValueError("malformed FMU state: 'variables' must map names to numbers")
    t = state["time"]
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
        raise ValueError(f"malformed FMU state: time {t!r} is not a finite number")
    if state["error"] is not None and not isinstance(state["error"], str):
        raise ValueError("malformed FMU state: 'error' must be a string or null")
    if state["core"] is not None and not isinstance(state["core"], (dict, list)):
        raise ValueError("malformed FMU state: 'core' must be an object, a list or null")

# pythonfmu 0.7.0 (Linux) keeps its interpreter state in a static shared_ptr and resets it
# again from an __attribute__((destructor)) that runs at exit *after* the static has been
# destroyed: a double free, "corrupted double-linked list", SIGABRT at process exit. Its
# libraries are never unloaded (fmi2FreeInstance + dlclose keep them mapped), so each
# library's own `finalizePythonInterpreter` is registered as a C exit handler (pinned so
# the pointer stays valid): registered after the library's static destructors, it runs
# before them and leaves nothing for the late destructor to free twice.
_EXIT_HANDLERS: dict[str, object] = {}


def _contain_pythonfmu_exit_bug(resources: str | None, model_identifier: str) -> None:
    if not sys.platform.startswith("linux") or not resources:
        return
    # pythonfmu's library, renamed beside our loader (binaries/linux64/<model>.so, see
    # fmus/loader/sftc_loader.c and fmus/build.py)
    lib = (Path(resources).parent / "binaries" / "linux64"
           / f"{model_identifier}.pythonfmu.so")
    try:
        key = str(lib.resolve(strict=True))
    except OSError:
        return  # not running from an extracted FMU (e.g. the build instantiating us)
    if key in _EXIT_HANDLERS:
        return
    import ctypes

    handle = ctypes.CDLL(key)  # the library the host loaded; keeps it mapped until exit
    finalize = getattr(handle, "finalizePythonInterpreter", None)
    if finalize is None:
        return
    cxa_atexit = ctypes.CDLL(None).__cxa_atexit
    cxa_atexit.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    cxa_atexit.restype = ctypes.c_int
    if cxa_atexit(ctypes.cast(finalize, ctypes.c_void_p), None, None) == 0:
        _EXIT_HANDLERS[key] = handle

_CAUSALITY = {
    "parameter": Fmi2Causality.parameter,
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
}


def _variability(v: Var) -> Fmi2Variability:
    if v.causality == "parameter":
        return Fmi2Variability.fixed
    return Fmi2Variability.continuous if v.type == "Real" else Fmi2Variability.discrete


class FtcSlave(Fmi2Slave):
    """Base of the FMU classes: declared variables, input checks, safe callbacks."""

    VARIABLES: ClassVar[tuple[Var, ...]] = ()
    # Communication steps [s] this FMU's results are validated for (None: any); written
    # into modelDescription.xml (VendorAnnotations) for masters, warned about once here.
    VALID_STEP: ClassVar[tuple[float, float] | None] = None
    author = "semiactive-ftc developers"
    license = "MIT"
    log_categories: ClassVar[dict[str, str]] = {
        **Fmi2Slave.log_categories,
        CALL_ERROR: "Errors that make the current FMI call return fmi2Error (wrong value "
                    "reference, state, communication point or FMU state).",
    }

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        entry = sys.modules.get(type(self).__module__)
        if entry is not None and hasattr(entry, "_PYTHONFMU_DICT_REF"):
            _ENTRY_DICT_REFS.append(vars(entry))
            try:
                _contain_pythonfmu_exit_bug(self.resources, type(self).__name__)
            except Exception as e:  # never fail instantiation over the work-around
                self.log(f"could not register the pythonfmu exit work-around: {e}",
                         Fmi2Status.warning)
        self.time = 0.0
        self._phase = "instantiated"  # -> initialization -> stepping -> terminated
        self._error: str | None = None
        self._step_warned = False
        self._by_name = {v.name: v for v in self.VARIABLES}
        self._real_inputs = tuple(v for v in self.VARIABLES
                                  if v.causality == "input" and v.type == "Real")
        starts = self._starts()
        plain: set[str] = set()  # inputs and parameters with the plain setter
        for v in self.VARIABLES:
            if v.causality == "output":
                getter = self._make_output_getter(v.name)
                setter = self._make_output_setter(v.name)
            else:
                setattr(self, v.name, starts.get(v.name, v.start))
                getter = self._make_getter(v.name)
                setter = self._make_setter(v.name)
                if getattr(setter, "__code__", None) is _PLAIN_SETTER:
                    plain.add(v.name)
            cls = {"Real": Real, "Boolean": Boolean, "Integer": Integer}[v.type]
            self.register_variable(
                cls(
                    v.name,
                    causality=_CAUSALITY[v.causality],
                    variability=_variability(v),
                    description=v.description,
                    getter=getter,
                    setter=setter,
                )
            )
        # Fast Real access by value reference: dicts of the declared Real variables only,
        # so any other number (pythonfmu passes 4294967286 as -10) misses and takes the
        # checked slow path; no isinstance per value.
        self._real_getters = {vr: var.getter for vr, var in self.vars.items()
                              if isinstance(var, Real)}
        self._real_setters = {vr: var.setter for vr, var in self.vars.items()
                              if isinstance(var, Real)}
        by_name = {var.name: vr for vr, var in self.vars.items()}
        # Outputs: all computed at once (compute_outputs), cached until the next change
        # (a step, a set, a restored state, an error); value reference -> value.
        self._output_names = tuple(v.name for v in self.VARIABLES if v.causality == "output")
        self._output_index = {name: i for i, name in enumerate(self._output_names)}
        self._output_vrs = tuple(by_name[n] for n in self._output_names)
        self._values: tuple[float, ...] | None = None
        self._pickers: dict[tuple[int, ...], Any] = {}
        # Real inputs whose setter is the plain attribute assignment (set in one dict
        # update), and each Real input's allowed closed range (None -> the largest finite
        # double, so that one comparison also rejects NaN and +-inf).
        self._plain_inputs = {by_name[v.name]: v.name for v in self._real_inputs
                              if v.name in plain}
        big = sys.float_info.max
        self._input_bounds = tuple(
            (v.name, -big if v.min is None else float(v.min), big if v.max is None
             else float(v.max)) for v in self._real_inputs)
        self._step_ok: float | None = None  # a step size already checked (see do_step)
        self._configure()
        if entry is not None:
            self._check_guid(getattr(entry, "_BUILD_GUID", None))
            self._offer_to_loader()
            if native.KERNELS is None:  # the FMU ships them: say why they did not load
                self.log(f"the compiled kernels did not load ({native.REASON}): running "
                         "the Python reference code (same results, several times slower)",
                         Fmi2Status.warning)

    def _offer_to_loader(self) -> None:
        """Offer this instance to the FMU's C loader (fmus/loader/sftc_loader.c, "the fast
        path"): it then serves fmi2GetReal of outputs and fmi2SetReal of plain inputs from
        this object in C, as get_real and set_real below do on their usual path, and calls
        do_step directly, without pythonfmu's per-call Python lists, method lookup by name
        and log-queue scan. A loader that is not this
        FMU's (a host that copied the library elsewhere) never gets the offer: pythonfmu's
        path then serves every call, with the same results."""
        lib = Path(self.resources).parent / "binaries" / "linux64" / f"{type(self).__name__}.so"
        try:
            offer = ctypes.PyDLL(str(lib)).sftc_offer_instance  # the host's copy, GIL held
        except (OSError, AttributeError):
            return
        offer.argtypes, offer.restype = [ctypes.py_object], None
        hook = self._set_hook()
        own = type(self).set_real is FtcSlave.set_real
        plain = self._plain_inputs if own or hook is not None else {}
        hook_fn, hook_vrs = hook if hook is not None else (None, ())
        offer((self.__dict__, self._output_values, tuple(self._output_vrs), dict(plain),
               self.log_queue, self.do_step, hook_fn, tuple(hook_vrs)))

    def _set_hook(self):
        """A class whose set_real is this one's plus a call when some inputs are set
        returns (that call, those value references): the loader's fast path then makes the
        call after setting them. None: set_real is this one's, or unknown to the loader."""
        return None

    def _check_guid(self, built: str | None) -> None:
        """pythonfmu never sees the GUID the host passes to fmi2Instantiate; what we can
        check is that the FMU's modelDescription.xml (the one the host read it from) is
        the one built with this code. A mismatch is a persistent error."""
        if built is None or not self.resources:
            return
        md = Path(self.resources).parent / "modelDescription.xml"
        try:
            text = md.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return  # not an extracted FMU layout: nothing to compare with
        import re

        found = re.search(r'\bguid="([^"]*)"', text)
        if found is None or found.group(1) != built:
            self._fail(f"GUID mismatch: modelDescription.xml declares "
                       f"{found.group(1) if found else 'no guid'!r}, this FMU's code was "
                       f"built for {built!r}: the archive mixes files of different builds")

    # -- variable access ---------------------------------------------------------------
    def _make_getter(self, name: str):
        return lambda: getattr(self, name)

    def _make_setter(self, name: str):
        def setter(value: Any) -> None:
            setattr(self, name, value)
        return setter

    def _make_output_getter(self, name: str):
        # After a persistent error (invalid parameters, failed initialization or state
        # restore) there is no valid configuration to report: NaN, so that a host which
        # ignores fmi2Discard (Ecos does) shows the failure instead of a car at rest.
        # A step discarded for a bad input keeps the outputs at t, as FMI 2.0 asks.
        return lambda: math.nan if self._error is not None else self.output(name)

    def _make_output_setter(self, name: str):
        def setter(value: Any) -> None:
            self._reject(f"{name} is an output and cannot be set (tried {value!r})")
        return setter

    def _output_values(self) -> tuple[float, ...] | None:
        """Every output in declaration order, computed once per change (None if their
        computation raised: the caller then takes the per-variable path, which names the
        culprit)."""
        values = self._values
        if values is None:
            if self._error is not None:
                values = (math.nan,) * len(self._output_names)
            else:
                try:
                    values = self.compute_outputs()
                except Exception:
                    return None
            self._values = values
        return values

    def _picker(self, vrs: tuple[int, ...]):
        """A function taking the outputs tuple to the list of ``vrs`` (all outputs), cached
        per tuple of value references; None if one of them is not an output."""
        index = {vr: i for i, vr in enumerate(self._output_vrs)}
        if not vrs or not all(vr in index for vr in vrs):
            return None
        if len(self._pickers) > 64:  # a host asking for ever new combinations
            self._pickers.clear()
        if len(vrs) == 1:
            i = index[vrs[0]]
            pick = self._pickers[vrs] = lambda values: [values[i]]
        else:
            get = operator.itemgetter(*(index[vr] for vr in vrs))
            pick = self._pickers[vrs] = lambda values: list(get(values))
        return pick

    def get_real(self, vrs: list[int]) -> list[float]:
        values = self._values
        if values is None:
            values = self._output_values()
        if values is not None:
            key = tuple(vrs)
            pick = self._pickers.get(key)
            if pick is None:
                pick = self._picker(key)
            if pick is not None:
                return pick(values)
        try:  # not only outputs, or the outputs raised: variable by variable
            getters = self._real_getters
            return [float(getters[vr]()) for vr in vrs]
        except Exception:  # never let an exception become fmi2Fatal: the slow path
            return [self._get_real_one(vr) for vr in vrs]  # names the culprit

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._values = None
        try:  # plain inputs only: one dict update
            self.__dict__.update(zip(map(self._plain_inputs.__getitem__, vrs), values))
            return
        except KeyError:
            pass
        setters = self._real_setters
        try:
            for vr, value in zip(vrs, values):
                setters[vr](value)
        except Exception:
            for vr, value in zip(vrs, values):
                self._set_real_one(vr, value)

    def _real_var(self, vr: int, function: str):
        var = self.vars.get(vr) if isinstance(vr, int) and vr >= 0 else None
        if var is None or not isinstance(var, Real):
            self._reject(f"{function}: {self._describe_vr(vr, 'Real')}")
            return None
        return var

    def _describe_vr(self, vr: Any, kind: str) -> str:
        """Why ``vr`` is not a declared variable of type ``kind``; pythonfmu hands value
        references over as C ints, so 4294967286 arrives as -10 and is named as sent."""
        shown = vr & 0xFFFFFFFF if isinstance(vr, int) else vr
        var = self.vars.get(vr) if isinstance(vr, int) and vr >= 0 else None
        if var is None:
            return (f"value reference {shown!r} is not declared (this FMU declares "
                    f"0..{max(self.vars, default=-1)})")
        article = "an" if kind[0] in "AEIOU" else "a"
        return f"value reference {shown!r} is {var.name}, not {article} {kind}"

    def _get_real_one(self, vr: int) -> float:
        var = self._real_var(vr, "fmi2GetReal")
        if var is None:
            return math.nan
        try:
            return float(var.getter())
        except Exception as e:
            # e.g. a NaN input the output depends on: NaN now, and the next step is
            # discarded by the input check; not a persistent error.
            self.log(f"cannot evaluate {var.name}: {type(e).__name__}: {e}", Fmi2Status.error)
            return math.nan

    # Integer, Boolean and String access: pythonfmu's versions raise on an unknown value
    # reference or a type mismatch (which would become fmi2Fatal) and index its dict with
    # the wrapped-around number; every reference is checked first, so nothing is set
    # unless all are valid.
    def _safe(self, function: str, kind: type, vrs: list[int], call, fallback):
        bad = [vr for vr in vrs if not (isinstance(vr, int) and vr >= 0
                                        and isinstance(self.vars.get(vr), kind))]
        if bad:
            self._reject(f"{function}: {self._describe_vr(bad[0], kind.__name__)}")
            return fallback
        try:
            return call()
        except Exception as e:
            self._fail(f"{function}: {type(e).__name__}: {e}")
            return fallback

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._safe("fmi2GetInteger", Integer, vrs,
                          lambda: Fmi2Slave.get_integer(self, vrs), [0] * len(vrs))

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._safe("fmi2GetBoolean", Boolean, vrs,
                          lambda: Fmi2Slave.get_boolean(self, vrs), [False] * len(vrs))

    def get_string(self, vrs: list[int]) -> list[str]:
        from pythonfmu import String
        return self._safe("fmi2GetString", String, vrs,
                          lambda: Fmi2Slave.get_string(self, vrs), [""] * len(vrs))

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._values = None
        self._safe("fmi2SetInteger", Integer, vrs,
                   lambda: Fmi2Slave.set_integer(self, vrs, values), None)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._values = None
        self._safe("fmi2SetBoolean", Boolean, vrs,
                   lambda: Fmi2Slave.set_boolean(self, vrs, values), None)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._values = None
        from pythonfmu import String
        self._safe("fmi2SetString", String, vrs,
                   lambda: Fmi2Slave.set_string(self, vrs, values), None)

    def _set_real_one(self, vr: int, value: float) -> None:
        var = self._real_var(vr, "fmi2SetReal")
        if var is None:
            return
        try:
            var.setter(value)
        except Exception as e:
            self._fail(f"cannot set {var.name} = {value!r}: {type(e).__name__}: {e}")

    # -- hooks for subclasses ----------------------------------------------------------
    def _starts(self) -> dict[str, float | bool]:
        """Start values known only at instantiation (e.g. from a design resource)."""
        return {}

    def _configure(self) -> None:
        """Build the numerical core from the parameters; raise ValueError if invalid."""

    def compute_outputs(self) -> tuple[float, ...]:
        """Every output (in declaration order) from the current state and inputs, at once.
        The base class calls it once per change and caches the values; subclasses that
        only define :meth:`output` get it name by name."""
        if type(self).output is FtcSlave.output:
            raise NotImplementedError(f"{type(self).__name__} defines neither "
                                      "compute_outputs nor output")
        return tuple(self.output(name) for name in self._output_names)

    def output(self, name: str) -> float:
        """Value of output ``name`` from the current state and inputs."""
        return self.compute_outputs()[self._output_index[name]]

    def _advance(self, t: float, h: float) -> None:
        """Advance the numerical core from t to t + h."""
        raise NotImplementedError

    # -- checks and logging -----------------------------------------------------------
    def _fail(self, message: str) -> None:
        """Log an error; the next do_step returns fmi2Discard."""
        self._error = message
        self._values = None
        self.log(message, Fmi2Status.error)

    def _reject(self, message: str) -> None:
        """Log an error that makes the current FMI call return fmi2Error (through the
        loader, see :data:`CALL_ERROR`); the instance is left as it was."""
        self.log(message, Fmi2Status.error, CALL_ERROR)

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

    # -- FMU state (fmi2Get/SetFMUstate, fmi2(De)SerializeFMUstate) -------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        """Every parameter and input, the time, a pending error and the core's hidden
        states (integrators, filters, observer, adaptive law), as plain JSON-able data,
        copied (plain list copies, no JSON round trip): later steps cannot alter it.
        Serialization (pythonfmu's ``_fmu_state_to_bytes``) is still JSON."""
        core = getattr(self, "core", None)
        state = {
            "variables": {v.name: getattr(self, v.name) for v in self.VARIABLES
                          if v.causality != "output"},
            "time": self.time,
            "error": self._error,
            "core": core.get_state() if hasattr(core, "get_state") else None,
        }
        return state  # copies: the core returns fresh lists, the variables are scalars

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        """fmi2DeSerializeFMUstate. It must never raise: a Python exception here makes
        pythonfmu release the instance's Python objects (a lost instance). Anything but a
        state of our shape becomes ``{"__malformed__": reason}``, which the loader turns
        into fmi2Error (and :meth:`_set_fmu_state` rejects)."""
        try:
            parsed = json.loads(bytes(state).decode("utf-8"))
            _check_state(parsed)
            return parsed
        except Exception as e:
            return {"__malformed__": f"malformed FMU state ({len(state)} bytes), not one "
                                     f"serialized by this FMU: {e}"}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            if isinstance(state, dict) and "__malformed__" in state:
                raise ValueError(state["__malformed__"])
            _check_state(state)
            unknown = sorted(set(state["variables"]) - set(self._by_name))
            if unknown:
                raise ValueError(f"the state has unknown variables {unknown}: it belongs "
                                 "to another FMU")
        except ValueError as e:
            self._reject(f"fmi2SetFMUstate: {e}")
            return
        self._values = None
        try:
            for name, value in state["variables"].items():
                setattr(self, name, value)
            self.time = float(state["time"])
            self._error = state["error"]
            if state["core"] is not None:
                self.core.set_state(state["core"])
        except Exception as e:  # never let an exception become fmi2Fatal
            # partly restored: a persistent error, and this call fails
            self._fail(f"cannot restore FMU state: {type(e).__name__}: {e}")
            self._reject("fmi2SetFMUstate failed: the instance must be reset or given a "
                         "valid state")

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


# The code of FtcSlave's plain input setter: an input whose setter has it is set by the
# fast path of set_real (one dict update) instead.
_PLAIN_SETTER = FtcSlave._make_setter(None, "").__code__
