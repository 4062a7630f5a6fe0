"""Memory growth over FMU lifecycles, not a test.

    .venv/bin/python benchmarks/bench_lifecycle.py [--cycles 500] [--steps 100]

For every FMU, in one process, three loops of N cycles, each cycle running `--steps`
communication steps of 1 ms:

* fresh:  extract the FMU into a new folder, load, instantiate, run, terminate, free
          (what a naive master does for every run);
* reused: the same extracted folder every cycle, instantiate, run, terminate, free;
* reset:  one instance, fmi2Reset between runs (what a master should do for repeats).

Reports the resident-memory growth per cycle (median over the second half of the loop,
so one-time imports and caches do not count) and the total.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def rss_kib() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def _run(fmu: FMU2Slave, steps: int) -> None:
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(steps):
        fmu.doStep(k * 1e-3, 1e-3)


def _growth(samples: list[int]) -> tuple[float, int]:
    half = samples[len(samples) // 2:]
    per = statistics.median(b - a for a, b in zip(half, half[1:])) if len(half) > 1 else 0
    return per, samples[-1] - samples[0]


def lifecycle(path: Path, cycles: int, steps: int) -> dict[str, tuple[float, int]]:
    md = read_model_description(str(path))
    ident = md.coSimulation.modelIdentifier

    def cycle(folder: str, name: str) -> None:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=ident,
                        instanceName=name)
        fmu.instantiate()
        _run(fmu, steps)
        fmu.terminate()
        fmu.freeInstance()

    out = {}
    folders = [extract(str(path)) for _ in range(cycles)]  # "fresh": one per cycle
    rss = []
    for i, folder in enumerate(folders):
        cycle(folder, f"fresh{i}")
        rss.append(rss_kib())
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
    out["fresh"] = _growth(rss)

    folder = extract(str(path))
    rss = []
    for i in range(cycles):
        cycle(folder, f"reused{i}")
        rss.append(rss_kib())
    out["reused"] = _growth(rss)

    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=ident,
                    instanceName="r")
    fmu.instantiate()
    rss = []
    for _ in range(cycles):
        _run(fmu, steps)
        fmu.terminate()
        fmu.reset()
        rss.append(rss_kib())
    fmu.freeInstance()
    shutil.rmtree(folder, ignore_errors=True)
    out["reset"] = _growth(rss)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=500)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--fmus", default="build/fmus")
    args = ap.parse_args()
    from fmus.build import SPECS, build_all

    build_all(Path(args.fmus))
    print(f"{args.cycles} cycles of {args.steps} steps each; RSS growth per cycle (median of "
          f"the second half) and total, KiB")
    print("| FMU | fresh extract: per cycle / total | reused folder | fmi2Reset |")
    print("|---|---|---|---|")
    for spec in SPECS:
        r = lifecycle(Path(args.fmus) / f"{spec.model}.fmu", args.cycles, args.steps)
        cells = [f"{r[k][0]:.1f} / {r[k][1]}" for k in ("fresh", "reused", "reset")]
        print(f"| {spec.model} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
