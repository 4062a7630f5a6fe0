"""What produced a result: the Python, the platform and the installed versions of the
project's dependencies, compared with the lock file ``constraints.txt``.

Recorded in the synthesis artifact, in every run's metadata and in every sweep row, so a
figure can be traced to the environment that computed it. ``constraints.txt`` pins every
package (direct and transitive) of one environment; ``scripts/lock.sh`` refreshes it.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import platform
import re
import sys
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK_FILE = ROOT / "constraints.txt"
# the distributions whose versions change what the project computes (pyproject.toml's
# dependencies); the lock file pins these and everything they pull in
RECORDED = ("semiactive-ftc", "numpy", "scipy", "cvxpy", "clarabel", "control", "fmpy",
            "pythonfmu", "dask", "distributed", "pyarrow", "matplotlib")
_PIN = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s;#]+)")


def canonical_name(name: str) -> str:
    """PEP 503 normalised distribution name (``FMPy`` -> ``fmpy``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def read_lock(path: Path = LOCK_FILE) -> dict[str, str]:
    """The exact pins of a constraints file: canonical name -> version."""
    pins = {}
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        if m := _PIN.match(line):
            pins[canonical_name(m.group(1))] = m.group(2)
    return pins


def installed_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def package_version() -> str:
    """This project's installed version (``0+unknown`` when run from an uninstalled tree)."""
    return installed_version("semiactive-ftc") or "0+unknown"


def version_line() -> str:
    """``semiactive-ftc --version``: the version, the Python and whether the environment
    is the lock's."""
    env = environment()
    lock = ("the lock's versions" if env.locked else
            f"{len(env.lock_mismatches)} package(s) differ from constraints.txt"
            if env.lock_sha256 else "no constraints.txt beside the sources")
    return f"semiactive-ftc {package_version()} (Python {env.python}, {env.platform}; {lock})"


@dataclass(frozen=True)
class Environment:
    """The environment of one process, as recorded with its results."""

    python: str
    platform: str
    packages: dict[str, str | None] = field(default_factory=dict)
    lock_sha256: str | None = None  # of constraints.txt beside the sources, if present
    locked: bool = False  # every installed pinned package at exactly its locked version
    lock_mismatches: tuple[str, ...] = ()  # "name: installed X, locked Y" (first few)
    # the OpenBLAS kernel numpy's BLAS chose for this CPU (OPENBLAS_CORETYPE overrides it):
    # the same versions round differently on another kernel, so exact bytes need both
    blas_kernel: str = "unknown"

    def as_dict(self) -> dict:
        d = asdict(self)
        d["lock_mismatches"] = list(self.lock_mismatches)
        return d


def lock_mismatches(pins: dict[str, str]) -> list[str]:
    """Every installed distribution whose version differs from its pin, and every recorded
    (run-time) dependency that is pinned but not installed. Pins of extras that are not
    installed (the test tools after a plain ``pip install``) are no mismatch."""
    out = []
    for name, want in sorted(pins.items()):
        have = installed_version(name)
        if have is None and name not in RECORDED:
            continue
        if have != want:
            out.append(f"{name}: installed {have or 'none'}, locked {want}")
    return out


# the name of openblas_get_corename in the builds numpy ships (scipy-openblas, 64-bit
# integers, prefixed) and in a plain OpenBLAS
_CORENAME = ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
             "openblas_get_corename64_", "openblas_get_corename")


def blas_kernel() -> str:
    """The OpenBLAS core type (``Haswell``, ``SkylakeX``, ``Zen``, ...) numpy's BLAS runs,
    or ``unknown`` for a numpy without OpenBLAS."""
    import numpy

    libs = Path(numpy.__file__).resolve().parent.parent / "numpy.libs"
    for lib in sorted(libs.glob("*openblas*.so*")):
        try:
            handle = ctypes.CDLL(str(lib))
        except OSError:
            continue
        for name in _CORENAME:
            fn = getattr(handle, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return (fn() or b"unknown").decode().strip()
    return "unknown"


@functools.cache
def environment() -> Environment:
    """This process's environment (computed once per process)."""
    packages = {n: installed_version(n) for n in RECORDED}
    digest, locked, mismatches = None, False, []
    if LOCK_FILE.is_file():
        digest = hashlib.sha256(LOCK_FILE.read_bytes()).hexdigest()
        mismatches = lock_mismatches(read_lock())
        locked = not mismatches
    return Environment(
        python=platform.python_version(),
        platform=f"{sys.platform}-{platform.machine()}",
        packages=packages, lock_sha256=digest, locked=locked,
        lock_mismatches=tuple(mismatches[:10]), blas_kernel=blas_kernel())
