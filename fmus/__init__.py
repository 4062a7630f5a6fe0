"""semiactive-ftc FMUs: numerical cores, pythonfmu classes and the build."""

from pathlib import Path as _Path

# where `semiactive-ftc build` puts the FMUs (here, so that reading it imports nothing else)
DEFAULT_OUT = _Path(__file__).resolve().parent.parent / "build" / "fmus"
# where `semiactive-ftc build --portable` puts the FMUs that carry their Python runtime
DEFAULT_PORTABLE_OUT = DEFAULT_OUT.with_name("fmus-portable")
