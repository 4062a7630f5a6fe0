"""semiactive-ftc FMUs: numerical cores, pythonfmu classes, the build and the run metrics.

Package API::

    from fmus import DEFAULT_OUT, build_all
    build_all(DEFAULT_OUT)  # the eight FMUs into build/fmus/, stale ones only

``fmus.errors`` holds the exceptions of every package (one hierarchy), ``fmus.metrics``
the run metrics and tables, ``fmus.core`` the numerical cores the FMUs wrap.
"""

from pathlib import Path as _Path

# where `semiactive-ftc build` puts the FMUs (here, so that reading it imports nothing else)
DEFAULT_OUT = _Path(__file__).resolve().parent.parent / "build" / "fmus"
# where `semiactive-ftc build --portable` puts the FMUs that carry their Python runtime
DEFAULT_PORTABLE_OUT = DEFAULT_OUT.with_name("fmus-portable")

__all__ = ["DEFAULT_OUT", "DEFAULT_PORTABLE_OUT", "build_all"]


def __getattr__(name: str):
    # the build machinery (pythonfmu, every slave class) is imported only when asked for:
    # running or reading FMUs needs none of it
    if name == "build_all":
        from .build import build_all

        return build_all
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
