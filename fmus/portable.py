"""Portable FMUs (``semiactive-ftc build --portable``): what they carry and need.

A portable FMU is the normal FMU plus the Python runtime of fmus/runtime_bundle.py under
``binaries/linux64/python/`` and ``needsExecutionTool="false"``: it runs in a host on a
Linux x86_64 machine without Python. What it still needs from the machine is the C library
and the C++ runtime at the symbol versions its binaries were linked against: its
*platform floor*, computed here over every ELF file in the FMU (:func:`floor_of`) and
written into its documentation (:func:`host_requirements`).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from . import elf_versions, runtime_bundle


def is_portable(fmu: Path) -> bool:
    """True if ``fmu`` carries its Python runtime (its python-runtime.txt says so)."""
    try:
        with zipfile.ZipFile(fmu) as z:
            text = z.read("binaries/linux64/python-runtime.txt").decode()
    except (KeyError, OSError, zipfile.BadZipFile):
        return False
    return "bundled=python" in text.splitlines()


def runtime_archive() -> Path:
    """The cached zip of the runtime's entries every portable FMU starts from."""
    return runtime_bundle.bundle().archive


def floor_of(entries: dict[str, bytes], runtime: runtime_bundle.RuntimeBundle | None = None
             ) -> elf_versions.Floor:
    """The platform floor over the ELF files among ``entries`` (archive name -> bytes) and
    those of ``runtime`` (the bundled runtime's, computed when it was collected)."""
    own = elf_versions.floor((n, d) for n, d in entries.items() if elf_versions.is_elf(d))
    return own.union(runtime.floor) if runtime is not None else own


def fmu_floor(fmu: Path) -> elf_versions.Floor:
    """The platform floor of a built FMU: every ELF file in it, read from the archive."""
    with zipfile.ZipFile(fmu) as z:
        return floor_of({n: z.read(n) for n in z.namelist() if not n.endswith("/")})


def floor_text(fl: elf_versions.Floor) -> str:
    """"runs on glibc >= 2.35 (Debian 12, Ubuntu 22.04 and later) with libstdc++ ...": the
    sentence of the documentation and the README."""
    cxx = fl.highest.get("GLIBCXX", "").partition("_")[2]
    text = f"runs on glibc >= {fl.glibc()}: {fl.distributions()}"
    if cxx:
        text += (f"; it needs the C++ runtime libstdc++.so.6 with GLIBCXX_{cxx} (bounded by "
                 + ", ".join(Path(b).name for b in fl.bounded_by["GLIBCXX"]) + ")")
    return text + (". The glibc floor is set by "
                   + ", ".join(Path(b).name for b in fl.bounded_by["GLIBC"]) + ".")


def host_requirements(entries: dict[str, bytes]) -> str:
    """documentation/externalDependencies.txt of a portable FMU whose other entries are
    ``entries``."""
    runtime = runtime_bundle.bundle()
    fl = floor_of(entries, runtime)
    return (
        "This FMU is a pythonfmu 0.7.0 co-simulation FMU for Linux x86_64 (binaries/linux64 "
        "only) that carries the Python runtime it needs (needsExecutionTool = false): "
        f"CPython {runtime_bundle.VERSION} (libpython, the standard library as "
        "lib/python311.zip, its extension modules) and numpy with the libraries its wheel "
        "bundles (OpenBLAS, gfortran, quadmath), plus libffi and zlib, under "
        "binaries/linux64/python/; their licences are in documentation/licenses/. A host "
        "that already runs Python (fmpy, libcosimpy, ecospy, OMSimulator's Python package) "
        "runs the model in its own Python, which then needs numpy. Otherwise the FMU's "
        "loader copies the bundled runtime once into a per-user cache "
        "($XDG_CACHE_HOME or ~/.cache, semiactive-ftc/python-<digest>) and starts it there, "
        "ignoring PYTHONHOME and PYTHONPATH; FMUs with the same runtime share it, and a "
        "process that already runs another FMU's different runtime gets a clear refusal. "
        f"Platform floor: it {floor_text(fl)}")
