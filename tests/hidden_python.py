"""Run a command as on a machine without the building Python: in a mount namespace
(``unshare -m``) where empty folders and files are bind-mounted over the checkout, the
building Python's venv, home and standard library, its libpython, and Debian's Python 3.11,
with a clean environment (``master.interop.hosts.clean_env``) and a fresh ``HOME`` (so the
portable FMUs' runtime cache starts empty).

Mounting needs root or user namespaces: :data:`REASON` says why not where they are not
allowed (the tests skip with it).
"""

from __future__ import annotations

import shlex
import subprocess
import sys
import sysconfig
from pathlib import Path

from fmus.runtime_bundle import libpython
from master.interop.hosts import ROOT, clean_env

SYSTEM_PREFIXES = {Path("/"), Path("/usr"), Path("/usr/local")}
DEBIAN_PYTHON = (Path("/usr/lib/python3.11"),
                 Path("/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0"),
                 Path("/usr/bin/python3.11"))


def _probe() -> str:
    try:
        r = subprocess.run(["unshare", "-m", "sh", "-c", "mount --bind / / && true"],
                           capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"cannot run unshare: {e}"
    return "" if r.returncode == 0 else ("mount namespaces are not allowed here (unshare -m: "
                                         + (r.stderr.strip() or f"exit {r.returncode}") + ")")


REASON = _probe()


def hidden() -> list[Path]:
    """What the namespace hides: the checkout, the venv, the building Python (its home
    unless that is a system prefix, its standard library, its libpython, its executable)
    and Debian's Python 3.11."""
    paths = [ROOT, Path(sys.prefix), Path(sysconfig.get_path("stdlib")), libpython(),
             Path(sys.executable).resolve(), *DEBIAN_PYTHON]
    if Path(sys.base_prefix).resolve() not in SYSTEM_PREFIXES:
        paths.append(Path(sys.base_prefix))
    out: list[Path] = []
    for p in (q.resolve() for q in paths if q.exists()):
        if p not in out and not any(o in p.parents for o in out):
            out = [o for o in out if p not in o.parents] + [p]
    return out


def launcher(scratch: Path) -> list[str]:
    """The command prefix that runs a command in the namespace (empty stand-ins are made
    in ``scratch``)."""
    empty_dir, empty_file = scratch / "empty", scratch / "empty-file"
    empty_dir.mkdir(exist_ok=True)
    empty_file.touch()
    mounts = [f"mount --bind {shlex.quote(str(empty_dir if p.is_dir() else empty_file))} "
              f"{shlex.quote(str(p))}" for p in hidden()]
    return ["unshare", "-m", "sh", "-c", " && ".join(mounts) + ' && exec "$@"', "sh"]


def environment(home: Path, **extra: str) -> dict[str, str]:
    """The clean environment with ``HOME`` = ``home`` (created)."""
    home.mkdir(parents=True, exist_ok=True)
    return clean_env(HOME=str(home), **extra)


def run(cmd: list[str], cwd: Path, home: Path, timeout: float = 600, **extra: str
        ) -> subprocess.CompletedProcess:
    """``cmd`` in the namespace, in ``cwd`` (outside the hidden folders)."""
    return subprocess.run(launcher(cwd) + [str(c) for c in cmd], cwd=cwd,
                          env=environment(home, **extra), capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)
