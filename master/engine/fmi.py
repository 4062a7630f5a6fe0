"""The per-step FMI calls of one instance: ``fmi2GetReal``, ``fmi2SetReal``, ``fmi2DoStep``.

The exchange (:mod:`master.engine.exchange`) calls an instance only through its
:class:`Calls`: by default ctypes prototypes of the FMU library's functions, made once;
for FMUs whose code is Python in this process (pythonfmu: ``resources/slavemodule.txt``)
the prototypes keep the GIL (``PYFUNCTYPE``), which the FMU would take again at once,
instead of releasing it. A caller may give other calls (``calls=`` of the masters): a test
observing or altering the steps (:func:`stepping`), a benchmark timing them or driving the
slave classes in-process.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NoReturn

from fmpy.fmi1 import FMICallException

from .slave import Slave

_GET_SET = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
_DO_STEP = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
FUNCTIONS = {"get": "fmi2GetReal", "set": "fmi2SetReal", "step": "fmi2DoStep"}

Status = int  # fmi2Status: 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal, 5 Pending
StepFunction = Callable[[Slave, float, float], None]  # (slave, t, h): raises on failure


@dataclass(frozen=True)
class Calls:
    """One instance's per-step functions, each taking ``component`` first and returning
    an fmi2Status: ``get(c, vrs, n, values)``, ``set(c, vrs, n, values)`` (ctypes arrays
    of ``n`` value references and doubles) and ``step(c, t, h, no_set_prior)``."""

    component: object
    get: Callable[..., Status]
    set: Callable[..., Status]
    step: Callable[..., Status]

    @classmethod
    def of(cls, slave: Slave) -> Calls:
        """The FMU library's own functions, as ctypes prototypes."""
        unzipdir = slave.unzipdir
        python = unzipdir is not None and (Path(unzipdir) / "resources"
                                           / "slavemodule.txt").is_file()
        kind = ctypes.PYFUNCTYPE if python else ctypes.CFUNCTYPE
        dll = slave.fmu.dll

        def proto(name: str, args: list):
            address = ctypes.cast(getattr(dll, name), ctypes.c_void_p).value
            return kind(ctypes.c_int, *args)(address)

        return cls(slave.fmu.component, proto("fmi2GetReal", _GET_SET),
                   proto("fmi2SetReal", _GET_SET), proto("fmi2DoStep", _DO_STEP))


CallsFactory = Callable[[Slave], Calls]


def stepping(do_step: StepFunction) -> CallsFactory:
    """Calls whose ``fmi2DoStep`` is ``do_step(slave, t, h)`` (e.g. one recording the
    steps, then calling ``slave.fmu.doStep(t, h)``, which raises fmpy's
    :class:`FMICallException` on failure); the others are the library's."""

    def calls(slave: Slave) -> Calls:
        def step(component, t: float, h: float, no_set_prior: int) -> Status:
            try:
                do_step(slave, t, h)
            except FMICallException as e:
                e.instance = slave.name
                raise
            return 0

        return replace(Calls.of(slave), step=step)

    return calls


def fail(kind: str, instance: str, status: Status) -> NoReturn:
    """Raise what a failed call of ``kind`` ("get", "set", "step") raises: fmpy's
    :class:`FMICallException` naming the function, tagged with the instance."""
    e = FMICallException(function=FUNCTIONS[kind], status=status)
    e.instance = instance
    raise e
