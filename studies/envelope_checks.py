"""The acceptance checks of the fidelity envelope on a sweep's table: the FMUs in the loop.

Reads the table ``semiactive-ftc sweep sweeps/envelope.toml`` writes (``runs.parquet``) and
checks what studies/fidelity_envelope.py checks in process, as far as the table's metrics
go (``fmus.metrics``: alpha_hat's false-alarm share, its mean error over the second half, J
from RMS zs_ddot, peak zdef and RMS tyre force against the healthy passive c0 car on the
same road, speed, seed and load):

* healthy, declared sensors: alpha_hat < 0.9 for at most 1 % of the run (start-up
  included), standstill rows too; the undeclared rows reported;
* faulty, declared sensors, constant faults: mean |alpha_hat - alpha| over the second half
  <= 0.03;
* faulty: J_FTC <= 1.005 J_nominal and the oracle's J likewise; healthy: FTC within 1 %
  of nominal;
* the events' healthy LPV car: J <= 1.02 x c0.

    .venv/bin/python studies/envelope_checks.py [results/envelope/sweep/runs.parquet]
        [--spec sweeps/envelope.toml]

prints the checks as markdown, every miss listed, over the table's runs of that spec (a
table keeps the runs of every spec it was written with, told apart by its ``spec``
column).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pyarrow.parquet as pq

from fmus.metrics import performance_index
from master.sweep import spec as sweep_spec

ROOT = Path(__file__).resolve().parents[1]
CONSTANT = ("0.7", "0.5", "0.3")


def _where(r: dict) -> tuple:
    return r["road"], r["speed"], r["seed"], r.get("load", "1")


def _point(r: dict, **change) -> tuple:
    r = {**r, **change}
    return (*_where(r), r.get("sensors", "x1"), r["fault"], r["mode"])


def _check(title: str, rows: list, ok, value, fmt: str) -> list[str]:
    misses = [r for r in rows if not ok(r)]
    if not rows:
        return [f"- **{title}**: no rows"]
    worst = max(rows, key=value)
    out = [f"- **{title}**: {len(rows) - len(misses)} of {len(rows)} rows pass; worst "
           f"{value(worst):{fmt}} ({_name(worst)})"]
    return out + [f"  - miss: {_name(r)}: {value(r):{fmt}}" for r in misses[:20]]


def _name(r: dict) -> str:
    return (f"{r['road']} {r['speed']} km/h s{r['seed']} {r.get('sensors', 'x1')} load "
            f"{r.get('load', '1')} fault {r['fault']} {r['mode']}")


def checks(rows: list[dict]) -> list[str]:
    """The checks as markdown lines."""
    rows = [r for r in rows if r.get("status") == "ok"]
    by = {_point(r): r for r in rows}
    ref = {_where(r): r for r in rows if r["mode"] == "passive-c0" and r["fault"] == "1"}
    for r in rows:
        if r["mode"] != "passive-c0" and _where(r) in ref:
            r["J"] = performance_index(r, ref[_where(r)])["J"]
    ftc = [r for r in rows if r["mode"] == "ftc"]
    declared = [r for r in ftc if "undeclared" not in r.get("sensors", "x1")]
    undeclared = [r for r in ftc if "undeclared" in r.get("sensors", "x1")]
    healthy = [r for r in declared if r["fault"] == "1"]
    out = _check("healthy, declared sensors: alpha_hat < 0.9 for <= 1 % of the run", healthy,
                 lambda r: r["alpha_hat_false_alarm"] <= 0.01,
                 lambda r: r["alpha_hat_false_alarm"], ".4f")
    out += _check("healthy, undeclared noise: share of the run with alpha_hat < 0.9",
                  [r for r in undeclared if r["fault"] == "1"],
                  lambda r: r["alpha_hat_false_alarm"] <= 0.01,
                  lambda r: r["alpha_hat_false_alarm"], ".4f")
    out += _check("faulty, declared, constant: |alpha_hat - alpha| over the second half "
                  "<= 0.03", [r for r in declared if r["fault"] in CONSTANT
                              and r["road"] != "flat"],
                  lambda r: r["alpha_hat_mae"] <= 0.03, lambda r: r["alpha_hat_mae"], ".4f")
    for mode in ("ftc", "oracle-ftc"):
        pairs = [(r, by.get(_point(r, mode="nominal"))) for r in rows
                 if r["mode"] == mode and r["fault"] != "1" and "J" in r]
        pairs = [(r, n) for r, n in pairs if n is not None and "J" in n]
        for r, n in pairs:
            r["J_ratio"] = r["J"] / n["J"]
        out += _check(f"faulty: J_{mode} <= 1.005 J_nominal", [r for r, _ in pairs],
                      lambda r: r["J_ratio"] <= 1.005, lambda r: r["J_ratio"], ".4f")
    pairs = [(r, by.get(_point(r, mode="nominal"))) for r in ftc if r["fault"] == "1"
             and "J" in r]
    for r, n in pairs:
        if n is not None and "J" in n:
            r["J_dev"] = abs(r["J"] / n["J"] - 1.0)
    out += _check("healthy: |J_FTC / J_nominal - 1| <= 0.01",
                  [r for r, _ in pairs if "J_dev" in r], lambda r: r["J_dev"] <= 0.01,
                  lambda r: r["J_dev"], ".4f")
    events = [r for r in rows if r["mode"] == "nominal" and r["fault"] == "1" and "J" in r
              and r["road"] in ("pothole", "bump train")]
    out += _check("pothole and bump train: healthy LPV J <= 1.02 x c0", events,
                  lambda r: r["J"] <= 1.02, lambda r: r["J"], ".3f")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table", type=Path, nargs="?",
                    default=ROOT / "results" / "envelope" / "sweep" / "runs.parquet")
    ap.add_argument("--spec", type=Path, default=ROOT / "sweeps" / "envelope.toml")
    a = ap.parse_args()
    digest = sweep_spec.digest(sweep_spec.load(a.spec))
    rows = [r for r in pq.read_table(a.table).to_pylist() if r.get("spec") == digest]
    print(f"# Envelope checks on {len(rows)} FMU runs of {a.spec.name} ({a.table})\n")
    print("\n".join(checks(rows)))


if __name__ == "__main__":
    main()
