"""Variants of an exported SSP archive and the command line run on them: the tools of the
tests of what the master refuses (the archive itself is conftest's ``passive_ssp``)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

from master.interop import ssp


def rewrite(src: Path, out: Path, edit_ssd: Callable[[str], str] | None = None,
            members: dict | None = None, drop: tuple[str, ...] = ()) -> Path:
    """A copy of the archive ``src`` with its SSD text edited, members replaced or added
    (name -> bytes or a function of the old bytes) and members dropped."""
    members = dict(members or {})
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            if info.filename in drop:
                continue
            data = zin.read(info.filename)
            if info.filename == ssp.SSD_NAME and edit_ssd is not None:
                data = edit_ssd(data.decode()).encode()
            new = members.pop(info.filename, None)
            if new is not None:
                data = new(data) if callable(new) else new
            zout.writestr(info, data)
        for name, data in members.items():
            zout.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED)
    return out


def cli(*args: str, env: dict | None = None, timeout: float = 600,
        **kw) -> subprocess.CompletedProcess:
    """``python -m master ARGS`` in a subprocess, its output captured."""
    return subprocess.run([sys.executable, "-m", "master", *args], capture_output=True,
                          text=True, timeout=timeout, env=env, **kw)


def simulate_cli(path: Path, *args: str) -> subprocess.CompletedProcess:
    """``python -m master simulate PATH --quiet ARGS``."""
    return cli("simulate", str(path), "--quiet", *args, timeout=300)


def one_line(r: subprocess.CompletedProcess) -> str:
    """The one line a failed command gives on stderr (the FMUs' own ``[...]`` log lines
    aside), asserting it failed, said one line and showed no traceback."""
    lines = [ln for ln in r.stderr.strip().splitlines() if not ln.startswith("[")]
    assert r.returncode != 0 and len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    return lines[0]
