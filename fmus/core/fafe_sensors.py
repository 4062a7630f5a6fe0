"""Fault estimator on what a car measures: the estimator's ``sensors`` mode.

Inputs per sample: zdef_m (height sensor), zs_ddot_m, zus_ddot_m (accelerometers on the
body and the wheel), and the known request F_req. The paper's idea is kept (an adaptive
observer of the damper's loss, driven by the commanded force, f = (alpha - 1) Fc with
Fc = proj_D(F_req) the healthy-damper force), on a measurement that no road can fake:

1. deflection rate: a kinematic Kalman filter, zdef'' = zs_ddot_m - zus_ddot_m, corrected
   by zdef_m (fmus/core/deflection_rate.py): zdef_hat, zdef_dot_hat and its variance;
2. damper efficiency: the body's force balance ms zs'' = -ks zdef - alpha Fc, low-passed,
   gated, bias-compensated least squares with bounded forgetting that also learns ms (the
   errors in variables of Fc, built from the estimated rate, compensated;
   fmus/core/damper_efficiency.py): alpha_hat, ms_hat;
3. state for a controller: zs_dot_hat, zs_hat washout integrals of zs_ddot_m (absolute
   motion is not observable: these forget below 1 / tau_washout, fmus/core/washout.py);
   zus_dot_hat = zs_dot_hat - zdef_dot_hat, zus_hat = zs_hat - zdef_hat; the tyre
   deflection zt_hat = zus - zr from the sum of the two balances, ms zs'' + mus zus'' =
   -kt zt (no damper model, no alpha): zt_hat = -(ms_hat zs_ddot_m + mus zus_ddot_m) / kt.

Sampled data: each step takes the inputs as the newest sample (in the Gauss-Seidel order
plant -> sensors -> estimator, the sample at the end of the step, taken with the request
the estimator is given in the same step), h after the previous one; the outputs are the
estimate at that sample, from the state only (no direct feed-through) except f_hat.
"""

from __future__ import annotations

import math

from . import damper_efficiency
from .damper_efficiency import DamperEfficiencyEstimator
from .deflection_rate import DeflectionRateFilter, filtered_rate_error
from .model import QuarterCarParameters, project, resolve_tuning
from .washout import Washout

# Tuning keys of the sensors mode and their meaning (defaults: artifact observer.sensors).
_BALANCE = tuple(k for k in damper_efficiency.PARAMETERS if k not in ("r_acc", "r_zdef"))
TUNING = ("r_zdef_m", "r_zs_ddot_m", "r_zus_ddot_m", "q_acc_bias", "tau_washout") + _BALANCE
OUTPUTS = ("f_hat", "alpha_hat", "zs_hat", "zs_dot_hat", "zus_hat", "zus_dot_hat",
           "zdef_hat", "zdef_dot_hat", "zt_hat", "ms_hat", "learning")


class SensorFafeEstimator:
    """State and damper-efficiency estimate from zdef_m, zs_ddot_m, zus_ddot_m, F_req."""

    def __init__(self, design: dict, p: QuarterCarParameters, **tuning: float):
        problems = p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        t = resolve_tuning(design["tuning"], tuning, TUNING, nonnegative=("q_acc_bias",))
        self.tuning, self.p = t, p
        self.rate = DeflectionRateFilter(t["r_zdef_m"], math.hypot(t["r_zs_ddot_m"],
                                                                     t["r_zus_ddot_m"]),
                                         t["q_acc_bias"])
        self.eff = DamperEfficiencyEstimator(
            p, r_acc=t["r_zs_ddot_m"], r_zdef=t["r_zdef_m"], **{k: t[k] for k in _BALANCE})
        self._rho: dict[float, float] = {}
        self.vs = Washout(t["tau_washout"])  # zs_dot from zs_ddot_m
        self.zs = Washout(t["tau_washout"])  # zs from zs_dot_hat
        self.zt = 0.0
        self.F_prev: float | None = None  # the request of the previous sample

    def step(self, h: float, zdef_m: float, zs_ddot_m: float, zus_ddot_m: float,
             F_req: float) -> None:
        """Take the next sample (h after the previous one) and the request it was taken
        with."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
        for name, v in (("zdef_m", zdef_m), ("zs_ddot_m", zs_ddot_m),
                        ("zus_ddot_m", zus_ddot_m), ("F_req", F_req)):
            if not math.isfinite(v):
                raise ValueError(f"{name} = {v!r} is not allowed: must be finite")
        h = float(h)
        # the request changed right after the previous sample: the damper force, and with
        # it zdef'' = zs'' - zus'', jumped there by -(1/ms + 1/mus) alpha (Fc(F) - Fc(F_prev))
        jump = 0.0
        if self.F_prev is not None and F_req != self.F_prev:
            v = self.rate.rate
            dF = project(F_req, v, self.p) - project(self.F_prev, v, self.p)
            jump = -(1.0 / self.eff.mass + 1.0 / self.p.mus) * self.alpha_hat * dF
        self.F_prev = float(F_req)
        self.rate.step(h, zdef_m, zs_ddot_m - zus_ddot_m, jump)
        self.eff.step(h, zs_ddot_m, zdef_m, F_req, self.rate.rate, self.rate.var_rate,
                      self._rho_v(h))
        self.zs.step(h, self.vs.step(h, zs_ddot_m))
        self.zt = -(self.eff.mass * zs_ddot_m + self.p.mus * zus_ddot_m) / self.p.kt

    def _rho_v(self, h: float) -> float:
        """In-band fraction of the rate filter's error variance at step h (stationary)."""
        rho = self._rho.get(h)
        if rho is None:
            if len(self._rho) > 32:  # a variable-step master: keep the cache bounded
                self._rho.clear()
            var, var_f = filtered_rate_error(self.rate, h, self.eff.lowpass.coefficients(h))
            rho = self._rho[h] = var_f / var
        return rho

    @property
    def alpha_hat(self) -> float:
        return min(max(self.eff.alpha, 0.0), 1.0)

    def outputs(self, F_req: float) -> tuple[float, ...]:
        """The values of OUTPUTS (f_hat from the current request, the rest from the state)."""
        a = self.alpha_hat
        zd, vd = self.rate.zdef, self.rate.rate
        vs, zs = self.vs.x, self.zs.x
        f_hat = (a - 1.0) * project(F_req, vd, self.p)
        return (f_hat, a, zs, vs, zs - zd, vs - vd, zd, vd, self.zt, self.eff.mass,
                1.0 if self.eff.excited else 0.0)

    def get_state(self) -> dict:
        return {"rate": self.rate.get_state(), "eff": self.eff.get_state(),
                "vs": self.vs.get_state(), "zs": self.zs.get_state(), "zt": self.zt,
                "F_prev": self.F_prev}

    def set_state(self, d: dict) -> None:
        zt = float(d["zt"])
        if not math.isfinite(zt):
            raise ValueError("estimator state: zt must be finite")
        self.rate.set_state(d["rate"])
        self.eff.set_state(d["eff"])
        self.vs.set_state(d["vs"])
        self.zs.set_state(d["zs"])
        self.zt = zt
        self.F_prev = None if d["F_prev"] is None else float(d["F_prev"])
