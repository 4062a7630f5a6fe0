"""Pure numerical cores of the semiactive-ftc FMUs (no FMI, no I/O).

Only relative imports inside this package: the FMU build bundles it into each FMU
under a unique module name.
"""
