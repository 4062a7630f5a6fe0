"""An FMU's variables, declared once, and its Real access.

Each FMU class declares its interface as a tuple of :class:`Var` (name, causality, unit,
description, start, range, direct dependencies). The same declaration registers the
pythonfmu variables at run time (:class:`RealVariables`) and completes
modelDescription.xml at build time (units, ranges, ModelStructure), so the two cannot
drift apart.

Outputs are computed all at once (``compute_outputs``) and cached until the next change
(a step, a set, a restored state, an error); inputs are plain instance attributes. The
loader's fast path (fast_path.py) serves fmi2GetReal / fmi2SetReal from the same cache
and attributes, so :meth:`RealVariables.get_real` and :meth:`RealVariables.set_real` are
final: a class that needs a call after some inputs are set declares it (:class:`SetHook`).
"""

from __future__ import annotations

import math
import operator
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from .reporting import Reporting


@dataclass(frozen=True)
class Var:
    """One FMU variable: what registers it, modelDescription.xml and its documentation say."""

    name: str
    causality: str  # "parameter", "input" or "output"
    unit: str  # SI unit, "1" when dimensionless, "" for Booleans
    description: str
    start: float | bool | None = None
    min: float | None = None
    max: float | None = None
    type: str = "Real"  # "Real", "Integer" or "Boolean"
    depends: tuple[str, ...] = ()  # outputs: inputs/parameters with direct feed-through


@dataclass(frozen=True)
class SetHook:
    """The slave's method ``method`` (no arguments), called after every fmi2SetReal that
    sets one of the Real ``inputs``, on pythonfmu's path and the loader's fast path."""

    inputs: tuple[str, ...]
    method: str


_CAUSALITY = {
    "parameter": Fmi2Causality.parameter,
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
}
_TYPES = {"Real": Real, "Boolean": Boolean, "Integer": Integer}
FINAL = ("get_real", "set_real")  # served by the loader without calling them


def variability(v: Var) -> Fmi2Variability:
    """Parameters are fixed, Real inputs and outputs continuous, the others discrete."""
    if v.causality == "parameter":
        return Fmi2Variability.fixed
    return Fmi2Variability.continuous if v.type == "Real" else Fmi2Variability.discrete


class RealVariables(Reporting):
    """Registration of the declared variables, the output cache and fmi2Get/SetReal."""

    VARIABLES: ClassVar[tuple[Var, ...]] = ()
    ON_SET: ClassVar[SetHook | None] = None
    vars: dict[int, Any]  # pythonfmu's registered variables by value reference
    register_variable: Callable[..., None]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for name in FINAL:
            if name in vars(cls):
                raise TypeError(f"{cls.__name__} defines {name}: the FMU's loader serves "
                                "that call without it (declare ON_SET = SetHook(...) for "
                                "a call after some inputs are set)")
        hook = cls.ON_SET
        if hook is not None:
            real_inputs = {v.name for v in cls.VARIABLES
                           if v.causality == "input" and v.type == "Real"}
            unknown = sorted(set(hook.inputs) - real_inputs)
            if unknown:
                raise TypeError(f"{cls.__name__}.ON_SET: {unknown} are not Real inputs of "
                                f"{cls.__name__} (those are {sorted(real_inputs)})")
            if not callable(getattr(cls, hook.method, None)):
                raise TypeError(f"{cls.__name__}.ON_SET: {cls.__name__} has no method "
                                f"{hook.method!r}")

    def _register_variables(self, starts: dict[str, float | bool]) -> None:
        """Register every declared variable with pythonfmu (inputs and parameters as
        attributes holding ``starts`` or the declared start) and build the tables of
        Real access, the output cache and the input checks."""
        for v in self.VARIABLES:
            if v.causality == "output":
                getter, setter = self._output_getter(v.name), self._output_setter(v.name)
            else:
                setattr(self, v.name, starts.get(v.name, v.start))
                getter = self._getter(v.name)
                setter = (self._parameter_setter(v.name) if v.causality == "parameter"
                          else self._setter(v.name))
            self.register_variable(_TYPES[v.type](
                v.name, causality=_CAUSALITY[v.causality], variability=variability(v),
                description=v.description, getter=getter, setter=setter))
        # Fast Real access by value reference: dicts of the declared Real variables only,
        # so any other number (pythonfmu passes 4294967286 as -10) misses and takes the
        # checked slow path; no isinstance per value.
        reals = {vr: var for vr, var in self.vars.items() if isinstance(var, Real)}
        self._real_getters = {vr: var.getter for vr, var in reals.items()}
        self._real_setters = {vr: var.setter for vr, var in reals.items()}
        vr_of = {var.name: vr for vr, var in self.vars.items()}
        self._output_names = tuple(v.name for v in self.VARIABLES if v.causality == "output")
        self._output_index = {name: i for i, name in enumerate(self._output_names)}
        self._output_vrs = tuple(vr_of[n] for n in self._output_names)
        self._values = None
        self._pickers: dict[tuple[int, ...], Any] = {}
        self._real_inputs = tuple(v for v in self.VARIABLES
                                  if v.causality == "input" and v.type == "Real")
        # Real inputs are set in one dict update; each one's allowed closed range (None ->
        # the largest finite double, so that one comparison also rejects NaN and +-inf).
        self._plain_inputs = {vr_of[v.name]: v.name for v in self._real_inputs}
        big = sys.float_info.max
        self._input_bounds = tuple(
            (v.name, -big if v.min is None else float(v.min), big if v.max is None
             else float(v.max)) for v in self._real_inputs)
        hook = self.ON_SET
        self._on_set = None if hook is None else getattr(self, hook.method)
        self._on_set_vrs = frozenset(() if hook is None else (vr_of[n] for n in hook.inputs))

    def _getter(self, name: str) -> Callable[[], Any]:
        return lambda: getattr(self, name)

    def _setter(self, name: str) -> Callable[[Any], None]:
        def setter(value: Any) -> None:
            setattr(self, name, value)
        return setter

    def _parameter_setter(self, name: str) -> Callable[[Any], None]:
        """Parameters are fixed (modelDescription.xml): set before
        fmi2ExitInitializationMode, or after fmi2Reset; later the core is built and a new
        value would be reported but not used."""
        def setter(value: Any) -> None:
            if self.__dict__.get("_phase") in ("stepping", "terminated"):
                self._reject(f"parameter {name} is fixed: it can be set only before "
                             f"fmi2ExitInitializationMode (or after fmi2Reset); {value!r} "
                             "ignored")
                return
            setattr(self, name, value)
        return setter

    def _output_getter(self, name: str) -> Callable[[], float]:
        # After a persistent error (invalid parameters, failed initialization or state
        # restore) there is no valid configuration to report: NaN, so that a host which
        # ignores fmi2Discard (Ecos does) shows the failure instead of a car at rest.
        # A step discarded for a bad input keeps the outputs at t, as FMI 2.0 asks.
        return lambda: math.nan if self._error is not None else self.output(name)

    def _output_setter(self, name: str) -> Callable[[Any], None]:
        def setter(value: Any) -> None:
            self._reject(f"{name} is an output and cannot be set (tried {value!r})")
        return setter

    # -- the outputs, computed at once ---------------------------------------------------
    def compute_outputs(self) -> tuple[float, ...]:
        """Every output (in declaration order) from the current state and inputs, at once;
        called once per change, the values are cached."""
        raise NotImplementedError(f"{type(self).__name__} does not define compute_outputs")

    def output(self, name: str) -> float:
        """Value of output ``name`` from the current state and inputs."""
        return self.compute_outputs()[self._output_index[name]]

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

    def _picker(self, vrs: tuple[int, ...]) -> Callable[[tuple], list[float]] | None:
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

    # -- fmi2GetReal / fmi2SetReal ---------------------------------------------------------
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
            bad = self._bad_reals("fmi2GetReal", vrs)  # one message for all of them
            return [math.nan if vr in bad else self._get_real_one(vr) for vr in vrs]

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._values = None
        try:  # inputs only: one dict update (of all of them, or none: built first)
            self.__dict__.update(dict(zip(map(self._plain_inputs.__getitem__, vrs), values)))
        except KeyError:
            if self._bad_reals("fmi2SetReal", vrs):
                return  # nothing set unless every reference is a Real (as for the others)
            setters = self._real_setters
            try:
                for vr, value in zip(vrs, values):
                    setters[vr](value)
            except Exception:
                for vr, value in zip(vrs, values):
                    self._set_real_one(vr, value)
        if self._on_set is not None and not self._on_set_vrs.isdisjoint(vrs):
            self._on_set()

    def _bad_reals(self, function: str, vrs: list[int]) -> set:
        """The references of ``vrs`` that are no declared Real, rejected in one message
        naming the first three (a call with ten million of them is one log line, not ten
        million)."""
        known = self._real_setters
        bad = [vr for vr in vrs if vr not in known]
        if bad:
            named = "; ".join(self._describe_vr(vr, "Real") for vr in bad[:3])
            more = (f" (and {len(bad) - 3} more of the {len(vrs)} value references)"
                    if len(bad) > 3 else "")
            self._reject(f"{function}: {named}{more}")
        return set(bad)

    def _real_var(self, vr: int, function: str) -> Real | None:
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

    def _set_real_one(self, vr: int, value: float) -> None:
        var = self._real_var(vr, "fmi2SetReal")
        if var is None:
            return
        try:
            var.setter(value)
        except Exception as e:
            self._fail(f"cannot set {var.name} = {value!r}: {type(e).__name__}: {e}")

