"""Drive one built FMU step by step through fmpy, for the per-FMU unit tests."""

from __future__ import annotations

from pathlib import Path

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

    def close(self) -> None:
        self.slave.free()

    def __enter__(self) -> Driver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
