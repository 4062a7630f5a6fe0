"""FafeEstimator FMU: the fault estimator of section 3, in two modes.

``mode`` 1 (paper): the deflection-only adaptive observer (fmus/core/fafe.py), inputs zdef,
zdef_dot, F_req (noise-free plant signals: the paper's configuration).
``mode`` 2 (sensors): the estimator on what a car measures (fmus/core/fafe_sensors.py),
inputs zdef_m, zs_ddot_m, zus_ddot_m (the Sensors FMU) and F_req.
The inputs of the other mode are ignored. Every output but f_hat comes from the state only.
"""

from __future__ import annotations

from ..core import fafe_sensors
from ..core.fafe import TUNING, FafeEstimator
from ..core.fafe_sensors import SensorFafeEstimator
from ..core.sensors import SPEC, SPEC_DOC
from .base import FtcSlave, Var

PAPER, SENSORS = 1, 2
MODES = {PAPER: "paper", SENSORS: "sensors"}

# SI unit, meaning and allowed range of every tuning key of the paper-mode core.
_TUNING_DOC: dict[str, tuple[str, str, float | None, float | None]] = {
    "alpha0": ("1", "Initial estimate of the damper efficiency (both modes)", 0.0, 1.0),
    "gamma": ("1", "Paper mode: learning rate, initial (and largest) variance of the alpha "
              "estimate", 0.0, None),
    "q_alpha": ("1/s", "Paper mode: drift intensity of alpha (forgetting: how fast a fault "
                "may change)", 0.0, None),
    "q_road": ("m2/s", "Paper mode: intensity of the unknown road rate (flat-road model)",
               0.0, None),
    "r_zdef": ("m", "Paper mode: noise standard deviation of the zdef measurement at 1 kHz",
               0.0, None),
    "r_zdef_dot": ("m/s", "Paper mode: noise standard deviation of the zdef_dot measurement "
                   "at 1 kHz", 0.0, None),
    "z_gate": ("1", "Paper mode: detector threshold on the squared normalised output error: "
               "above it the road is flagged as moving (smooth-road filter in charge)",
               0.0, None),
    "t_hold": ("s", "Paper mode: how long the road flag holds after the last detection",
               0.0, None),
    "q_jerk": ("m2/s5", "Paper mode: road-jerk intensity of the smooth-road filter used "
               "while the road is flagged", 0.0, None),
}
# p_state0 (initial state spread, in m and m/s at once) stays a design constant.
_TUNING = tuple(k for k in TUNING if k != "p_state0")

# Sensors mode (fmus/core/fafe_sensors.py, fmus/core/damper_efficiency.py): the declared
# sensors (SPEC, the names the Sensors FMU and the controller share) and the design.
_SENSOR_DOC: dict[str, tuple[str, str, float | None, float | None]] = {
    "q_acc_bias": ("m2/s5", "Sensors mode: random-walk intensity of the accelerometers' "
                   "relative bias in the deflection-rate filter (0: a constant bias)",
                   0.0, None),
    "tau_washout": ("s", "Sensors mode: time constant below which zs_dot_hat and zs_hat "
                    "forget (absolute motion is not observable)", 0.0, None),
    "T_noise": ("s", "Sensors mode: window of the height-noise check (noise_ratio)",
                0.0, None),
    "noise_ratio_max": ("1", "Sensors mode: largest measured / declared height-noise "
                        "variance taken as the declared sensor (sensors_match); above it "
                        "nothing is learned", 1.0, None),
    "f_regression": ("Hz", "Sensors mode: low-pass cutoff of the body-balance regression",
                     0.0, None),
    "snr_zdef": ("1", "Sensors mode: in-band deflection power over the declared in-band "
                 "height noise, minus 1, above which the suspension is taken to move",
                 0.0, None),
    "snr_rate": ("1", "Sensors mode: in-band deflection-rate power over its declared "
                 "in-band error, minus 1, above which alpha is learned", 0.0, None),
    "zdef_gate_mass": ("m", "Sensors mode: deflection RMS over T_gate (declared noise "
                       "removed) above which the sprung mass is learned too", 0.0, None),
    "T_gate": ("s", "Sensors mode: window of the excitation measures", 0.0, None),
    "T_alpha": ("s", "Sensors mode: forgetting time of alpha while excited", 0.0, None),
    "T_mass": ("s", "Sensors mode: forgetting time of the sprung mass while excited",
               0.0, None),
    "T_offset": ("s", "Sensors mode: forgetting time of the acceleration offset", 0.0, None),
    "sigma_alpha0": ("1", "Sensors mode: prior standard deviation of alpha", 0.0, None),
    "sigma_alpha_max": ("1", "Sensors mode: bound on the standard deviation of alpha",
                        0.0, None),
    "sigma_alpha_target": ("1", "Sensors mode: alpha forgets only while more precise than "
                           "this", 0.0, None),
    "sigma_alpha_founded": ("1", "Sensors mode: alpha_hat follows the estimate only while "
                            "its standard deviation, the sprung mass's uncertainty included, "
                            "is at most this (else it keeps its last such value: the prior "
                            "at start-up)", 0.0, None),
    "sigma_mass0": ("1", "Sensors mode: prior relative standard deviation of the sprung "
                    "mass", 0.0, None),
    "sigma_mass_target": ("1", "Sensors mode: the mass forgets only while more precise "
                          "than this (relative)", 0.0, None),
    "sigma_offset0": ("m/s2", "Sensors mode: prior standard deviation of the acceleration "
                      "offset", 0.0, None),
}
_SENSOR_TUNING = tuple(k for k in fafe_sensors.DESIGN if k != "alpha0")
assert set(_SENSOR_TUNING) == set(_SENSOR_DOC)
_SENSOR_INPUTS = ("zdef_m", "zs_ddot_m", "zus_ddot_m")

VARIABLES = (
    (Var("mode", "parameter", "", "1 = paper (inputs zdef, zdef_dot, F_req: the "
         "deflection-only observer), 2 = sensors (inputs zdef_m, zs_ddot_m, zus_ddot_m, "
         "F_req: the body-balance estimator on what a car measures)", PAPER, min=1, max=2,
         type="Integer"),)
    + tuple(Var(name, "parameter", _TUNING_DOC[name][0], _TUNING_DOC[name][1], None,
                min=_TUNING_DOC[name][2], max=_TUNING_DOC[name][3]) for name in _TUNING)
    + tuple(Var(name, "parameter", *SPEC_DOC[name], min=0.0) for name in SPEC)
    + tuple(Var(name, "parameter", _SENSOR_DOC[name][0], _SENSOR_DOC[name][1], None,
                min=_SENSOR_DOC[name][2], max=_SENSOR_DOC[name][3])
            for name in _SENSOR_TUNING)
    + (
        Var("zdef", "input", "m", "Paper mode: suspension deflection zs - zus (y1)", 0.0,
            min=-1.0, max=1.0),
        Var("zdef_dot", "input", "m/s", "Paper mode: suspension deflection rate (y2)", 0.0,
            min=-100.0, max=100.0),
        Var("zdef_m", "input", "m", "Sensors mode: measured suspension deflection (height "
            "sensor)", 0.0, min=-1.0, max=1.0),
        Var("zs_ddot_m", "input", "m/s2", "Sensors mode: measured body acceleration", 0.0,
            min=-1000.0, max=1000.0),
        Var("zus_ddot_m", "input", "m/s2", "Sensors mode: measured wheel acceleration", 0.0,
            min=-1000.0, max=1000.0),
        Var("F_req", "input", "N", "Damper force commanded by the controller", 0.0,
            min=-1e6, max=1e6),
        Var("f_hat", "output", "N", "Estimated fault force f = (alpha_hat - 1) Fc, eq. (3), "
            "Fc the healthy-damper force proj_D(F_req) (at zdef_dot in paper mode, at "
            "zdef_dot_hat in sensors mode)", depends=("zdef_dot", "F_req")),
        Var("alpha_hat", "output", "1", "Estimated damper efficiency, in [0, 1]"),
        Var("zs_hat", "output", "m", "Estimated sprung mass displacement (paper: flat road "
            "assumed; sensors: washout integral of zs_ddot_m, forgets below 1/tau_washout)"),
        Var("zs_dot_hat", "output", "m/s", "Estimated sprung mass velocity (sensors: washout "
            "integral of zs_ddot_m)"),
        Var("zus_hat", "output", "m", "Estimated unsprung mass displacement (zs_hat - "
            "zdef_hat in sensors mode)"),
        Var("zus_dot_hat", "output", "m/s", "Estimated unsprung mass velocity (zs_dot_hat - "
            "zdef_dot_hat in sensors mode)"),
        Var("zdef_hat", "output", "m", "Estimated suspension deflection"),
        Var("zdef_dot_hat", "output", "m/s", "Estimated suspension deflection rate"),
        Var("zt_hat", "output", "m", "Estimated tyre deflection zus - zr (sensors: from "
            "ms zs'' + mus zus'' = -kt zt with the learned ms)"),
        Var("ms_hat", "output", "kg", "Estimated sprung mass (sensors mode; the nominal in "
            "paper mode)"),
        Var("learning", "output", "1", "1 while alpha is learned from the current sample, "
            "0 while the estimate is frozen (sensors mode: no excitation the declared noise "
            "cannot explain, or sensors_match = 0); always 1 in paper mode"),
        Var("sensors_match", "output", "1", "Sensors mode: 1 while the height sensor is as "
            "noisy as declared (noise_ratio <= noise_ratio_max), 0 otherwise (nothing is "
            "learned then); always 1 in paper mode"),
        Var("noise_ratio", "output", "1", "Sensors mode: measured over declared variance of "
            "the height-sensor noise over T_noise (the kinematics zdef'' = zs'' - zus'' on "
            "the raw samples; 1 for a sensor as declared, on any road); 1 in paper mode"),
    )
)

# compute_outputs: the sensors-mode core's outputs are the declared ones, in their order
assert fafe_sensors.OUTPUTS == tuple(v.name for v in VARIABLES if v.causality == "output")


class FafeEstimatorSlave(FtcSlave):
    """Adaptive estimator of the damper efficiency: paper mode (zdef, zdef_dot, F_req) or
    sensors mode (zdef_m, zs_ddot_m, zus_ddot_m, F_req)."""

    VARIABLES = VARIABLES
    # Both modes. Paper: docs/results.md "Co-simulation against the monolithic reference", within
    # 1-2 % of the 0.1 ms reference up to 2 ms; at 4 ms its smooth-road filter (poles
    # ~200 rad/s) breaks down. Sensors: the same envelope figures at 0.1, 0.25, 0.5, 1 and
    # 2 ms (studies/estimator_envelope.py --steps).
    VALID_STEP = (1e-4, 2e-3)
    description = ("FAFE fault estimator (Nguyen, Sename, Dugard 2015, sec. 3): adaptive "
                   "observer of the damper efficiency alpha driven by the commanded force; "
                   "paper mode on zdef, zdef_dot, sensors mode on zdef_m, zs_ddot_m, "
                   "zus_ddot_m")

    def _starts(self) -> dict[str, float]:
        obs = self.design().observer
        starts = {name: obs.tuning[name] for name in _TUNING}
        starts.update({name: obs.sensors.tuning[name] for name in _SENSOR_TUNING})
        return starts

    def _configure(self) -> None:
        d = self.design()
        p = d.parameters
        mode = int(self.mode)
        if mode not in MODES:
            raise ValueError(f"mode = {mode} is not allowed: must be 1 (paper) or 2 (sensors)")
        self._mode = mode
        if mode == PAPER:
            self.core = FafeEstimator(d.observer, p,
                                      **{name: self.parameter(name) for name in _TUNING})
        else:
            sensors = d.observer.sensors
            tuning = {name: self.parameter(name) for name in _SENSOR_TUNING + SPEC}
            tuning["alpha0"] = self.parameter("alpha0")
            self.core = SensorFafeEstimator(sensors, p, **tuning)
        self._ms = p.ms

    def _advance(self, t: float, h: float) -> None:
        if self._mode == PAPER:
            self.core.step(h, self.zdef, self.zdef_dot, self.F_req)
        else:
            self.core.step(h, self.zdef_m, self.zs_ddot_m, self.zus_ddot_m, self.F_req)

    def compute_outputs(self) -> tuple[float, ...]:
        if self._mode == SENSORS:
            return self.core.outputs(self.F_req)
        s = self.core.s
        return (*self.core.outputs(self.zdef, self.zdef_dot, self.F_req), s[0], s[1], s[2],
                self._ms, 1.0, 1.0, 1.0)
