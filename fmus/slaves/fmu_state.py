"""FMU state: fmi2GetFMUstate / fmi2SetFMUstate and fmi2(De)SerializeFMUstate.

A state is every parameter and input, the time, a pending error and the core's hidden
states (integrators, filters, observer, adaptive law) as plain JSON-able data; pythonfmu
serialises it as JSON (``_fmu_state_to_bytes``). Restoring checks its shape and every
parameter against its declared range before anything is changed. A state may come from
another instance of the FMU (a serialized state is meant to be): when its parameters
differ from the instance's, the core is built again from them (``_configure``, which
checks them) before its hidden states are restored, so the instance computes with the
parameters it reports; invalid ones leave the instance as it was.
"""

from __future__ import annotations

import json
import math
from typing import Any, ClassVar, Protocol

from .reporting import Reporting
from .variables import Var

_STATE_KEYS = frozenset({"variables", "time", "error", "core"})


class StatefulCore(Protocol):
    """A numerical core whose hidden states a slave saves and restores."""

    def get_state(self) -> dict | list: ...

    def set_state(self, state: Any) -> None: ...


def check_state(state: Any) -> None:
    """Raise ValueError unless ``state`` has the shape :meth:`FmuState._get_fmu_state`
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


def parameter_problems(variables: tuple[Var, ...], values: dict) -> list[str]:
    """The parameters of ``values`` outside their declared type or range, one message
    each."""
    out = []
    for v in variables:
        if v.causality != "parameter" or v.name not in values:
            continue
        x = values[v.name]
        if v.type == "Real" and (isinstance(x, bool) or not math.isfinite(x)):
            out.append(f"parameter {v.name} = {x!r} is not allowed: must be a finite number")
        elif v.type != "Real" and not isinstance(x, bool) and x != int(x):
            out.append(f"parameter {v.name} = {x!r} is not allowed: must be an integer")
        elif (v.min is not None and x < v.min) or (v.max is not None and x > v.max):
            out.append(f"parameter {v.name} = {x!r} is outside the allowed range "
                       f"[{v.min if v.min is not None else '-inf'}, "
                       f"{v.max if v.max is not None else 'inf'}] {v.unit}".rstrip())
    return out


class FmuState(Reporting):
    """The slave's state as plain data (module docstring)."""

    VARIABLES: ClassVar[tuple[Var, ...]] = ()
    core: StatefulCore | None = None  # the numerical core, built by _configure (or none)
    time: float

    def _configure(self) -> None:  # the slave's: the core from the parameters
        raise NotImplementedError

    def _get_fmu_state(self) -> dict[str, Any]:
        """The state, copied (plain list copies, no JSON round trip): later steps cannot
        alter it."""
        return {
            "variables": {v.name: getattr(self, v.name) for v in self.VARIABLES
                          if v.causality != "output"},
            "time": self.time,
            "error": self._error,
            "core": None if self.core is None else self.core.get_state(),
        }  # copies: the core returns fresh lists, the variables are scalars

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        """fmi2DeSerializeFMUstate. It must never raise: a Python exception here makes
        pythonfmu release the instance's Python objects (a lost instance). Anything but a
        state of our shape becomes ``{"__malformed__": reason}``, which the loader turns
        into fmi2Error (and :meth:`_set_fmu_state` rejects)."""
        try:
            parsed = json.loads(bytes(state).decode("utf-8"))
            check_state(parsed)
            return parsed
        except Exception as e:
            return {"__malformed__": f"malformed FMU state ({len(state)} bytes), not one "
                                     f"serialized by this FMU: {e}"}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            if isinstance(state, dict) and "__malformed__" in state:
                raise ValueError(state["__malformed__"])
            check_state(state)
            declared = {v.name for v in self.VARIABLES}
            unknown = sorted(set(state["variables"]) - declared)
            if unknown:
                raise ValueError(f"the state has unknown variables {unknown}: it belongs "
                                 "to another FMU")
            problems = parameter_problems(self.VARIABLES, state["variables"])
            if problems:
                raise ValueError(f"the state's {'; '.join(problems)}")
        except ValueError as e:
            self._reject(f"fmi2SetFMUstate: {e}")
            return
        self._values = None
        params = [v.name for v in self.VARIABLES if v.causality == "parameter"
                  and v.name in state["variables"]]
        if any(state["variables"][n] != getattr(self, n) for n in params):
            if not self._reconfigure(state["variables"], params):
                return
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

    def _reconfigure(self, values: dict, params: list[str]) -> bool:
        """The core built from the parameters of ``values`` (a state of another instance);
        False, with the instance as it was and the call rejected, if they are invalid."""
        before = {n: getattr(self, n) for n in params}
        core = self.core
        try:
            for n in params:
                setattr(self, n, values[n])
            self._configure()
            return True
        except Exception as e:  # never let an exception become fmi2Fatal
            for n, value in before.items():
                setattr(self, n, value)
            try:
                self._configure()  # what else it derives from the parameters, as before
            except Exception:
                pass
            self.core = core  # with its hidden states
            self._reject(f"fmi2SetFMUstate: the state's parameters are invalid for this "
                         f"FMU: {e}")
            return False
