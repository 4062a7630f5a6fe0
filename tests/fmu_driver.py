"""Drive one built FMU step by step through fmpy, for the per-FMU unit tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from master.engine.slave import Slave


class Driver:
    """Instantiate, initialise with start values, then step/set/get by variable name."""

    def __init__(self, fmu: Path, start_values: dict | None = None, name: str = "dut",
                 start_time: float = 0.0):
        self.log: list[tuple[str, int, str]] = []
        self.slave = Slave(name, fmu, lambda inst, status, msg: self.log.append(
            (inst, status, msg)))
        self.fmu = self.slave.fmu
        self.t = start_time
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.slave.initialized = True
        for k, v in (start_values or {}).items():  # raw: the FMU's own checks are tested
            self.slave.set_value(k, v, check_range=False)
        self.fmu.exitInitializationMode()

    def vr(self, names) -> list[int]:
        return [self.slave.variable(n).valueReference for n in names]

    def set(self, **values: float) -> None:
        self.fmu.setReal(self.vr(values), [float(v) for v in values.values()])

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal(self.vr(names))

    def step(self, h: float) -> None:
        self.fmu.doStep(self.t, h)
        self.t += h

    def refused_step(self, h: float) -> list[tuple[int, str]]:
        """A doStep the FMU must refuse with fmi2Discard (a clear, non-fatal error, never
        fmi2Fatal); the (status, message) pairs it logged."""
        with pytest.raises(FMICallException) as e:
            self.step(h)
        assert e.value.status == 2, e.value.status  # fmi2Discard
        return [(status, m) for _, status, m in self.log]

    def close(self) -> None:
        self.slave.free()

    def __enter__(self) -> Driver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
