"""fmpy-based co-simulation master for the semiactive-ftc FMUs.

Package API: a system of FMU instances and connections, run with a fixed-step
(``simulate``) or variable-step (``simulate_adaptive``) master::

    from master import Connection, Instance, System, simulate
    system = System("bump", [Instance("plant", fmus / "QuarterCar.fmu"), ...],
                    [Connection("road.zr", "plant.zr"), ...])
    result = simulate(system, stop_time=6.0, step=1e-3)  # result["plant.zs"]

A failure raises :class:`MasterError` (one line, the partial result in ``.result``).

Sub-packages by role, each importing only those listed before it:

* ``engine``: the co-simulation engine (systems, FMU instances, fixed and variable step
  coupling, stepping order, result files);
* ``scenarios``: the paper's scenarios as systems of FMU instances;
* ``interop``: file formats and other hosts (SSP 1.0, libcosim, Ecos, FMI cross-check);
* ``sweep``: sweeps of scenarios' parameters on Dask;
* ``app``: the command line and what it draws (figures, convergence study).
"""

from fmus.errors import MasterError

from .engine.adaptive import simulate_adaptive
from .engine.cosim import SCHEMES, simulate
from .engine.results import Result, read_csv
from .engine.system import Connection, Instance, System

__all__ = ["SCHEMES", "Connection", "Instance", "MasterError", "Result", "System", "read_csv",
           "simulate", "simulate_adaptive"]
