"""semiactive-ftc FMUs: numerical cores, pythonfmu classes, the build and the run metrics."""

from pathlib import Path as _Path

# where `semiactive-ftc build` puts the FMUs (here, so that reading it imports nothing else)
DEFAULT_OUT = _Path(__file__).resolve().parent.parent / "build" / "fmus"
