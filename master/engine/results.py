"""Co-simulation results: a numpy structured array plus metadata, CSV and JSON files.

Files are written atomically (temporary file in the same folder, then rename), so a crash,
Ctrl-C or SIGTERM never leaves a half-written file, and a symlink planted at the target is
replaced, never written through. Files get the usual mode (0666 minus the umask). The
metadata (``<name>.json`` beside the CSV) says whether the run is complete and, if not,
why it stopped. :class:`CsvStream` writes a long run's rows chunk by chunk (memory bounded
by one chunk); :class:`ResultSet` commits a folder of results as a whole.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus.errors import OutputError


@dataclass
class Result:
    """``data``: structured array with field ``time`` then ``instance.variable`` fields."""

    data: np.ndarray
    metadata: dict

    @classmethod
    def from_table(cls, names: list[str], table: np.ndarray, metadata: dict) -> Result:
        dtype = [("time", "f8")] + [(n, "f8") for n in names]
        data = np.zeros(table.shape[0], dtype=dtype)
        for i, (field, _) in enumerate(dtype):
            data[field] = table[:, i]
        return cls(data=data, metadata=dict(metadata))

    @property
    def complete(self) -> bool:
        return bool(self.metadata.get("complete"))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    @property
    def names(self) -> tuple[str, ...]:
        return self.data.dtype.names


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# What open() and mkdir() give a new file or folder (mkstemp and mkdtemp give 0600, 0700).
FILE_MODE = 0o666 & ~_umask()
DIR_MODE = 0o777 & ~_umask()


def _temp_beside(path: Path, mode: str = "w"):
    """A new temporary file in ``path``'s folder (mode FILE_MODE): (file object, its path)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.fchmod(fd, FILE_MODE)
    return os.fdopen(fd, mode, newline="\n" if "b" not in mode else None), Path(tmp)


def atomic_write(path: Path, text: str | bytes) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder."""
    path = Path(path)
    f, tmp = _temp_beside(path, "wb" if isinstance(text, bytes) else "w")
    try:
        with f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def real_folder(path: Path) -> Path:
    """``path`` as a folder of its own: a symlink planted there is removed (never
    followed: what it points to is untouched), a missing folder created."""
    path = Path(path)
    if path.is_symlink():
        path.unlink()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"{path} exists and is not a folder") from None
    if not path.is_dir():
        raise OutputError(f"{path} exists and is not a folder")
    return path


def check_outputs(outputs: list[Path], inputs: list[Path]) -> None:
    """Refuse output paths that coincide with an input or with each other (the same file
    by name or by inode), before anything is computed."""
    def key(p: Path):
        p = Path(p)
        try:
            st = p.stat()
            return ("inode", st.st_dev, st.st_ino)
        except OSError:
            return ("path", str(p.resolve()))

    seen: dict = {}
    for p in inputs:
        seen.setdefault(key(p), ("input", p))
    for p in outputs:
        k = key(p)
        if k in seen:
            kind, other = seen[k]
            raise OutputError(f"output {p} would overwrite {'the ' + kind} {other}")
        seen[k] = ("output", p)


def check_writable(folder: Path) -> None:
    """A clear error now if files cannot be created in ``folder`` (created if missing)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        f, tmp = _temp_beside(folder / "probe")
        f.close()
        tmp.unlink()
    except OSError as e:
        raise OutputError(f"cannot write results into {folder}: {e.strerror or e}") from None


def _csv_rows(table: np.ndarray) -> str:
    # repr of each Python float (the shortest text that reads back to the same double), a
    # row at once: str of a list of floats is their reprs joined by ", "
    rows = np.asarray(table, dtype=float).tolist()
    return "".join(str(row)[1:-1].replace(", ", ",") + "\n" for row in rows)


def to_csv_text(result: Result) -> str:
    names = result.names
    cols = np.column_stack([result.data[n] for n in names]) if len(result.data) else None
    return ",".join(names) + "\n" + (_csv_rows(cols) if cols is not None else "")


def write(result: Result, csv_path: Path) -> Path:
    """Write ``result`` as CSV and its metadata as JSON beside it; return the CSV path."""
    csv_path = Path(csv_path)
    json_path = csv_path.with_suffix(".json")
    if json_path == csv_path:
        raise OutputError(f"{csv_path}: a result CSV cannot be named .json (its metadata "
                          "goes to NAME.json beside it)")
    atomic_write(csv_path, to_csv_text(result))
    atomic_write(json_path, metadata_text(result.metadata))
    return csv_path


def metadata_text(metadata: dict) -> str:
    return json.dumps(metadata, indent=2, sort_keys=True, default=str) + "\n"


class CsvStream:
    """A result CSV written while the run goes: rows go to a temporary file beside the
    target chunk by chunk; :meth:`commit` renames it into place with its metadata, so the
    target only ever holds a complete file. Same format as :func:`write`."""

    def __init__(self, csv_path: Path, names: list[str]):
        self.path = Path(csv_path)
        self.file, self.tmp = _temp_beside(self.path)
        self.file.write(",".join(["time", *names]) + "\n")

    def __call__(self, table: np.ndarray) -> None:
        self.file.write(_csv_rows(table))

    def commit(self, tail: Result, path: Path | None = None) -> Path:
        """Append the rows of ``tail`` not streamed yet, then move the file to ``path``
        (default the target) and write the metadata beside it."""
        path = Path(path) if path is not None else self.path
        if len(tail.data):
            self(np.column_stack([tail.data[n] for n in tail.names]))
        self.file.close()
        os.replace(self.tmp, path)
        atomic_write(path.with_suffix(".json"), metadata_text(tail.metadata))
        return path

    def discard(self) -> None:
        self.file.close()
        self.tmp.unlink(missing_ok=True)


def incomplete_path(path: Path) -> Path:
    """Where the partial results of an interrupted or failed run go: beside the complete
    ones (``NAME.incomplete.csv``, ``DIR.incomplete``), never over them."""
    path = Path(path)
    return path.with_name(f"{path.stem}.incomplete{path.suffix}")


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False if the system or
    file system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    rc = renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE)
    if rc == 0:
        return True
    if ctypes.get_errno() in (errno.EINVAL, errno.ENOSYS, errno.EXDEV):
        return False
    raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()), str(a))


# Marks a folder as a result set this project wrote (the only kind it replaces).
MARKER = ".semiactive-ftc-results"
_LEGACY = (".csv", ".json", ".md", ".png")  # what a set written before the marker holds


def _foreign(folder: Path) -> list[str]:
    """The entries of ``folder`` that a result set never holds (folders, a sweep's table,
    anything but CSV, JSON, Markdown and PNG files), sorted."""
    return sorted(e.name for e in os.scandir(folder) if e.name != MARKER and (
        not e.name.endswith(_LEGACY) or e.is_dir(follow_symlinks=False)))


def _ours(folder: Path) -> bool:
    """``folder`` holds a result set written by :class:`ResultSet` and nothing else: only
    result files, and its marker or (a set written before the marker) a ``metrics.json``
    of runs."""
    if _foreign(folder):
        return False
    marker = folder / MARKER
    if marker.is_file() and not marker.is_symlink():
        return True
    metrics = folder / "metrics.json"
    try:
        return not metrics.is_symlink() and "runs" in json.loads(metrics.read_text())
    except (OSError, ValueError):
        return False


def check_replaceable(out: Path) -> None:
    """Refuse ``out`` unless it is missing, an empty folder or a result set this project
    wrote: committing replaces the folder as a whole, and a user's folder, a folder of
    FMUs or a sweep's folder must never be deleted with it."""
    out = Path(out)
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise OutputError(f"{out} exists and is not a results folder")
    if not out.is_dir() or not any(out.iterdir()) or _ours(out):
        return
    names = _foreign(out) or sorted(p.name for p in out.iterdir())
    raise OutputError(f"{out} holds files that are not a result set of semiactive-ftc (e.g. "
                      f"{names[0]}) and would be replaced as a whole: choose a new or empty "
                      "folder for the results")


class ResultSet:
    """A folder of results (CSVs, metrics, figures) committed as a whole.

    Everything is written into a staging folder beside ``out``; :meth:`commit` puts it in
    place of the previous set in one atomic exchange (Linux ``renameat2``; elsewhere two
    renames), so ``out`` always holds one complete, consistent set: ``metrics.json``
    always matches the CSVs next to it. A failed or interrupted run :meth:`abandon` s its
    staging folder to ``out.incomplete`` instead, leaving ``out`` alone. A lock file beside
    ``out`` refuses a second writer while one runs; staging folders left by a killed run
    are removed by the next one. Only a folder holding a set this class wrote (its
    :data:`MARKER`) is ever replaced: any other ``out`` is refused before anything runs.
    """

    def __init__(self, out: Path):
        self.out = Path(out)
        parent = self.out.parent
        check_writable(parent)
        check_replaceable(self.out)
        self._lock = open(parent / f".{self.out.name}.lock", "a+")  # noqa: SIM115
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise OutputError(f"{self.out} is being written by another run right now; "
                              "wait for it or choose another --out") from None
        for stale in parent.glob(f".{self.out.name}.staging-*"):
            shutil.rmtree(stale, ignore_errors=True)  # left by a killed run (we hold the lock)
        self.staging = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.staging-", dir=parent))
        os.chmod(self.staging, DIR_MODE)
        atomic_write(self.staging / MARKER, "a result set of semiactive-ftc: a later run with "
                     "the same --out replaces this folder as a whole\n")
        self.closed = False

    def path(self, name: str) -> Path:
        return self.staging / name

    def commit(self) -> Path:
        """Put the staged set in place of ``out`` and release the lock."""
        check_replaceable(self.out)  # again: out may have changed while the runs went
        if self.out.is_dir() and _exchange(self.staging, self.out):
            shutil.rmtree(self.staging, ignore_errors=True)  # now holds the previous set
        else:
            old = None
            if self.out.is_dir():
                old = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.old-", dir=self.out.parent))
                os.rename(self.out, old / "set")
            os.rename(self.staging, self.out)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        self._close()
        return self.out

    def abandon(self) -> Path | None:
        """Move what was staged to ``out.incomplete`` (replacing an earlier one); None if
        nothing was written."""
        target = None
        if any(p.name != MARKER for p in self.staging.iterdir()):
            target = self._incomplete_target()
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            elif target.is_symlink():
                target.unlink()
            os.rename(self.staging, target)
        else:
            shutil.rmtree(self.staging, ignore_errors=True)
        self._close()
        return target

    def _incomplete_target(self) -> Path:
        """``out.incomplete``, unless that is something else than an earlier incomplete
        set (a user's folder or file: kept): then ``out.incomplete-N``, the first free."""
        first = target = incomplete_path(self.out)
        n = 0
        while True:
            if target.is_symlink() or not target.exists():
                return target
            if target.is_dir() and _ours(target):
                return target
            n += 1
            target = first.with_name(f"{first.name}-{n}")

    def _close(self) -> None:
        if not self.closed:
            self.closed = True
            with contextlib.suppress(OSError):
                fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()


def read_csv(csv_path: Path) -> Result:
    """Read a CSV written by :func:`write` (and its metadata, if present)."""
    csv_path = Path(csv_path)
    with open(csv_path) as f:
        names = f.readline().strip().split(",")
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
    meta_path = csv_path.with_suffix(".json")
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    return Result.from_table(names[1:], table.reshape(-1, len(names)), meta)
