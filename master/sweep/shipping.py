"""How the FMUs reach the workers: shipped from the client as bytes, never a shared path.

The client reads the FMU files once into an :class:`FmuBundle` (about 6.7 MB for the
eight FMUs) and registers it with the scheduler as a Dask worker plugin
(:class:`FmuShipping`). The scheduler hands the plugin to every worker that is connected
or connects later (a worker restarted by its nanny after a crash too); its ``setup``
writes the files into that worker's local directory, in a folder named after the bundle's
digest (kept for the worker's life). A task carries only the digest, and the worker runs
the FMUs from its own copy, so the cluster needs no shared disk. The workers do need this
package (the master, fmpy, numpy) installed: they import the task function from it.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from distributed.diagnostics.plugin import WorkerPlugin

from fmus.errors import MasterError

# digest -> folder of that bundle's FMU files, in this process
_FOLDERS: dict[str, Path] = {}


@dataclass(frozen=True)
class FmuBundle:
    """FMU files by name, and the digest of their names and bytes."""

    files: tuple[tuple[str, bytes], ...]
    digest: str

    @classmethod
    def read(cls, paths: list[Path]) -> FmuBundle:
        files = tuple(sorted((Path(p).name, Path(p).read_bytes()) for p in paths))
        h = hashlib.sha256()
        for name, data in files:
            h.update(name.encode() + b"\0")
            h.update(data)
        return cls(files, h.hexdigest())

    def materialize(self, root: Path) -> Path:
        """The files under ``root/<digest>/`` (written once, atomically)."""
        folder = Path(root) / self.digest[:16]
        if all((folder / name).is_file() for name, _ in self.files):
            return folder
        Path(root).mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".fmus-", dir=root))
        for name, data in self.files:
            (tmp / name).write_bytes(data)
        try:
            os.replace(tmp, folder)
        except OSError:  # another process of this host won the race
            shutil.rmtree(tmp, ignore_errors=True)
        return folder


class FmuShipping(WorkerPlugin):
    """Worker plugin: put the bundle's FMU files on every worker."""

    idempotent = True  # registering the same bundle again changes nothing

    def __init__(self, bundle: FmuBundle):
        self.bundle = bundle
        self.name = plugin_name(bundle.digest)

    def setup(self, worker) -> None:
        root = Path(worker.local_directory) / "semiactive-ftc-fmus"
        _FOLDERS[self.bundle.digest] = self.bundle.materialize(root)

    # No teardown: the files stay for the worker's life (Dask removes its local directory
    # when it stops), so a later sweep of the same FMUs finds the same files and reuses
    # the instances pooled on them instead of loading another copy of each library.


def plugin_name(digest: str) -> str:
    return f"semiactive-ftc-fmus-{digest[:16]}"


def register_local(digest: str, folder: Path) -> None:
    """Runs in this process (no cluster): the FMUs are already here."""
    _FOLDERS[digest] = Path(folder)


def fmu_folder(digest: str) -> Path:
    """The folder of the FMUs with ``digest`` in this process."""
    folder = _FOLDERS.get(digest)
    if folder is None:
        raise MasterError(f"the FMUs {digest[:16]} were not shipped to this worker")
    return folder
