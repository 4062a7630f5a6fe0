"""The co-simulation engine: systems, FMU instances, coupling schemes, result files."""
