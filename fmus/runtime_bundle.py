"""The Python runtime a portable FMU carries (``semiactive-ftc build --portable``).

A portable FMU runs on a Linux x86_64 machine that has no Python: it carries, under
``binaries/linux64/python/``, the building Python's shared libpython (stripped), its
standard library as one zip of byte code (``lib/python311.zip``), the extension modules of
``lib-dynload`` that need nothing but the C library, libffi and zlib, numpy (without its
tests, headers and build tools) with the libraries its wheel bundles (OpenBLAS, gfortran,
quadmath), and the shared libraries those link that are not part of glibc (libffi, zlib),
with the licence of each piece under ``documentation/licenses/``. The loader
(fmus/loader/sftc_loader.c) copies that folder once into a per-user cache named after the
runtime's digest and starts it from there, isolated from the host's ``PYTHONHOME`` and
``PYTHONPATH``.

The runtime's entries are the same in every portable FMU, so they are collected, stripped
and deflated once into ``build/portable/runtime-<key>.zip`` (``key``: the building Python,
numpy and this module) and each FMU starts as a copy of that archive.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from . import elf_versions
from .errors import RuntimeBundleError

HERE = Path(__file__).resolve().parent
CACHE = HERE.parent / "build" / "portable"
PREFIX = "binaries/linux64/python/"  # where the runtime lives inside the FMU
VERSION = f"{sys.version_info.major}.{sys.version_info.minor}"
STDLIB_ZIP = f"lib/python{sys.version_info.major}{sys.version_info.minor}.zip"
DYNLOAD = f"lib/python{VERSION}/lib-dynload"
SITE = f"lib/python{VERSION}/site-packages"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)

# Standard-library packages and modules a model never imports (tools, tests, GUIs, other
# platforms, database and network front-ends whose C parts are not bundled).
STDLIB_EXCLUDED = frozenset({
    "test", "idlelib", "tkinter", "turtledemo", "turtle.py", "ensurepip", "lib2to3",
    "pydoc_data", "venv", "sqlite3", "curses", "dbm", "distutils", "site-packages",
    "__phello__", "__hello__.py", "antigravity.py", "this.py", "_aix_support.py",
    "_osx_support.py", "_bootsubprocess.py", "config-" + VERSION + "-x86_64-linux-gnu",
    "lib-dynload"})
# lib-dynload modules left out: tests, and those linking libraries that are not bundled
# (Tk, curses, readline, SQLite, OpenSSL, bz2, lzma, uuid, crypt, NIS, dbm).
DYNLOAD_EXCLUDED_PREFIXES = ("_test", "xx", "_xx", "_ctypes_test", "_tkinter", "_curses",
                             "readline", "_sqlite3", "_ssl", "_hashlib", "_bz2", "_lzma",
                             "_uuid", "_crypt", "nis", "_dbm", "_gdbm", "spwd",
                             "ossaudiodev")
# numpy's parts that are not needed to run it: tests, typing stubs, headers, build tools.
NUMPY_EXCLUDED_DIRS = frozenset({"tests", "f2py", "distutils", "_pyinstaller", "include",
                                 "typing", "testing", "lib/npy-pkg-config", "__pycache__"})
NUMPY_EXCLUDED_SUFFIXES = (".pyi", ".h", ".c", ".pxd", ".pyx", ".a", ".txt", ".cython-30.pxd",
                           ".dll", ".lib", ".typed")
# the C library's own objects: every Linux system has them (the platform floor says which
# versions); libstdc++ and libgcc_s come with GCC and are named in the floor too
SYSTEM_LIBRARIES = ("libc.so", "libm.so", "libpthread.so", "libdl.so", "librt.so",
                    "libutil.so", "ld-linux-x86-64.so", "libstdc++.so", "libgcc_s.so")


@dataclass(frozen=True)
class RuntimeBundle:
    """The runtime's zip entries (a cached archive), its digest and what it needs."""

    archive: Path  # zip with the runtime's entries under PREFIX and its licences
    digest: str  # SHA-256 over the runtime's files (names and contents)
    config: str  # python-runtime.txt of a portable FMU
    floor: elf_versions.Floor  # symbol versions its binaries need
    size: int  # bytes unpacked


def libpython() -> Path:
    from .libpython import shared_libpython

    lib = shared_libpython()
    if lib is not None:
        return lib
    raise RuntimeBundleError(f"this Python ({sys.executable}) has no shared libpython (built "
                             "without --enable-shared): a portable FMU needs one to carry")


def _numpy_root() -> Path:
    spec = importlib.util.find_spec("numpy")
    if spec is None or spec.origin is None:
        raise RuntimeBundleError("numpy is not installed in the building Python")
    return Path(spec.origin).parent


def _stdlib_files() -> list[tuple[str, Path]]:
    """(name inside python311.zip, source) of every standard-library module bundled."""
    root = Path(sysconfig.get_path("stdlib"))
    out = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root)
        if rel.parts[0] in STDLIB_EXCLUDED or "__pycache__" in rel.parts \
                or "tests" in rel.parts or rel.parts[0].startswith("_sysconfigdata"):
            continue
        out.append((rel.as_posix(), path))
    sysconfigdata = root / f"{sysconfig._get_sysconfigdata_name()}.py"  # sysconfig needs it
    out.append((sysconfigdata.name, sysconfigdata))
    return out


def _dynload_files() -> list[Path]:
    folder = Path(sysconfig.get_path("stdlib")) / "lib-dynload"
    return sorted(p for p in folder.glob("*.so")
                  if not p.name.startswith(DYNLOAD_EXCLUDED_PREFIXES))


def _numpy_files() -> list[tuple[str, Path]]:
    """(name under site-packages, source) of numpy and its wheel's bundled libraries."""
    root = _numpy_root()
    site = root.parent
    out = []
    for folder in (root, site / "numpy.libs"):
        for path in sorted(folder.rglob("*")):
            rel = path.relative_to(folder)
            if not path.is_file() or path.name.endswith(NUMPY_EXCLUDED_SUFFIXES):
                continue
            if any(d in NUMPY_EXCLUDED_DIRS for d in rel.parts[:-1]) \
                    or any("/".join(rel.parts[:i]) in NUMPY_EXCLUDED_DIRS
                           for i in range(2, len(rel.parts))):
                continue
            out.append((path.relative_to(site).as_posix(), path))
    return out


def _system_library(name: str) -> Path:
    """Where the dynamic linker finds ``name`` (``ldconfig -p``)."""
    proc = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True)
    for line in proc.stdout.splitlines():
        parts = line.strip().split(" => ")
        if len(parts) == 2 and parts[0].split()[0] == name and "x86-64" in parts[0]:
            return Path(parts[1])
    raise RuntimeBundleError(f"the bundled binaries link {name}, which ldconfig -p does not "
                             "find on this machine")


def _licence_of(library: Path) -> tuple[str, bytes]:
    """(package, licence text) of a system library, from its Debian package's copyright."""
    for candidate in (library, library.resolve()):
        for path in (str(candidate), str(candidate).replace("/usr/lib/", "/lib/", 1)):
            proc = subprocess.run(["dpkg-query", "-S", path], capture_output=True, text=True)
            if proc.returncode == 0:
                package = proc.stdout.split(":", 1)[0].strip()
                copyright_file = Path("/usr/share/doc") / package / "copyright"
                if copyright_file.is_file():
                    return package, copyright_file.read_bytes()
    raise RuntimeBundleError(f"cannot find the licence of {library} (no Debian package owns "
                             "it): a portable FMU must carry the licence of every library")


def _strip(data: bytes, name: str) -> bytes:
    """``data`` (an ELF file) without its debugging information and static symbol table."""
    strip = shutil.which("strip")
    if strip is None:
        raise RuntimeBundleError("building a portable FMU needs `strip` (binutils)")
    with tempfile.TemporaryDirectory(prefix="sftc_strip_") as tmp:
        f = Path(tmp) / name
        f.write_bytes(data)
        proc = subprocess.run([strip, "--strip-unneeded", str(f)], capture_output=True,
                              text=True)
        if proc.returncode != 0:
            raise RuntimeBundleError(f"strip {name} failed: {proc.stderr.strip()}")
        return f.read_bytes()


# Compiles (name, source path) pairs read as JSON from stdin into unchecked-hash byte code
# (PEP 552: the runtime's sources never change), written to the folder argv[1] as <i>.pyc.
_COMPILER = """
import importlib._bootstrap_external as bx, importlib.util, json, pathlib, sys
for i, (name, path) in enumerate(json.load(sys.stdin)):
    data = pathlib.Path(path).read_bytes()
    code = compile(data, name, "exec", dont_inherit=True, optimize=0)
    pyc = bx._code_to_hash_pyc(code, importlib.util.source_hash(data), checked=False)
    (pathlib.Path(sys.argv[1]) / f"{i}.pyc").write_bytes(pyc)
"""


def _pycs(sources: list[tuple[str, Path]]) -> list[bytes]:
    """Byte code of every source, compiled in a fresh interpreter with a fixed hash seed:
    marshal's output depends on the set order and reference counts of the compiling
    process, and the runtime's digest must depend on its sources only."""
    with tempfile.TemporaryDirectory(prefix="sftc_pyc_") as tmp:
        proc = subprocess.run([sys.executable, "-I", "-c", _COMPILER, tmp],
                              input=json.dumps([(n, str(p)) for n, p in sources]),
                              capture_output=True, text=True,
                              env={"PYTHONHASHSEED": "0", "PATH": os.environ.get("PATH", "")})
        if proc.returncode != 0:
            raise RuntimeBundleError(f"compiling the runtime's byte code failed: "
                                     f"{proc.stderr.strip()[-800:]}")
        return [(Path(tmp) / f"{i}.pyc").read_bytes() for i in range(len(sources))]


def _stdlib_zip() -> bytes:
    """The standard library as byte code in one zip, stored (the FMU deflates it)."""
    import io

    sources = _stdlib_files()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        for (name, _), pyc in zip(sources, _pycs(sources)):
            z.writestr(zipfile.ZipInfo(name[:-3] + ".pyc", _ZIP_DATE), pyc)
    return buf.getvalue()


def _files() -> tuple[dict[str, bytes], dict[str, bytes], list[str]]:
    """(runtime files by name under PREFIX, licences by file name, preloaded libraries)."""
    files: dict[str, bytes] = {}
    lib = libpython()
    files[f"lib/{lib.name}"] = _strip(lib.read_bytes(), lib.name)
    files[STDLIB_ZIP] = _stdlib_zip()
    for path in _dynload_files():
        files[f"{DYNLOAD}/{path.name}"] = _strip(path.read_bytes(), path.name)
    numpy_files = _numpy_files()
    for name, path in numpy_files:  # not stripped: the wheel's tools laid its ELF out
        files[f"{SITE}/{name}"] = path.read_bytes()
    sources = [(n, p) for n, p in numpy_files if n.endswith(".py")]
    for (name, _), pyc in zip(sources, _pycs(sources)):
        folder, _, file = name.rpartition("/")
        files[f"{SITE}/{folder}/__pycache__/{file[:-3]}.{sys.implementation.cache_tag}.pyc"] = pyc
    licences = {"python.txt": (Path(sysconfig.get_path("stdlib")) / "LICENSE.txt").read_bytes()}
    dist = next(_numpy_root().parent.glob("numpy-*.dist-info"), None)
    numpy_licence = next(dist.rglob("LICENSE*"), None) if dist else None
    if numpy_licence is None:
        raise RuntimeBundleError("numpy's licence (its dist-info LICENSE.txt) is missing")
    licences["numpy.txt"] = numpy_licence.read_bytes()  # names OpenBLAS, LAPACK, GCC runtime
    import pythonfmu  # its library and Python code are in every FMU

    pfmu = next(Path(pythonfmu.__file__).parent.parent.glob("pythonfmu-*.dist-info"), None)
    pfmu_licence = next(pfmu.rglob("LICENSE*"), None) if pfmu else None
    if pfmu_licence is None:
        raise RuntimeBundleError("pythonfmu's licence (its dist-info LICENSE) is missing")
    licences["pythonfmu.txt"] = pfmu_licence.read_bytes()
    # libraries the bundled binaries link that neither glibc nor the bundle provides
    provided = {Path(n).name for n in files}
    preload: list[str] = []
    todo = [n for n in files if n.endswith(".so") or ".so." in n]
    while todo:
        name = todo.pop()
        for soname in elf_versions.needed_libraries(files[name], name):
            if soname in provided or soname.startswith(SYSTEM_LIBRARIES):
                continue
            path = _system_library(soname)
            package, text = _licence_of(path)
            files[f"lib/{soname}"] = _strip(path.read_bytes(), soname)
            licences[f"{package}.txt"] = text
            provided.add(soname)
            preload.append(f"lib/{soname}")
            todo.append(f"lib/{soname}")
    return files, licences, sorted(preload)


def _key() -> str:
    """What the cached runtime archive depends on: this module, the Python, numpy."""
    h = hashlib.sha256(Path(__file__).read_bytes() + sys.version.encode())
    for path in [libpython(), *(p for _, p in _numpy_files()), *_dynload_files()]:
        st = path.stat()
        h.update(f"{path}|{st.st_size}|{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def digest_of(files: dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    return h.hexdigest()


def config_text(digest: str, preload: list[str]) -> str:
    """``python-runtime.txt`` of a portable FMU: paths relative to the bundled runtime."""
    lines = ["# Python runtime bundled in this FMU (`semiactive-ftc build --portable`): the",
             "# loader copies binaries/linux64/python/ into a per-user cache named after the",
             "# digest and starts it there, isolated from PYTHONHOME and PYTHONPATH",
             "bundled=python", f"digest={digest}", f"version={VERSION}",
             f"libpython=lib/{libpython().name}"]
    lines += [f"preload={p}" for p in preload]
    lines += [f"path={p}" for p in (STDLIB_ZIP, DYNLOAD, SITE)]
    return "\n".join(lines) + "\n"


def bundle() -> RuntimeBundle:
    """The runtime of the building Python, collected once (cached under build/portable)."""
    key = _key()
    archive = CACHE / f"runtime-{key}.zip"
    meta = CACHE / f"runtime-{key}.json"
    if not (archive.is_file() and meta.is_file()):
        files, licences, preload = _files()
        digest = digest_of(files)
        CACHE.mkdir(parents=True, exist_ok=True)
        partial = archive.with_name(f"{archive.name}.{os.getpid()}.partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
            for name in sorted(files):
                zi = zipfile.ZipInfo(PREFIX + name, _ZIP_DATE)
                zi.external_attr = (0o755 if ".so" in name else 0o644) << 16
                zi.compress_type = zipfile.ZIP_DEFLATED
                z.writestr(zi, files[name], compresslevel=9)
            for name in sorted(licences):
                zi = zipfile.ZipInfo(f"documentation/licenses/{name}", _ZIP_DATE)
                z.writestr(zi, licences[name], zipfile.ZIP_DEFLATED)
        fl = elf_versions.floor((PREFIX + n, d) for n, d in files.items()
                                if elf_versions.is_elf(d))
        meta_partial = meta.with_name(f"{meta.name}.{os.getpid()}.partial")
        meta_partial.write_text(json.dumps({
            "digest": digest, "config": config_text(digest, preload),
            "floor": {"highest": fl.highest, "bounded_by": fl.bounded_by},
            "size": sum(len(d) for d in files.values())}, indent=1))
        os.replace(partial, archive)
        os.replace(meta_partial, meta)
    m = json.loads(meta.read_text())
    return RuntimeBundle(archive, m["digest"], m["config"],
                         elf_versions.Floor(m["floor"]["highest"], m["floor"]["bounded_by"]),
                         m["size"])
