"""The small C hosts of tests/c_host/, compiled for a test, and an FMU unpacked for them."""

from __future__ import annotations

import os
import subprocess
import zipfile
from pathlib import Path

from tests.paths import ROOT


def compile_host(name: str, out_dir: Path) -> Path:
    """``tests/c_host/NAME.c`` compiled with $CC (gcc) into ``out_dir``; fails the test with
    the compiler's message if it does not compile."""
    exe = Path(out_dir) / name
    cc = os.environ.get("CC") or "gcc"
    r = subprocess.run([cc, "-std=c11", "-O1", "-Wall", "-Werror", "-pthread", "-o", str(exe),
                        str(ROOT / "tests" / "c_host" / f"{name}.c"), "-ldl"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def extract(fmu: Path, folder: Path) -> Path:
    """The FMU unpacked into ``folder``, its binaries executable (as a host unpacks it)."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    for p in (Path(folder) / "binaries" / "linux64").rglob("*.so*"):
        p.chmod(0o755)
    return Path(folder)
