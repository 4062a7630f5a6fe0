"""Labels, folder names and the summary of ``run``, read from what the runs use."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from master.app import summary
from master.app.commands.run import default_out, variant
from master.scenarios import bump_runs, labels, rough_runs


def _system(fmu_dir, **fault):
    run = bump_runs(fmu_dir)[0]
    run.system.instance("fault").start_values.update(fault)
    return run.system


def test_fault_and_road_in_words(fmu_dir):
    assert labels.fault_text(_system(fmu_dir)) == "alpha = 0.5"
    assert labels.fault_title(_system(fmu_dir)) == "50 % oil leak, alpha = 0.5"
    assert labels.fault_title(_system(fmu_dir, alpha0=1.0)) == "healthy damper, alpha = 1"
    assert labels.fault_text(_system(fmu_dir, shape=2, alpha1=0.3, t0=2.0)) == \
        "alpha 0.5 -> 0.3 at 2 s"
    assert labels.fault_text(_system(fmu_dir, shape=3, alpha1=0.3, t0=1.0, t1=4.0)) == \
        "alpha 0.5 -> 0.3 over [1, 4] s"
    assert labels.fault_text(_system(fmu_dir, shape=4, alpha0=1.0, alpha1=0.3)) == \
        "alpha 1 <-> 0.3 every 60 s"  # the FMU's default period, 120 s
    assert math.isnan(labels.constant_alpha(_system(fmu_dir, shape=2)))  # it varies
    assert labels.constant_alpha(_system(fmu_dir)) == 0.5
    assert labels.road_text(_system(fmu_dir)) == "3 cm bump at 30 km/h"
    assert labels.road_text(rough_runs(fmu_dir)[0].system) == "ISO 8608 D at 30 km/h"


def test_start_values_equal_to_the_defaults_are_not_listed(fmu_dir):
    nominal, ftc = bump_runs(fmu_dir)[:2]
    assert labels.non_defaults(ftc.system) == {"fault.alpha0": 0.5}
    assert labels.non_defaults(nominal.system) == {"controller.fault_tolerant": False,
                                                    "fault.alpha0": 0.5}


def _args(**kw) -> argparse.Namespace:
    base = dict(scenario="bump", algorithm="gauss-seidel", order="declared", step=1e-3,
                stop=None)
    return argparse.Namespace(**{**base, **kw})


def test_a_variant_has_a_folder_of_its_own_and_always_the_same():
    assert default_out(_args()) == Path("results/bump")
    assert default_out(_args(algorithm="jacobi", order="derived")) == \
        Path("results/bump_jacobi_derived")
    given = {"road.speed": 60.0, "fault.alpha0": 0.7, "ftc_healthy:fault.alpha0": 0.9}
    assert default_out(_args(step=5e-4, stop=3.0), given) == Path(
        "results/bump_step=0.0005_stop=3_fault.alpha0=0.7_ftc_healthy-fault.alpha0=0.9"
        "_road.speed=60")
    assert variant(_args(), {"*:fault.alpha0": 0.7}) == ["all-fault.alpha0=0.7"]
    long = {f"estimator.sigma_alpha_target{i}": 0.123456 for i in range(5)}
    name = default_out(_args(), long).name
    assert len(name) <= 100 and name != default_out(_args(), dict(list(long.items())[:4])).name


def test_summary_is_five_lines_with_the_headline(tmp_path):
    runs = {"nominal": {"peak_zs": 0.036, "peak_zdef": 0.0242, "rms_zs_ddot": 0.475},
            "ftc": {"peak_zs": 0.0356, "peak_zdef": 0.024, "rms_zs_ddot": 0.474,
                    "alpha_hat_final": 0.5008, "alpha_hat_settle_time": 2.1,
                    "alpha_hat_mae": 0.0009}}
    (tmp_path / "metrics.json").write_text(json.dumps(
        {"scenario": "bump", "configuration": "paper", "overrides": ["road.speed=60"],
         "runs": runs}))
    out = summary.lines(tmp_path, ["ftc.csv", "fig5.png", "fig6.png"], {"ftc": 0.5})
    assert len(out) == 5
    assert out[0] == "bump (paper configuration), 2 runs, --set road.speed=60"
    assert out[2].startswith("ftc vs nominal: peak |zs| -1.11 %")
    assert "(true 0.5), within 0.05 from 2.1 s" in out[3]
    assert out[4] == f"results in {tmp_path}/: 2 runs (CSV + JSON), metrics.json, " \
        "metrics.md, 2 figures"
