"""Build the FMUs with pythonfmu and complete their modelDescription.xml.

Every FMU bundles its own copy of ``fmus.core`` and ``fmus.slaves`` under a package
name unique to the model *and* to a digest of its sources (all pythonfmu FMUs
in one process share ``sys.modules``, so equal names would make the second FMU run the
first one's code, and a rebuilt FMU reloaded in the same process would run stale code).
The same digest decides whether an existing FMU is stale.

Binaries: only linux64 is shipped (the one platform tested). ``binaries/linux64/<model>.so``
is our loader (``fmus/loader/sftc_loader.c``, compiled here with the machine's C compiler
against the building Python's headers), pythonfmu's own library beside it as
``<model>.pythonfmu.so``, and ``python-runtime.txt`` records the building Python (its
shared libpython, home and site-packages) for hosts that bring no Python of their own.
pythonfmu's win64 binary is dropped: nothing here can test a Windows loader.

``portable=True`` (``semiactive-ftc build --portable``) builds FMUs that carry that Python
themselves (fmus/runtime_bundle.py, fmus/portable.py): larger, for machines without it.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from . import (  # noqa: F401 (DEFAULT_OUT, DEFAULT_PORTABLE_OUT: re-exported)
    DEFAULT_OUT,
    DEFAULT_PORTABLE_OUT,
    documentation,
    model_description,
    provenance,
)
from .errors import LoaderBuildError
from .libpython import shared_libpython

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class FmuSpec:
    """What goes into one FMU."""

    model: str  # model name = modelIdentifier = FMU file stem
    module: str  # module under fmus.slaves
    cls: str  # implementation class in that module
    resources: tuple[Path, ...] = field(default=())  # extra files under resources/


ARTIFACT = ROOT / "synthesis" / "artifact.json"  # bundled as resources/artifact.json
LICENSE = ROOT / "LICENSE"  # bundled as documentation/licenses/license.txt

SPECS: tuple[FmuSpec, ...] = (
    FmuSpec("QuarterCar", "quarter_car", "QuarterCarSlave"),
    FmuSpec("RoadProfile", "road_profile", "RoadProfileSlave"),
    FmuSpec("FafeEstimator", "fafe_estimator", "FafeEstimatorSlave", (ARTIFACT,)),
    FmuSpec("LpvFtcController", "lpv_ftc_controller", "LpvFtcControllerSlave", (ARTIFACT,)),
    FmuSpec("PassiveDamper", "passive_damper", "PassiveDamperSlave"),
    FmuSpec("BaselineController", "baseline_controller", "BaselineControllerSlave",
            (ARTIFACT,)),
    FmuSpec("Sensors", "sensors", "SensorsSlave"),
    FmuSpec("FaultProfile", "fault_profile", "FaultProfileSlave"),
)


LOADER_SOURCE = HERE / "loader" / "sftc_loader.c"
KERNELS_SOURCE = HERE / "core" / "_kernels.c"
KERNELS_NAME = "_kernels" + (sysconfig.get_config_var("EXT_SUFFIX") or ".so")
LOADER_CACHE = ROOT / "build" / "loader"
PLATFORM = "linux64"  # the only platform shipped and tested
REAL_LIBRARY_SUFFIX = ".pythonfmu.so"  # pythonfmu's library, renamed beside the loader
RUNTIME_FILE = "python-runtime.txt"




def interpreter() -> str:
    """The running interpreter as one spelling, whatever name started it (``python``,
    ``python3``, ``python3.11`` or a symlink to them): ``<prefix>/bin/pythonX.Y`` where
    that is the same file as ``sys.executable`` (a venv's or an installation's own name),
    else the resolved ``sys.executable``. The FMUs and their build digest depend on the
    Python, not on how it was called."""
    exe = Path(sys.executable or "python3")
    named = Path(sys.prefix) / "bin" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    try:
        if named.exists() and named.samefile(exe):
            return str(named)
    except OSError:
        pass
    return str(exe.resolve())


def runtime_config() -> str:
    """``python-runtime.txt``: what the loader needs to start this Python in a host that
    has none (the libpython to load, its home, the site-packages with numpy)."""
    lines = ["# Python runtime recorded by `semiactive-ftc build` for hosts without Python",
             f"libpython={shared_libpython() or ''}",
             f"home={sys.base_prefix}",
             f"executable={interpreter()}",
             f"version={sys.version_info.major}.{sys.version_info.minor}"]
    lines += [f"sitepackages={p}" for p in site.getsitepackages() if Path(p).is_dir()]
    return "\n".join(lines) + "\n"


def _compiler() -> str:
    return os.environ.get("CC") or sysconfig.get_config_var("CC").split()[0] or "cc"


def _compile(source: Path, stem: str, cmd_tail: list[str]) -> Path:
    """Compile ``source`` into a shared library once per source/compiler/Python (cached
    under build/loader); ``cmd_tail`` follows the common flags, ``{out}`` is the output."""
    include = sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").is_file():
        raise LoaderBuildError(f"building the FMUs needs this Python's C headers: no Python.h "
                               f"in {include} (Debian: apt-get install python3-dev)")
    cc = _compiler()
    if shutil.which(cc) is None:
        raise LoaderBuildError(f"building the FMUs needs a C compiler: {cc!r} is not on PATH "
                               "(Debian: apt-get install gcc; or set CC)")
    cmd = [cc, "-std=c11", "-O2", "-Wall", "-Wextra", "-Wno-format-truncation", "-fPIC",
           "-shared", "-fvisibility=hidden", f"-I{include}", "-o", "{out}", *cmd_tail]
    key = hashlib.sha256(source.read_bytes() + " ".join(cmd).encode()
                         + sys.version.encode()).hexdigest()[:16]
    out = LOADER_CACHE / f"{stem}-{key}.so"
    if out.is_file():
        return out
    LOADER_CACHE.mkdir(parents=True, exist_ok=True)
    partial = out.with_suffix(f".{os.getpid()}.partial")
    proc = subprocess.run([c.replace("{out}", str(partial)) for c in cmd],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise LoaderBuildError(f"compiling {source.name} failed ({cc}, exit "
                               f"{proc.returncode}): {proc.stderr.strip()[-800:]}")
    os.replace(partial, out)
    return out


def loader_library() -> Path:
    """The FMUs' C loader (fmus/loader/sftc_loader.c), compiled once (cached)."""
    return _compile(LOADER_SOURCE, "sftc_loader", [str(LOADER_SOURCE), "-ldl", "-lpthread"])


def kernels_library() -> Path:
    """The cores' compiled kernels (fmus/core/_kernels.c, a CPython extension module) for
    this Python, compiled once (cached), with the flags of setup.py that matter for the
    results (-ffp-contract=off: no fused multiply-add)."""
    sha = hashlib.sha256(KERNELS_SOURCE.read_bytes()).hexdigest()
    return _compile(KERNELS_SOURCE, "kernels", ["-ffp-contract=off",
                                                f'-DSFTC_KERNELS_SHA256="{sha}"',
                                                str(KERNELS_SOURCE)])


def _sources() -> list[Path]:
    files = sorted((HERE / "core").glob("*.py")) + sorted((HERE / "slaves").glob("*.py"))
    return files + [HERE / "build.py", HERE / "model_description.py", HERE / "documentation.py"]


def _runtime_config(portable: bool) -> str:
    if portable:
        from .runtime_bundle import bundle

        return bundle().config  # names the bundled runtime's digest
    return runtime_config()


def digest(spec: FmuSpec, portable: bool = False) -> str:
    """SHA-256 over everything that determines the FMU's content."""
    import pythonfmu

    h = hashlib.sha256()
    h.update(f"{spec}|pythonfmu {pythonfmu.__version__}".encode())
    sources = _sources() + list(spec.resources) + [LOADER_SOURCE, KERNELS_SOURCE, LICENSE]
    if portable:
        sources.append(HERE / "portable.py")
    for f in sources:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    h.update(_runtime_config(portable).encode())
    return h.hexdigest()


def module_name(spec: FmuSpec, dig: str) -> str:
    return f"sftc_{spec.model.lower()}_{dig[:12]}"


def is_current(fmu: Path, spec: FmuSpec, portable: bool = False) -> bool:
    """True if ``fmu`` was built from the current sources (and runtime, if portable)."""
    if not fmu.is_file():
        return False
    try:
        with zipfile.ZipFile(fmu) as z:
            name = z.read("resources/slavemodule.txt").decode().strip()
    except (zipfile.BadZipFile, KeyError, OSError):
        return False
    return name == module_name(spec, digest(spec, portable)) + "_fmu"


def bundled_modules(spec: FmuSpec) -> list[Path]:
    """The modules of fmus/core and fmus/slaves the FMU's slave imports, directly or not
    (relative imports anywhere in a module, read with ast): an FMU bundles only these, so a
    host extracts and imports fewer files (the plant does not carry the estimator)."""
    import ast

    todo, seen = [HERE / "slaves" / f"{spec.module}.py"], set()
    while todo:
        f = todo.pop()
        if f in seen or not f.is_file():
            continue
        seen.add(f)
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if not (isinstance(node, ast.ImportFrom) and node.level > 0):
                continue
            base = f.parent if node.level == 1 else HERE  # ".x" here, "..x" in fmus/
            parts = node.module.split(".") if node.module else []
            target = base.joinpath(*parts)
            if target.with_suffix(".py").is_file():
                todo.append(target.with_suffix(".py"))
            for alias in node.names:  # from . import x / from ..core import x
                todo.append(target / f"{alias.name}.py")
    return sorted(seen | {HERE / "core" / "__init__.py", HERE / "slaves" / "__init__.py"})


def _stage(spec: FmuSpec, pkg: str, stage: Path, guid: str) -> Path:
    """Write the bundled package and the entry script; return the script path."""
    pkg_dir = stage / pkg
    pkg_dir.mkdir()
    (pkg_dir / "__init__.py").write_text(f'"""Bundled semiactive-ftc code of {spec.model}."""\n')
    for sub in ("core", "slaves"):
        (pkg_dir / sub).mkdir()
    for f in bundled_modules(spec):
        shutil.copy2(f, pkg_dir / f.parent.name / f.name)
    shutil.copy2(kernels_library(), pkg_dir / "core" / KERNELS_NAME)  # fmus/core/native.py
    for res in spec.resources:
        if not res.is_file():
            raise FileNotFoundError(f"{spec.model} needs {res}; run `semiactive-ftc synthesize`")
        shutil.copy2(res, stage / res.name)
    impl = getattr(importlib.import_module(f"fmus.slaves.{spec.module}"), spec.cls)
    doc = (impl.__doc__ or spec.model).strip().splitlines()[0]
    script = stage / f"{pkg}_fmu.py"
    # pythonfmu's C++ loader finds the class with the regex `class X(Fmi2Slave):` in this
    # file, so the implementation is imported under that name.
    script.write_text(
        f'"""{spec.model} FMU entry point, generated by `semiactive-ftc build`."""\n'
        f"from {pkg}.slaves.{spec.module} import {spec.cls} as Fmi2Slave\n\n"
        "# Balances pythonfmu 0.7.0's extra Py_DECREF of this module's dict\n"
        "# (slaves/pythonfmu_fixes.py).\n"
        "_PYTHONFMU_DICT_REF = globals()\n\n\n"
        f"class {spec.model}(Fmi2Slave):\n"
        f'    """{doc}"""\n\n'
        "    # The GUID of the modelDescription.xml built with this code (checked at\n"
        "    # instantiation; it also marks the class as a built FMU's, slaves/base.py).\n"
        f"    BUILD_GUID = {guid!r}\n"
    )
    return script


def _bytecode(entries: dict[str, bytes]) -> dict[str, bytes]:
    """``__pycache__`` entries for the bundled Python sources: checked-hash ``.pyc`` files
    (PEP 552) of the building Python, which the FMU's Python (the same one, see
    ``python-runtime.txt``) loads after comparing the source's hash instead of compiling
    every module again in every freshly unpacked FMU (~0.1 s per process of five FMUs).
    Another Python ignores them (the tag is in the name); an edited source is compiled."""
    import importlib.util

    out = {}
    for name, data in entries.items():
        if not (name.startswith("resources/") and name.endswith(".py")):
            continue
        folder, _, file = name.rpartition("/")
        code = compile(data, name, "exec", dont_inherit=True)
        pyc = importlib._bootstrap_external._code_to_hash_pyc(  # the format py_compile writes
            code, importlib.util.source_hash(data), checked=True)
        out[f"{folder}/__pycache__/{file[:-3]}.{sys.implementation.cache_tag}.pyc"] = pyc
    return out


def _write_documentation(zout: zipfile.ZipFile, spec: FmuSpec, impl: type, dig: str,
                         host_requirements: str) -> None:
    """model.png and documentation/ (FMI 2.0 section 2.3), from the FMU's declarations."""
    for name, data in documentation.entries(
            spec.model, impl, spec.resources, version=provenance.package_version(),
            guid=model_description.guid_for(spec.model, dig),
            host_requirements=host_requirements):
        zout.writestr(zipfile.ZipInfo(name, _ZIP_DATE), data, zipfile.ZIP_DEFLATED)
    zout.writestr(zipfile.ZipInfo("documentation/licenses/license.txt", _ZIP_DATE),
                  LICENSE.read_bytes(), zipfile.ZIP_DEFLATED)  # FMI 2.0.4, section 2.3


def build_one(spec: FmuSpec, out_dir: Path = DEFAULT_OUT, force: bool = False,
              portable: bool = False) -> tuple[Path, bool]:
    """Build ``spec`` into ``out_dir`` unless an up-to-date FMU is already there; returns
    the FMU's path and whether it was (re)built. ``portable``: the FMU carries the Python
    runtime it needs (fmus/portable.py)."""
    from pythonfmu.builder import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{spec.model}.fmu"
    if not force and is_current(target, spec, portable):
        return target, False
    dig = digest(spec, portable)
    pkg = module_name(spec, dig)
    impl = getattr(importlib.import_module(f"fmus.slaves.{spec.module}"), spec.cls)
    loader = loader_library().read_bytes()
    binaries = f"binaries/{PLATFORM}/"
    real_name = f"{binaries}{spec.model}.so"
    with tempfile.TemporaryDirectory(prefix=f"sftc_build_{spec.model}_") as tmp:
        tmp = Path(tmp)
        stage = tmp / "stage"
        stage.mkdir()
        script = _stage(spec, pkg, stage, model_description.guid_for(spec.model, dig))
        raw = FmuBuilder.build_FMU(
            script, dest=tmp / f"{spec.model}.fmu",
            project_files=[stage / pkg] + [stage / r.name for r in spec.resources],
            canGetAndSetFMUstate=True, canSerializeFMUstate=True,
            canHandleVariableCommunicationStepSize=True, needsExecutionTool=not portable)
        sys.path[:] = [p for p in sys.path if p != str(stage)]
        with zipfile.ZipFile(raw) as zin:
            xml = model_description.complete(
                zin.read("modelDescription.xml"), impl.VARIABLES,
                description=impl.description, digest=dig, model_name=spec.model,
                version=provenance.package_version(), valid_step=getattr(impl, "VALID_STEP", None))
            partial = out_dir / f".{spec.model}.fmu.partial"
            names = {i.filename for i in zin.infolist()}
            if real_name not in names:
                raise FileNotFoundError(f"pythonfmu built no {real_name}")
            entries = {real_name: loader,
                       f"{binaries}{spec.model}{REAL_LIBRARY_SUFFIX}": zin.read(real_name),
                       f"{binaries}{RUNTIME_FILE}": _runtime_config(portable).encode()}
            for info in zin.infolist():
                name = info.filename
                if (name == "modelDescription.xml" or info.is_dir()
                        or name.startswith("binaries/")):
                    continue  # other platforms' binaries: untested, not shipped
                entries[name] = zin.read(name)
            entries.update(_bytecode(entries))
            requirements = documentation.HOST_REQUIREMENTS
            if portable:
                from . import portable as portable_fmu

                requirements = portable_fmu.host_requirements(entries)
                shutil.copyfile(portable_fmu.runtime_archive(), partial)  # runtime first
            mode = "a" if portable else "w"
            with zipfile.ZipFile(partial, mode, zipfile.ZIP_DEFLATED) as zout:
                zout.writestr(zipfile.ZipInfo("modelDescription.xml", _ZIP_DATE), xml,
                              zipfile.ZIP_DEFLATED)
                _write_documentation(zout, spec, impl, dig, requirements)
                for name in sorted(entries):
                    zi = zipfile.ZipInfo(name, _ZIP_DATE)
                    zi.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
                    # what a host extracts to run the FMU is stored, not deflated: no
                    # inflating at every instantiation (~20 ms for five FMUs), ~2.5x
                    # larger files (0.7-1.0 MB each)
                    zout.writestr(zi, entries[name], zipfile.ZIP_STORED
                                  if name.startswith(("binaries/", "resources/"))
                                  else zipfile.ZIP_DEFLATED)
    os.replace(partial, target)
    return target, True


def build_all(out_dir: Path = DEFAULT_OUT, force: bool = False,
              models: list[str] | None = None,
              on_build: Callable[[str, Path, bool], None] | None = None,
              portable: bool = False) -> dict[str, Path]:
    """Build every FMU (or those named in ``models``) that is stale; return model -> path.
    ``portable``: FMUs that carry their Python runtime (fmus/portable.py).
    ``on_build(model, path, rebuilt)`` is called once per FMU, before a rebuild starts
    (``rebuilt`` True) or when it is up to date (False). The synthesis artifact must exist
    (``semiactive-ftc synthesize`` writes it; the command line runs it when missing)."""
    chosen = [s for s in SPECS if models is None or s.model in models]
    unknown = set(models or ()) - {s.model for s in SPECS}
    if unknown:
        raise ValueError(f"unknown FMU(s) {sorted(unknown)}; known: {[s.model for s in SPECS]}")
    if any(ARTIFACT in s.resources for s in chosen) and not ARTIFACT.is_file():
        raise FileNotFoundError(f"the synthesis artifact {ARTIFACT} is missing: run "
                                "`semiactive-ftc synthesize` first")
    built = {}
    for s in chosen:
        target = Path(out_dir) / f"{s.model}.fmu"
        stale = force or not is_current(target, s, portable)
        if on_build is not None:
            on_build(s.model, target, stale)
        built[s.model] = (build_one(s, out_dir, force=True, portable=portable)[0] if stale
                          else target)
    return built
