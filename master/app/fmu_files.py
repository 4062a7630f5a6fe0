"""The FMU folder a command runs: ours, built when stale, or the user's, taken as it is."""

from __future__ import annotations

import sys
from pathlib import Path

from fmus.errors import MasterError


def ensure_fmus(fmu_dir: Path | str | None, *, quiet: bool = False,
                portable: bool = False) -> Path:
    """The folder of the FMUs to run.

    ``None`` or the default build folder (the portable one with ``portable``): the
    project's FMUs, synthesized first if the artifact is missing and rebuilt where stale,
    each rebuild announced on stderr (unless ``quiet``). Any other folder holds the user's
    own FMUs: it must exist, and nothing in it is built or overwritten.
    """
    from fmus.build import DEFAULT_OUT, DEFAULT_PORTABLE_OUT, build_all

    default = DEFAULT_PORTABLE_OUT if portable else DEFAULT_OUT
    folder = default if fmu_dir is None else Path(fmu_dir)
    if folder.resolve() != default.resolve():
        if not folder.is_dir():
            raise MasterError(f"--fmus {str(folder)!r}: no such folder (FMUs are built only "
                              f"into the default folder {default})")
        return folder
    ensure_artifact(quiet=quiet)

    def announce(model: str, path: Path, rebuilt: bool) -> None:
        if rebuilt and not quiet:
            print(f"building {path} (sources changed or missing) ...", file=sys.stderr)

    build_all(folder, on_build=announce, portable=portable)
    return folder


def ensure_artifact(*, quiet: bool = False) -> None:
    """The synthesis artifact the FMUs are built from, synthesized (without its figures)
    if it is missing."""
    from fmus.build import ARTIFACT

    if not ARTIFACT.is_file():
        from synthesis import synthesize

        if not quiet:
            print(f"synthesis artifact {ARTIFACT} missing: synthesizing ...", file=sys.stderr)
        synthesize(ARTIFACT, plots=False)


def require(fmu_dir: Path, *models: str) -> None:
    """A clear error if one of the named FMUs is not in ``fmu_dir``."""
    missing = [m for m in models if not (Path(fmu_dir) / f"{m}.fmu").is_file()]
    if missing:
        raise MasterError(f"{fmu_dir}: missing {', '.join(m + '.fmu' for m in missing)}")
