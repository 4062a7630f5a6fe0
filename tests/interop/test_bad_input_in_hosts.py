"""Bad input in third-party hosts: no crash, and no silent wrong answer.

Each host runs in a subprocess (master.interop.hosts.run_isolated), so a segfault or abort is a
test failure. The FMUs answer a bad parameter or input with fmi2Discard; what the host
does with it is the host's choice:

* libcosim stops the run ("Step not complete") and logs the FMU's own message;
* Ecos (ecospy and the ecos CLI) ignores the status and steps on. After a persistent
  error (an invalid parameter) the FMU outputs NaN, so the failure shows in the results
  instead of a plausible car at rest. A step discarded for a bad input keeps the outputs
  at t, as FMI 2.0 requires: Ecos then records a plant frozen from the failure on.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from master.interop import hosts as interop
from master.interop import ssp

pytestmark = pytest.mark.interop

BAD = {
    "negative_mass": ("plant", "ms", -315.0),
    "huge_damping_request": ("controller", "c", 1e9),  # F_req leaves its range at the bump
}


@pytest.fixture(scope="module")
def bad_ssps(tmp_path_factory, fmu_dir) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("bad")
    paths = {}
    for key, (inst, var, value) in BAD.items():
        system = ssp.scenario_system("passive_c0", "ftc", fmu_dir)
        system.instance(inst).start_values[var] = value
        paths[key] = ssp.write(system, out / f"{key}.ssp", 1e-3, 2.0)
    return paths


@pytest.mark.parametrize("key", sorted(BAD))
def test_libcosim_stops_cleanly(bad_ssps, key):
    with pytest.raises(interop.InteropError) as e:
        interop.run_isolated("libcosim", bad_ssps[key], ["plant.zs"])
    msg = str(e.value)
    assert "exited with status 1" in msg and "killed by signal" not in msg
    assert "plant: Step not complete" in msg


@pytest.mark.parametrize("tool", ["ecospy", "ecos-cli"])
def test_ecos_shows_an_invalid_parameter_as_nan(bad_ssps, tool):
    res = interop.run_isolated(tool, bad_ssps["negative_mass"], ["plant.zs", "plant.F_sa"])
    assert np.all(np.isnan(res["plant.zs"])) and np.all(np.isnan(res["plant.F_sa"]))


def test_ecos_cli_ignores_a_discarded_step_without_crashing(bad_ssps):
    # its 6-decimal CSV cannot show where the plant froze (zs ~ 1e-7 m then)
    res = interop.run_isolated("ecos-cli", bad_ssps["huge_damping_request"], ["plant.zs"])
    assert np.all(np.isfinite(res["plant.zs"])) and res["time"][-1] == 2.0


def test_ecospy_ignores_a_discarded_step_without_crashing(bad_ssps):
    res = interop.run_isolated("ecospy", bad_ssps["huge_damping_request"], ["plant.zs"])
    t, zs = res["time"], res["plant.zs"]
    assert np.all(np.isfinite(zs))
    moving = np.flatnonzero(np.diff(zs) != 0.0)
    t_frozen = t[moving[-1] + 1]
    assert 1.0 < t_frozen < 1.5  # the plant refuses every step once F_req leaves its range
    assert np.all(zs[moving[-1] + 1:] == zs[-1]) and t[-1] == 2.0
