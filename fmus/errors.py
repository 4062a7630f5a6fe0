"""The exceptions semiactive-ftc raises on purpose: one hierarchy, in the lowest layer so
that ``fmus``, ``synthesis`` and ``master`` all raise from it.

Every class is also the built-in it is a kind of (a bad spec is a ``ValueError``, an
unwritable output an ``OSError``), so ``except ValueError`` keeps working, and
``except SemiactiveFtcError`` catches all of them: the command line does, and prints the
message, which is one line naming the culprit (variable, allowed range, file)::

    SemiactiveFtcError
    ├── LoaderBuildError (RuntimeError)   the FMUs' C loader could not be compiled
    ├── RuntimeBundleError (RuntimeError) this Python cannot be bundled into portable FMUs
    ├── ElfError (ValueError)             a binary that is not a readable 64-bit ELF file
    ├── SynthesisError (RuntimeError)     a convex problem was not solved to 'optimal'
    ├── OutputError (OSError)             an output that cannot or must not be written
    ├── InputError (OSError)              an input file missing or not what it should be
    ├── UsageError (ValueError)           a command-line argument that cannot be used
    ├── SspError (ValueError)             an SSD/SSP file this master cannot run
    ├── InteropError (RuntimeError)       a third-party host failed
    └── MasterError (RuntimeError)        a co-simulation failure (with the partial result)
        ├── ModeError (ValueError)        a sweep mode or configuration that cannot be built
        ├── OverrideError (ValueError)    a --set assignment that cannot be applied
        └── SpecError (ValueError)        a sweep spec that cannot be run
"""

from __future__ import annotations


class SemiactiveFtcError(Exception):
    """Base of every error semiactive-ftc raises on purpose (a one-line message)."""


class LoaderBuildError(SemiactiveFtcError, RuntimeError):
    """The C loader of the FMUs could not be compiled (no compiler, no Python.h, ...)."""


class RuntimeBundleError(SemiactiveFtcError, RuntimeError):
    """The building Python cannot be bundled into a portable FMU (no shared libpython, a
    library or licence not found, ...)."""


class ElfError(SemiactiveFtcError, ValueError):
    """Not a 64-bit little-endian ELF file, or a malformed one (names the file)."""


class SynthesisError(SemiactiveFtcError, RuntimeError):
    """A convex problem of the synthesis did not return status 'optimal'."""


class OutputError(SemiactiveFtcError, OSError):
    """An output path that cannot be written, one that would overwrite an input, or one
    that another run or sweep is writing right now."""


class UsageError(SemiactiveFtcError, ValueError):
    """A command-line argument that cannot be used (the message names the option)."""


class InputError(SemiactiveFtcError, OSError):
    """An input file that does not exist or cannot be read as what it should be (a result
    CSV, ...); the message names the file."""


class SspError(SemiactiveFtcError, ValueError):
    """An SSD/SSP file that this master cannot run."""


class InteropError(SemiactiveFtcError, RuntimeError):
    """A third-party co-simulation host failed."""


class MasterError(SemiactiveFtcError, RuntimeError):
    """A co-simulation failure, with the partial result when there is one; ``signal`` is
    the signal number when the run was stopped by SIGINT or SIGTERM."""

    def __init__(self, message: str, result=None, signal: int | None = None):
        super().__init__(message)
        self.result = result
        self.signal = signal


class ModeError(MasterError, ValueError):
    """A sweep mode or configuration that cannot be built."""


class OverrideError(MasterError, ValueError):
    """A ``--set`` (or sweep spec) assignment that cannot be applied."""


class SpecError(MasterError, ValueError):
    """A sweep spec that cannot be run (naming the file and the key)."""
