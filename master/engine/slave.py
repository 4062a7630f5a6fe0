"""One FMU instance loaded with fmpy, with logging routed to the master."""

from __future__ import annotations

import atexit
import math
import re
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    defaultCallbacks,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from fmus.errors import MasterError

from . import values

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

LogSink = Callable[[str, int, str], None]  # (instance, status, message)


# One extracted folder per FMU file (path, size, mtime) for the life of the process.
# pythonfmu's shared libraries are never unloaded (fmi2FreeInstance + dlclose keep them
# mapped), so every fresh extraction would map another copy: about 290 KiB per
# instantiate/free cycle (benchmarks/bench_lifecycle.py). The same folder makes the
# loader reuse the library that is already mapped.
_EXTRACTED: dict[tuple[str, int, int], str] = {}


def _extracted(path: Path) -> str:
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    folder = _EXTRACTED.get(key)
    if folder is None or not Path(folder, "modelDescription.xml").is_file():
        folder = extract(str(path))
        _EXTRACTED[key] = folder
    return folder


@atexit.register
def _remove_extracted() -> None:
    for folder in _EXTRACTED.values():
        shutil.rmtree(folder, ignore_errors=True)
    _EXTRACTED.clear()


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where it is safe (between steps, or outside FMU code)."""


def stderr_sink(min_status: int = 1) -> LogSink:
    """Print FMU log lines of at least ``min_status`` to stderr, prefixed by instance."""
    def sink(instance: str, status: int, message: str) -> None:
        if status >= min_status:
            print(f"[{instance}] {STATUS.get(status, status)}: {message}", file=sys.stderr)
    return sink


class Slave:
    """An instantiated co-simulation FMU (FMI 2.0) named after its system instance."""

    def __init__(self, name: str, fmu: Path, sink: LogSink):
        self.name = name
        self.sink = sink
        self.messages: list[tuple[int, str]] = []
        self.unzipdir: str | None = None
        self.fmu: FMU2Slave | None = None
        self.initialized = False
        path = Path(fmu)
        if not path.is_file():
            raise MasterError(f"instance {name!r}: FMU file {str(path)!r} does not exist")
        try:
            md = read_model_description(str(path))
        except Exception as e:
            raise MasterError(f"instance {name!r}: {str(path)!r} is not a readable FMU "
                              f"({type(e).__name__}: {e})") from None
        if md.fmiVersion != "2.0" or md.coSimulation is None:
            raise MasterError(f"instance {name!r}: {path.name} is not an FMI 2.0 "
                              f"co-simulation FMU (fmiVersion {md.fmiVersion})")
        ident = md.coSimulation.modelIdentifier or ""
        if not _IDENTIFIER.match(ident):
            # it names the shared library binaries/<platform>/<modelIdentifier>.so
            raise MasterError(f"instance {name!r}: {path.name}: modelIdentifier {ident!r} is "
                              "not a C identifier (FMI 2.0); refused, it names the library "
                              "that would be loaded")
        self.md = md
        self.path = path
        self.variables = {v.name: v for v in md.modelVariables}
        try:
            self.unzipdir = _extracted(path)
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                                 modelIdentifier=md.coSimulation.modelIdentifier,
                                 instanceName=name)
            self._callbacks = fmi2CallbackFunctions()
            self._logger = fmi2CallbackLoggerTYPE(self._log)
            self._callbacks.logger = self._logger
            self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
            self._callbacks.freeMemory = defaultCallbacks.freeMemory
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as e:
            detail = self.last_error()
            self.free()
            raise MasterError(f"instance {name!r}: cannot instantiate {path.name}: {e}"
                              + (f" ({detail})" if detail else "")) from None

    @property
    def valid_step(self) -> tuple[float, float] | None:
        """The communication steps [s] the FMU declares its results validated for
        (``VendorAnnotations/Tool[@name='semiactive-ftc']/ValidStepSize``), or None."""
        import xml.etree.ElementTree as ET

        try:
            root = ET.parse(Path(self.unzipdir) / "modelDescription.xml").getroot()
            el = root.find("VendorAnnotations/Tool[@name='semiactive-ftc']/ValidStepSize")
            return None if el is None else (float(el.get("min")), float(el.get("max")))
        except (OSError, ET.ParseError, TypeError, ValueError):
            return None

    def _log(self, env, instance_name, status, category, message) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append((status, text))
        self.sink(self.name, status, text)

    def last_error(self) -> str:
        """The most recent log message with status Discard or worse, or ''."""
        for status, text in reversed(self.messages):
            if status >= 2:
                return text
        return ""

    def variable(self, name: str, causality: set[str] | None = None):
        """The ScalarVariable ``name``; a clear error if unknown or of the wrong causality."""
        v = self.variables.get(name)
        if v is None:
            raise MasterError(f"instance {self.name!r} has no variable {name!r}; "
                              f"known: {sorted(self.variables)}")
        if causality is not None and v.causality not in causality:
            raise MasterError(f"{self.name}.{name} has causality {v.causality!r}, "
                              f"expected {' or '.join(sorted(causality))}")
        return v

    def set_value(self, name: str, value: float | int | bool | str,
                  check_range: bool = True) -> None:
        """Set a parameter or input start value, checked against the variable's FMI type
        (:func:`master.engine.values.coerce`) and, unless ``check_range`` is False (tests
        of the FMU's own checks), its declared min/max."""
        v = self.variable(name, {"parameter", "input"})
        try:
            x = values.coerce(value, v.type) if check_range else value
        except ValueError as e:
            raise MasterError(f"{self.name}.{name} ({v.type}): {e}") from None
        if check_range and v.type in ("Real", "Integer"):
            lo = float(v.min) if v.min is not None else -math.inf
            hi = float(v.max) if v.max is not None else math.inf
            if not lo <= x <= hi:
                raise MasterError(f"{self.name}.{name} = {value!r} is outside its declared "
                                  f"range [{v.min if v.min is not None else '-inf'}, "
                                  f"{v.max if v.max is not None else 'inf'}]"
                                  + (f" {v.unit}" if v.unit else ""))
        if v.type == "Real":
            self.fmu.setReal([v.valueReference], [x])
        elif v.type == "Boolean":
            self.fmu.setBoolean([v.valueReference], [x])
        elif v.type == "Integer":
            self.fmu.setInteger([v.valueReference], [x])
        else:
            raise MasterError(f"{self.name}.{name}: type {v.type} is not supported")

    def free(self) -> None:
        """Terminate (if initialized) and free the instance; the extracted folder is
        shared by every instance of this FMU file and removed at exit."""
        try:
            if self.fmu is not None and self.fmu.component is not None:
                if self.initialized:
                    try:
                        self.fmu.terminate()
                    except Exception:
                        pass  # already reported through the logger
                self.fmu.freeInstance()  # also unloads the shared library
                self.fmu.component = None
            elif self.fmu is not None:
                self.fmu.freeLibrary()
        finally:
            self.fmu = None
            self.unzipdir = None


class SlavePool:
    """Instances kept between the runs of one command and reused with fmi2Reset.

    A run takes an idle instance of the same FMU file and instance name (reset, with the
    run's log sink) or instantiates a new one, and gives it back terminated. fmi2Reset
    costs 0-2 KiB per run against about 6 KiB for a new instance
    (benchmarks/bench_lifecycle.py); an instance whose terminate or reset fails is freed.
    """

    def __init__(self) -> None:
        self._idle: dict[tuple[str, str, int], list[Slave]] = {}

    @staticmethod
    def _key(name: str, fmu: Path) -> tuple[str, str, int]:
        path = Path(fmu)
        return name, str(path.resolve()), path.stat().st_mtime_ns if path.is_file() else 0

    def acquire(self, name: str, fmu: Path, sink: LogSink) -> Slave:
        idle = self._idle.get(self._key(name, fmu), [])
        while idle:
            slave = idle.pop()
            slave.sink = sink
            slave.messages.clear()
            try:
                slave.fmu.reset()
                return slave
            except Exception:
                slave.free()
        return Slave(name, fmu, sink)

    def release(self, slave: Slave) -> None:
        if slave.fmu is None or slave.fmu.component is None:
            return
        if slave.initialized:
            try:
                slave.fmu.terminate()
            except Exception:
                slave.free()
                return
            slave.initialized = False
        self._idle.setdefault(self._key(slave.name, slave.path), []).append(slave)

    def close(self) -> None:
        """Free every idle instance."""
        for slaves in self._idle.values():
            for slave in slaves:
                slave.free()
        self._idle.clear()

    def __enter__(self) -> SlavePool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
