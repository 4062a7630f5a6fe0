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

With the compiled kernels (fmus/core/native.py) a step is ``sensors_step`` of _kernels.c:
the same operations on the whole state packed in one array (``_st``, layout ``_ST_*``),
bit-identical (tests/cores/test_kernels.py). The parts ``rate``, ``eff``, ``vs``, ``zs`` are then
unpacked from it when read, and packed again before the next step.
"""

from __future__ import annotations

import math

import numpy as np

from . import damper_efficiency, native
from .damper_efficiency import ALPHA_BOX, DamperEfficiencyEstimator
from .deflection_rate import DeflectionRateFilter, filtered_rate_error
from .design import SensorsObserverDesign
from .model import QuarterCarParameters, project, resolve_tuning
from .washout import Washout

# the layout of the compiled step's state (ST_* of _kernels.c), checked against it
_ST_N = 42
if native.KERNELS is not None and native.KERNELS.ST_N != _ST_N:
    raise ImportError(f"_kernels.ST_N = {native.KERNELS.ST_N}, fafe_sensors expects {_ST_N}")

# Tuning keys of the sensors mode and their meaning (defaults: artifact observer.sensors).
_BALANCE = tuple(k for k in damper_efficiency.PARAMETERS if k not in ("r_acc", "r_zdef"))
TUNING = ("r_zdef_m", "r_zs_ddot_m", "r_zus_ddot_m", "q_acc_bias", "tau_washout") + _BALANCE
OUTPUTS = ("f_hat", "alpha_hat", "zs_hat", "zs_dot_hat", "zus_hat", "zus_dot_hat",
           "zdef_hat", "zdef_dot_hat", "zt_hat", "ms_hat", "learning")


class SensorFafeEstimator:
    """State and damper-efficiency estimate from zdef_m, zs_ddot_m, zus_ddot_m, F_req."""

    def __init__(self, design: SensorsObserverDesign, p: QuarterCarParameters,
                 **tuning: float):
        problems = p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        t = resolve_tuning(design.tuning, tuning, TUNING, nonnegative=("q_acc_bias",))
        self.tuning, self.p = t, p
        self._rate = DeflectionRateFilter(t["r_zdef_m"], math.hypot(t["r_zs_ddot_m"],
                                                                     t["r_zus_ddot_m"]),
                                         t["q_acc_bias"])
        self._eff = DamperEfficiencyEstimator(
            p, r_acc=t["r_zs_ddot_m"], r_zdef=t["r_zdef_m"], **{k: t[k] for k in _BALANCE})
        self._rho: dict[float, float] = {}
        self._vs = Washout(t["tau_washout"])  # zs_dot from zs_ddot_m
        self._zs = Washout(t["tau_washout"])  # zs from zs_dot_hat
        self._zt = 0.0
        self._F_prev: float | None = None  # the request of the previous sample
        # the compiled step: state array, constants, per-step-size coefficients, outputs
        self._k = native.KERNELS
        self._st = np.zeros(_ST_N)
        self._live = True  # the parts hold the state (the array is packed before a step)
        self._out: tuple | None = None
        e = self._eff
        self._cf = np.array((p.ms, p.mus, p.ks, p.kt, p.c_min, p.c_max, self._rate.q_acc,
                             self._rate.q_bias, e.ks, e.z_gate2, e.z_gate_mass2, *e.k_box,
                             *e.target, e.floor_alpha, *ALPHA_BOX))
        self._ch: dict[float, np.ndarray] = {}

    # the parts, current whichever code ran the last step
    def _parts(self) -> None:
        if not self._live:
            self._unpack()

    def _part(name: str, doc: str) -> property:  # a helper of the class body, deleted below
        def get(self):
            self._parts()
            return getattr(self, name)
        return property(get, doc=doc)

    rate = _part("_rate", "The deflection-rate filter (DeflectionRateFilter).")
    eff = _part("_eff", "The damper-efficiency estimator (DamperEfficiencyEstimator).")
    vs = _part("_vs", "The washout of zs_ddot_m: zs_dot_hat (Washout).")
    zs = _part("_zs", "The washout of zs_dot_hat: zs_hat (Washout).")
    zt = _part("_zt", "zt_hat [m] at the last sample.")
    F_prev = _part("_F_prev", "The request of the previous sample [N] (None before).")
    del _part

    def _pack(self) -> None:
        """The parts' state into ``_st`` (layout _ST_* = ST_* of _kernels.c)."""
        r, e, vs, zs = self._rate, self._eff, self._vs, self._zs
        lp = e.lowpass
        self._st[:] = (*r.x, *r.P, r.a_prev or 0.0, r.a_prev is not None, r.gain_rate,
                       *e.theta, *e.M, e.zbar, e.zvar, e.excited, *lp.s, lp.started,
                       vs.x, vs.u_prev or 0.0, vs.u_prev is not None,
                       zs.x, zs.u_prev or 0.0, zs.u_prev is not None,
                       self._zt, self._F_prev or 0.0, self._F_prev is not None)

    def _unpack(self) -> None:
        st = self._st.tolist()
        r, e, vs, zs = self._rate, self._eff, self._vs, self._zs
        r.x, r.P = st[0:3], st[3:9]
        r.a_prev = st[9] if st[10] else None
        r.gain_rate = st[11]
        e.theta, e.M, e.zbar, e.zvar, e.excited = st[12:15], st[15:21], st[21], st[22], \
            bool(st[23])
        e.lowpass.s, e.lowpass.started = st[24:32], bool(st[32])
        vs.x, vs.u_prev = st[33], st[34] if st[35] else None
        zs.x, zs.u_prev = st[36], st[37] if st[38] else None
        self._zt = st[39]
        self._F_prev = st[40] if st[41] else None
        self._live = True

    def _coefficients(self, h: float) -> np.ndarray:
        """CH of _kernels.c at step h: the per-step coefficients of the parts' own code."""
        c = self._ch.get(h)
        if c is None:
            e = self._eff
            w, forget = e._coefficients(h)
            c = np.array((self._rate.sample_variance(h), w, *forget,
                          *e.lowpass.coefficients(h), e.lowpass_gain(h), *e.sample_noise(h),
                          self._rho_v(h), self._vs.decay(h), self._zs.decay(h)))
            if len(self._ch) > 16:
                self._ch.clear()
            self._ch[h] = c
        return c

    def step(self, h: float, zdef_m: float, zs_ddot_m: float, zus_ddot_m: float,
             F_req: float) -> None:
        """Take the next sample (h after the previous one) and the request it was taken
        with."""
        isfinite = math.isfinite
        if not (h > 0.0 and isfinite(h) and isfinite(zdef_m) and isfinite(zs_ddot_m)
                and isfinite(zus_ddot_m) and isfinite(F_req)):
            if not (isfinite(h) and h > 0.0):
                raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
            for name, v in (("zdef_m", zdef_m), ("zs_ddot_m", zs_ddot_m),
                            ("zus_ddot_m", zus_ddot_m), ("F_req", F_req)):
                if not isfinite(v):
                    raise ValueError(f"{name} = {v!r} is not allowed: must be finite")
        h = float(h)
        if self._k is not None:
            if self._live:
                self._pack()
                self._live = False
            self._out = self._k.sensors_step(self._st, self._cf, self._coefficients(h), h,
                                             zdef_m, zs_ddot_m, zus_ddot_m, F_req)
            return
        # the request changed right after the previous sample: the damper force, and with
        # it zdef'' = zs'' - zus'', jumped there by -(1/ms + 1/mus) alpha (Fc(F) - Fc(F_prev))
        jump = 0.0
        if self.F_prev is not None and F_req != self.F_prev:
            v = self.rate.rate
            dF = project(F_req, v, self.p) - project(self.F_prev, v, self.p)
            jump = -(1.0 / self.eff.mass + 1.0 / self.p.mus) * self.alpha_hat * dF
        self._F_prev = float(F_req)
        self.rate.step(h, zdef_m, zs_ddot_m - zus_ddot_m, jump)
        self.eff.step(h, zs_ddot_m, zdef_m, F_req, self.rate.rate, self.rate.var_rate,
                      self._rho_v(h))
        self.zs.step(h, self.vs.step(h, zs_ddot_m))
        self._zt = -(self.eff.mass * zs_ddot_m + self.p.mus * zus_ddot_m) / self.p.kt

    def _rho_v(self, h: float) -> float:
        """In-band fraction of the rate filter's error variance at step h (stationary)."""
        rho = self._rho.get(h)
        if rho is None:
            if len(self._rho) > 32:  # a variable-step master: keep the cache bounded
                self._rho.clear()
            var, var_f = filtered_rate_error(self._rate, h,
                                             self._eff.lowpass.coefficients(h))
            rho = self._rho[h] = var_f / var
        return rho

    @property
    def alpha_hat(self) -> float:
        return min(max(self.eff.alpha, 0.0), 1.0)

    def outputs(self, F_req: float) -> tuple[float, ...]:
        """The values of OUTPUTS (f_hat from the current request, the rest from the state)."""
        if not self._live:  # the compiled step's values
            a, zd, vd, vs, zs, zt, mass, learning = self._out
            return ((a - 1.0) * project(F_req, vd, self.p), a, zs, vs, zs - zd, vs - vd, zd,
                    vd, zt, mass, learning)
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
        self._zt = zt
        self._F_prev = None if d["F_prev"] is None else float(d["F_prev"])
