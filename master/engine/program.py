"""The step program: a fixed-step run's exchange, traced once, replayed as straight code.

In a fixed-step run every communication step makes the same FMI calls in the same order:
each instance steps once, and what the lean exchange of :mod:`master.engine.cosim` reads
and sets again depends only on which instances changed since, which is the same from one
step to the next. So the master runs the first steps with that exchange while it records
every call it makes (:class:`Trace`); when two consecutive steps made the same calls, those
calls (reads into the output buffer, copies into the input buffer, sets, steps, the
driven signals, the recorded row) are written out once as a Python function without
loops, version counters or method calls (:func:`compile_step`), which runs every further
step. The same calls with the same arguments in the same order: the results are
bit-identical (tests/test_algorithms.py), and a call that fails raises as the exchange
would (``FMICallException`` naming the function, tagged with the instance).

Function calls go to the FMU library through prototypes made once; for FMUs whose code is
Python in this process (pythonfmu: ``resources/slavemodule.txt``) the prototypes keep the
GIL (``PYFUNCTYPE``), which the FMU would take again at once, instead of releasing it.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

_FMPY_DO_STEP = FMU2Slave.doStep  # tests replace it to observe or alter the steps

_GET_SET = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
_DO_STEP = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]


class Functions:
    """fmi2GetReal / fmi2SetReal / fmi2DoStep of one instance as ctypes prototypes."""

    def __init__(self, fmu: FMU2Slave, unzipdir: str | None):
        python = unzipdir is not None and (Path(unzipdir) / "resources"
                                           / "slavemodule.txt").is_file()
        kind = ctypes.PYFUNCTYPE if python else ctypes.CFUNCTYPE
        dll = fmu.dll
        self.keeps_gil = python

        def proto(name: str, args: list):
            address = ctypes.cast(getattr(dll, name), ctypes.c_void_p).value
            return kind(ctypes.c_int, *args)(address)

        self.get = proto("fmi2GetReal", _GET_SET)
        self.set = proto("fmi2SetReal", _GET_SET)
        self._step = proto("fmi2DoStep", _DO_STEP)
        self.component = fmu.component
        self.fmu = fmu

    def do_step(self):
        """The function a step calls: fmpy's ``doStep`` if it was replaced (a test
        observing the steps), else the library's fmi2DoStep (status checked by the
        caller)."""
        if FMU2Slave.doStep is not _FMPY_DO_STEP:
            return None
        return self._step


class Trace:
    """The FMI calls and buffer copies of one communication step, in order; each op a
    tuple whose first item is its kind (see :func:`compile_step`)."""

    def __init__(self) -> None:
        self.ops: list[tuple] = []

    def add(self, *op) -> None:
        self.ops.append(op)

    def key(self) -> list[tuple]:
        """What two steps must share to be the same program (ports and buffers by
        identity, values by content)."""
        return [tuple(id(x) if not isinstance(x, (int, float, str)) else x for x in op)
                for op in self.ops]


def compile_step(ops: list[tuple], raise_error, name: str = "step"):
    """A function ``f(t, h, t_next)`` making the calls of ``ops``:

    * ``("get", port, vrs, n, buf)``: fmi2GetReal of ``n`` values into ``buf``;
    * ``("copy", dst, i, src, j)``: ``dst[i] = src[j]`` (input buffer from output buffer);
    * ``("set", port, vrs, n, buf)``: fmi2SetReal of ``n`` values from ``buf``;
    * ``("step", port)``: fmi2DoStep(t, h);
    * ``("drive", values, k, f)``: ``values[k] = float(f(t_next))`` (a driven input);
    * ``("record",)``: ``record(t_next)`` (the recorder's row from the output buffer).

    ``raise_error(op, status)`` raises for a failed call (status > fmi2Warning)."""
    env: dict = {"_fail": raise_error}
    lines = [f"def {name}(t, h, t_next):"]
    for i, op in enumerate(ops):
        kind = op[0]
        if kind in ("get", "set"):
            port, vrs, n, buf = op[1:]
            fn = port.functions.get if kind == "get" else port.functions.set
            env.update({f"f{i}": fn, f"c{i}": port.functions.component, f"v{i}": vrs,
                        f"n{i}": n, f"b{i}": buf, f"o{i}": op})
            lines.append(f"    s = f{i}(c{i}, v{i}, n{i}, b{i})")
            lines.append(f"    if s > 1: _fail(o{i}, s)")
        elif kind == "copy":
            dst, di, src, si = op[1:]
            env.setdefault(f"d{id(dst)}", dst)
            env.setdefault(f"d{id(src)}", src)
            lines.append(f"    d{id(dst)}[{di}] = d{id(src)}[{si}]")
        elif kind == "step":
            port = op[1]
            env[f"o{i}"] = op
            fn = port.functions.do_step()
            if fn is None:  # fmpy's doStep, replaced by a test: it raises itself
                env[f"m{i}"] = port.fmu.doStep
                lines.append(f"    m{i}(t, h)")
            else:
                env.update({f"f{i}": fn, f"c{i}": port.functions.component})
                lines.append(f"    s = f{i}(c{i}, t, h, 1)")
                lines.append(f"    if s > 1: _fail(o{i}, s)")
        elif kind == "drive":
            values, k, f = op[1:]
            env.setdefault(f"d{id(values)}", values)
            env[f"g{i}"] = f
            lines.append(f"    d{id(values)}[{k}] = float(g{i}(t_next))")
        elif kind == "record":
            env["record"] = op[1]
            lines.append("    record(t_next)")
        else:
            raise ValueError(f"unknown op {kind!r}")
    if len(lines) == 1:
        lines.append("    pass")
    exec(compile("\n".join(lines), f"<step program {name}>", "exec"), env)  # noqa: S102
    return env[name]


def fmi_error(op: tuple, status: int):
    """The exception a failed call of ``op`` raises (as fmpy and the exchange do)."""
    function = {"get": "fmi2GetReal", "set": "fmi2SetReal", "step": "fmi2DoStep"}[op[0]]
    e = FMICallException(function=function, status=status)
    e.instance = op[1].name
    raise e
