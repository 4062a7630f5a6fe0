"""semiactive-ftc FMUs: numerical cores, pythonfmu classes and the build."""
