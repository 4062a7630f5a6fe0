"""pythonfmu classes: thin FMI wrappers around the cores in ``fmus.core``."""
