"""The running interpreter's shared libpython: what the FMUs' loader starts in a host
without Python (recorded at build, fmus/build.py) and what a C/C++ host preloads to
choose its Python (master/interop/hosts.py)."""

from __future__ import annotations

import sysconfig
from pathlib import Path


def shared_libpython() -> Path | None:
    """``LIBDIR/INSTSONAME`` (else ``LIBDIR/LDLIBRARY``) if it is a shared library that
    exists; None for a Python built without ``--enable-shared``."""
    libdir = Path(sysconfig.get_config_var("LIBDIR") or "")
    for key in ("INSTSONAME", "LDLIBRARY"):
        name = sysconfig.get_config_var(key)
        if name and ".so" in name and (libdir / name).is_file():
            return libdir / name
    return None
