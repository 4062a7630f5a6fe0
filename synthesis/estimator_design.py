"""Design of the estimators: the paper mode (fmus/core/fafe.py) and the sensors mode
(fmus/core/fafe_sensors.py): tuning and checks.

The gains are those of a Kalman filter (Riccati design, the dual of an LMI/pole placement)
of the LTV model [s; alpha] of fafe.py. Here: default noise levels, and the checks that
(i) the state part (A0, C) is observable, (ii) with Fc frozen at a typical bump force the
pair (A_aug(Fc), C) is observable (alpha is identifiable when excited) and the stationary
continuous-time filter error matrix A_aug - L C is Hurwitz (its poles are reported), for the
flat-road model and for the smooth-road model (road rate an integrated random walk).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from fmus.core.deflection_rate import DeflectionRateFilter, filtered_rate_error
from fmus.core.design import ObserverDesign, SensorsObserverDesign
from fmus.core.fafe import FafeEstimator
from fmus.core.lowpass import butterworth2
from fmus.core.model import QuarterCarParameters
from fmus.core.sensors import SensorSpec

TUNING = {
    "alpha0": 1.0,  # prior: healthy damper
    "gamma": 0.25,  # initial alpha variance: the learning rate
    "q_alpha": 1.0,  # alpha drift intensity [1/s]: forgetting, re-learns after the bump
    "q_road": 1e-6,  # road-rate intensity [m^2/s]: flat-road model
    "r_zdef": 1e-4,  # zdef measurement std at H_REF [m] (filter poles ~ 130 rad/s)
    "r_zdef_dot": 1e-3,  # zdef_dot measurement std at H_REF [m/s]
    "p_state0": 1e-3,  # initial state std [m, m/s]
    "z_gate": 0.2,  # unknown-input threshold on the detector's squared normalised error [1]
    "t_hold": 0.2,  # [s] the unknown-road flag holds this long after the last detection
    "q_jerk": 1e4,  # road jerk intensity of the smooth-road model [m^2/s^5]
}


# Sensors mode (fmus/core/fafe_sensors.py): the gating, memory and prior of the
# damper-efficiency estimator (fmus/core/damper_efficiency.py) and the sensor check. The
# noise it assumes is the declared sensor specification (fmus/core/sensors.py, SensorSpec),
# not a design choice.
SENSOR_TUNING = {
    "alpha0": 1.0,  # prior: healthy damper
    "q_acc_bias": 1e-4,  # [m^2/s^5] random walk of the relative-acceleration bias
    "tau_washout": 2.0,  # [s] zs_dot_hat, zs_hat forget below 1 / tau
    "T_noise": 1.0,  # [s] window of the height-noise check
    "noise_ratio_max": 1.3,  # largest measured / declared height-noise variance accepted
    "f_regression": 4.0,  # [Hz] low-pass of the body balance (damper motion passes)
    "snr_zdef": 10.0,  # in-band deflection power over its declared noise, minus 1
    "snr_rate": 2.0,  # in-band rate power over its declared error, minus 1
    "zdef_gate_mass": 5e-4,  # [m] deflection RMS (noise removed) to learn the mass too
    "T_gate": 0.1,  # [s] window of the excitation measures
    "T_alpha": 0.3,  # [s] forgetting time of alpha (tracks a step in < 1 s)
    "T_mass": 10.0,  # [s] forgetting time of the sprung mass
    "T_offset": 2.0,  # [s] forgetting time of the acceleration offset
    "sigma_alpha0": 0.5,  # prior std of alpha
    "sigma_alpha_max": 0.5,  # bound on the std of alpha (bounded forgetting)
    "sigma_alpha_target": 0.02,  # alpha forgets only while more precise than this
    "sigma_alpha_founded": 0.05,  # alpha_hat follows the estimate once this precise
    "sigma_mass0": 0.25,  # prior relative std of the sprung mass
    "sigma_mass_target": 0.02,  # the mass forgets only while more precise than this
    "sigma_offset0": 0.1,  # [m/s^2] prior std of the offset
}


METHOD = ("Kalman filters of the LTV model [zdef, zdef_dot, zus-zr, zus_dot, zr_dot, "
          "zr_ddot, alpha] with regressor Fc = proj_D(F_req): while a flat-road "
          "detector flags the unknown road, alpha comes from a smooth-road filter "
          "(zr_dot integrated random walk); outside, from the flat-road filter")
SENSORS_METHOD = ("kinematic Kalman filter of zdef_dot from the two accelerometers; gated, "
                  "bounded-forgetting, bias-compensated least squares of the low-passed "
                  "body balance ms zs'' = -ks zdef - alpha proj_D(F_req) for "
                  "[ks/ms, alpha/ms, offset]")


def sensors_design() -> dict:
    """artifact["observer"]["sensors"]: tuning and the rate filter's figures at 0.5, 1 and
    2 ms (bandwidth, error std, in-band fraction rho_v)."""
    t, spec = SENSOR_TUNING, SensorSpec()
    f = DeflectionRateFilter(spec.sigma_zdef, float(np.hypot(spec.sigma_zs_ddot,
                                                             spec.sigma_zus_ddot)),
                             t["q_acc_bias"])
    rows = []
    for h in (5e-4, 1e-3, 2e-3):
        var, var_f = filtered_rate_error(f, h, butterworth2(t["f_regression"], h))
        rows.append({"h": h, "rate_error_std": float(np.sqrt(var)), "rho_v": var_f / var})
    return {
        "method": SENSORS_METHOD,
        "tuning": dict(t),
        "checks": {"rate_filter_bandwidth_rad_s": f.bandwidth, "rate_filter": rows},
    }


def design(p: QuarterCarParameters, Fc_typical: float = 500.0) -> dict:
    """artifact["observer"]: model matrices, tuning, and stability/observability checks."""
    est = FafeEstimator(ObserverDesign(METHOD, dict(TUNING), SensorsObserverDesign(
        SENSORS_METHOD, dict(SENSOR_TUNING))), p)
    C = np.hstack([np.eye(2), np.zeros((2, 3))])
    A_aug = np.zeros((5, 5))
    A_aug[:4, :4] = est.A0
    A_aug[:4, 4] = est.bF * Fc_typical
    obs_s = np.linalg.matrix_rank(np.vstack([C[:, :4] @ np.linalg.matrix_power(est.A0, k)
                                             for k in range(4)]))
    obs_aug = np.linalg.matrix_rank(np.vstack([C @ np.linalg.matrix_power(A_aug, k)
                                               for k in range(5)]))
    G = np.zeros((5, 2))
    G[:4, 0] = est.br
    G[4, 1] = 1.0
    Qc = np.diag([TUNING["q_road"], TUNING["q_alpha"]])
    Pc = sla.solve_continuous_are(A_aug.T, C.T, G @ Qc @ G.T, est.R)
    L = Pc @ C.T @ np.linalg.inv(est.R)
    poles = np.linalg.eigvals(A_aug - L @ C)
    # smooth-road filter: [s, v, a, alpha], v' = a, a' = w (q_jerk)
    As = np.zeros((7, 7))
    As[:4, :4] = est.A0
    As[:4, 4] = est.br
    As[4, 5] = 1.0
    As[:4, 6] = est.bF * Fc_typical
    Cs = np.hstack([np.eye(2), np.zeros((2, 5))])
    obs_smooth = np.linalg.matrix_rank(np.vstack([Cs @ np.linalg.matrix_power(As, k)
                                                  for k in range(7)]))
    return {
        "method": METHOD,
        "tuning": dict(TUNING),
        "sensors": sensors_design(),
        "A0": est.A0.tolist(),
        "bF": est.bF.tolist(),
        "br": est.br.tolist(),
        "checks": {
            "rank_obsv_state": int(obs_s),
            "rank_obsv_augmented_at_Fc_typical": int(obs_aug),
            "Fc_typical": Fc_typical,
            "stationary_error_poles_real_max": float(np.max(poles.real)),
            "stationary_error_poles": sorted([[float(z.real), float(z.imag)] for z in poles]),
            "stationary_gain_hurwitz": bool(np.max(poles.real) < 0.0),
            "rank_obsv_smooth_road_at_Fc_typical": int(obs_smooth),
            # with Fc frozen, alpha Fc is a constant force that a road ramp also explains
            # (rank 5 of 7, no stationary gain): alpha is identified only from the time
            # variation of Fc during the bump.
        },
    }
