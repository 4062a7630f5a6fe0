"""fmpy-based co-simulation master for the semiactive-ftc FMUs."""
