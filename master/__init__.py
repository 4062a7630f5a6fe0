"""fmpy-based co-simulation master for the semiactive-ftc FMUs.

Sub-packages by role, each importing only those listed before it:

* ``engine``: the co-simulation engine (systems, FMU instances, fixed and variable step
  coupling, stepping order, result files);
* ``scenarios``: the paper's scenarios as systems of FMU instances;
* ``interop``: file formats and other hosts (SSP 1.0, libcosim, Ecos, FMI cross-check);
* ``app``: the command line and what it draws (figures, convergence study).
"""
