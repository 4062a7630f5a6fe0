"""The paper's bump (section 5) built with the Python API, run and plotted.

Five FMU instances (road, fault, plant, estimator, controller) connected into one system,
run twice with a 50 % damper leak, LPV nominal and LPV-FTC, with the fixed-step
Gauss-Seidel master; prints the peak body displacement of each run and writes a figure.

    .venv/bin/python examples/bump_python_api.py [--out FILE.png] [--fmus DIR]

The figure goes to results/examples/bump_api.png under the current folder unless --out
names another file (results/ is ignored by git: the example never adds files to a
checkout).

Without --fmus it builds the FMUs into build/fmus/ (stale ones only) and uses those.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # draws into a file: no display, no pyplot

from fmus import DEFAULT_OUT, build_all
from master import Connection, Instance, System, simulate


def bump_system(fmus: Path, fault_tolerant: bool, alpha: float) -> System:
    """The closed loop of docs/interfaces.md, configuration 2, as a System."""
    instances = [  # the Gauss-Seidel master steps them in this order
        Instance("plant", fmus / "QuarterCar.fmu"),
        Instance("estimator", fmus / "FafeEstimator.fmu"),
        Instance("controller", fmus / "LpvFtcController.fmu",
                 {"fault_tolerant": fault_tolerant}),
        Instance("road", fmus / "RoadProfile.fmu", {"bump_height": 0.03, "bump_start": 1.0}),
        Instance("fault", fmus / "FaultProfile.fmu", {"shape": 1, "alpha0": alpha}),
    ]
    c = Connection  # output "instance.variable" -> input "instance.variable"
    connections = [
        c("road.zr", "plant.zr"), c("road.zr_dot", "plant.zr_dot"),
        c("fault.alpha", "plant.alpha"),
        c("plant.zdef", "estimator.zdef"), c("plant.zdef_dot", "estimator.zdef_dot"),
        c("controller.F_req", "estimator.F_req"),
        *(c(f"plant.{v}", f"controller.{v}") for v in ("zs", "zs_dot", "zus", "zus_dot")),
        c("road.zr", "controller.zr"),  # the state feedback needs zus - zr
        c("estimator.alpha_hat", "controller.alpha_hat"),
        c("controller.F_req", "plant.F_req"),
    ]
    # Every connected output is recorded; ask for other outputs by name.
    return System("ftc" if fault_tolerant else "nominal", instances, connections,
                  outputs=["plant.zs_ddot"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/examples/bump_api.png",
                        help="figure (default %(default)s)")
    parser.add_argument("--fmus", default=None, help="folder of the FMUs (default: build "
                        "them into build/fmus/)")
    args = parser.parse_args()
    fmus = Path(args.fmus) if args.fmus else DEFAULT_OUT
    if args.fmus is None:
        build_all(DEFAULT_OUT)

    fig = Figure(figsize=(8, 6))
    ax_zs, ax_alpha = fig.subplots(2, 1, sharex=True)
    for fault_tolerant, label in ((False, "LPV nominal"), (True, "LPV-FTC")):
        res = simulate(bump_system(fmus, fault_tolerant, alpha=0.5), stop_time=6.0, step=1e-3)
        t = res["time"]
        print(f"{label}: peak |zs| = {np.max(np.abs(res['plant.zs'])):.5f} m, "
              f"alpha_hat(6 s) = {res['estimator.alpha_hat'][-1]:.4f}")
        ax_zs.plot(t, res["plant.zs"], label=label)
        ax_alpha.plot(t, res["estimator.alpha_hat"], label=f"alpha_hat, {label}")
    ax_alpha.axhline(0.5, color="k", ls=":", label="true alpha")
    ax_zs.set_ylabel("body displacement zs (m)")
    ax_alpha.set_ylabel("damper efficiency (dimensionless)")
    ax_alpha.set_xlabel("time (s)")
    for ax in (ax_zs, ax_alpha):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    fig.suptitle("3 cm bump at 30 km/h, 50 % damper leak")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
