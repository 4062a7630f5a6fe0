"""What a portable FMU costs (``build --portable``), not a test.

    .venv/bin/python benchmarks/bench_portable.py [--repeat 5]

* sizes: every portable and normal FMU, the portable bump SSP, and the bundled runtime by
  part (deflated and unpacked), with what a smaller FMU would leave out;
* unzip: extracting one FMU with zipfile (what fmpy does; C hosts use minizip or libzip),
  portable and normal alternating;
* instantiation: QuarterCar then RoadProfile in one process of the C host
  tests/c_host/two_fmus.c (fmi2Instantiate's wall time of each), for the normal FMUs
  (the building Python, found at its recorded paths), the portable ones with a cold
  runtime cache (the first FMU copies its runtime into it) and with a warm one;
  alternating, medians.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmus import DEFAULT_OUT, DEFAULT_PORTABLE_OUT, runtime_bundle  # noqa: E402
from fmus.build import SPECS, build_all  # noqa: E402
from master.interop import ssp  # noqa: E402
from master.interop.hosts import clean_env  # noqa: E402

MB = 1e6
PARTS = (("libpython", "lib/libpython"), ("standard library (zip)", runtime_bundle.STDLIB_ZIP),
         ("lib-dynload", runtime_bundle.DYNLOAD),
         ("OpenBLAS", runtime_bundle.SITE + "/numpy.libs/libscipy_openblas"),
         ("gfortran + quadmath", runtime_bundle.SITE + "/numpy.libs/lib"),
         ("numpy (code, extensions)", runtime_bundle.SITE + "/numpy/"),
         ("libffi + zlib", "lib/lib"))


def sizes() -> None:
    print("## Sizes (MB = 1e6 bytes)\n")
    print("| FMU | portable | normal |\n|---|---|---|")
    for s in SPECS:
        p, n = DEFAULT_PORTABLE_OUT / f"{s.model}.fmu", DEFAULT_OUT / f"{s.model}.fmu"
        print(f"| {s.model} | {p.stat().st_size / MB:.2f} | {n.stat().st_size / MB:.2f} |")
    with tempfile.TemporaryDirectory() as tmp:
        bump = ssp.export("bump", "ftc", Path(tmp) / "b.ssp", DEFAULT_PORTABLE_OUT)
        normal = ssp.export("bump", "ftc", Path(tmp) / "n.ssp", DEFAULT_OUT)
        print(f"| bump_ftc.ssp (5 FMUs) | {bump.stat().st_size / MB:.2f} | "
              f"{normal.stat().st_size / MB:.2f} |")
    with zipfile.ZipFile(DEFAULT_PORTABLE_OUT / "QuarterCar.fmu") as z:
        infos = z.infolist()
    print("\n| part of QuarterCar.fmu | deflated | unpacked |\n|---|---|---|")
    seen: set[str] = set()
    total_c = total_u = 0
    for label, start in PARTS:
        mine = [i for i in infos if i.filename.startswith(runtime_bundle.PREFIX + start)
                and i.filename not in seen]
        seen |= {i.filename for i in mine}
        c, u = sum(i.compress_size for i in mine), sum(i.file_size for i in mine)
        total_c, total_u = total_c + c, total_u + u
        print(f"| {label} | {c / MB:.2f} | {u / MB:.2f} |")
    rest = [i for i in infos if i.filename not in seen]
    c, u = sum(i.compress_size for i in rest), sum(i.file_size for i in rest)
    print(f"| the FMU itself (model code, pythonfmu, loader, documentation, licences) | "
          f"{c / MB:.2f} | {u / MB:.2f} |")
    print(f"| total | {(total_c + c) / MB:.2f} | {(total_u + u) / MB:.2f} |\n")


def _median_time(fn, repeat: int) -> float:
    return statistics.median(fn() for _ in range(repeat))


def unzip_times(repeat: int) -> None:
    def once(fmu: Path) -> float:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            with zipfile.ZipFile(fmu) as z:
                z.extractall(tmp)
            return time.perf_counter() - t0

    rows = {"portable": [], "normal": []}
    for _ in range(repeat):
        rows["portable"].append(once(DEFAULT_PORTABLE_OUT / "FafeEstimator.fmu"))
        rows["normal"].append(once(DEFAULT_OUT / "FafeEstimator.fmu"))
    print("## Unzip (FafeEstimator.fmu, zipfile.extractall, median of "
          f"{repeat})\n\n| FMU | s |\n|---|---|")
    for k, v in rows.items():
        print(f"| {k} | {statistics.median(v):.3f} |")
    print()


def _host(tmp: Path) -> Path:
    exe = tmp / "two_fmus"
    subprocess.run(["gcc", "-std=c11", "-O1", "-o", str(exe),
                    str(ROOT / "tests" / "c_host" / "two_fmus.c"), "-ldl"], check=True)
    return exe


def _instantiate(exe: Path, folder: Path, work: Path, **env: str) -> tuple[float, float]:
    from fmpy import read_model_description

    args = []
    for model, var in (("QuarterCar", "zs"), ("RoadProfile", "zr")):
        d = work / model
        shutil.rmtree(d, ignore_errors=True)
        with zipfile.ZipFile(folder / f"{model}.fmu") as z:
            z.extractall(d)
        for p in (d / "binaries" / "linux64").rglob("*.so*"):
            p.chmod(0o755)
        vr = next(v.valueReference for v in read_model_description(str(d)).modelVariables
                  if v.name == var)
        args += [model, str(d), str(vr)]
    r = subprocess.run([str(exe), *args], env=clean_env(**env), capture_output=True,
                       text=True, check=True)
    t = dict(ln.split()[1:3] for ln in r.stdout.splitlines() if ln.startswith("TIME "))
    return float(t["first"]), float(t["second"])


def instantiation_times(repeat: int) -> None:
    cases = {"normal": [], "portable, cold cache (copies the runtime)": [],
             "portable, warm cache": []}
    with tempfile.TemporaryDirectory(prefix="bench_portable_") as tmp:
        tmp = Path(tmp)
        exe = _host(tmp)
        warm = tmp / "warm-home"
        warm.mkdir()
        _instantiate(exe, DEFAULT_PORTABLE_OUT, tmp, HOME=str(warm))
        for k in range(repeat):
            home = tmp / f"home{k}"
            home.mkdir()
            cases["normal"].append(_instantiate(exe, DEFAULT_OUT, tmp, HOME=str(home)))
            cases["portable, cold cache (copies the runtime)"].append(
                _instantiate(exe, DEFAULT_PORTABLE_OUT, tmp, HOME=str(home)))
            cases["portable, warm cache"].append(
                _instantiate(exe, DEFAULT_PORTABLE_OUT, tmp, HOME=str(warm)))
            shutil.rmtree(home)
    print(f"## fmi2Instantiate in a C host (median of {repeat}, s)\n")
    print("| FMUs | first (starts Python) | second |\n|---|---|---|")
    for k, v in cases.items():
        print(f"| {k} | {statistics.median(a for a, _ in v):.3f} | "
              f"{statistics.median(b for _, b in v):.3f} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    build_all(DEFAULT_OUT)
    build_all(DEFAULT_PORTABLE_OUT, portable=True)
    sizes()
    unzip_times(args.repeat)
    instantiation_times(args.repeat)


if __name__ == "__main__":
    main()
