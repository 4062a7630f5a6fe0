"""Fault estimator on what a car measures: the estimator's ``sensors`` mode.

Inputs per sample: zdef_m (height sensor), zs_ddot_m, zus_ddot_m (accelerometers on the
body and the wheel), and the known request F_req. The paper's idea is kept (an adaptive
observer of the damper's loss, driven by the commanded force, f = (alpha - 1) Fc with
Fc = proj_D(F_req) the healthy-damper force), on a measurement that no road can fake:

1. deflection rate: a kinematic Kalman filter, zdef'' = zs_ddot_m - zus_ddot_m, corrected
   by zdef_m (fmus/core/deflection_rate.py): zdef_hat, zdef_dot_hat and its variance; and
   the check that the height sensor is as noisy as declared, the same kinematics on the raw
   samples (fmus/core/noise_check.py): its ratio of measured to declared noise variance
   over ``T_noise`` is the ``noise_ratio`` output (1 on any road when the sensor is as
   declared), ``sensors_match`` = 1 while it is at most ``noise_ratio_max``. While it is not,
   nothing is learned: noise larger than declared would pass for excitation;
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
from .noise_check import HeightNoiseCheck
from .sensors import SPEC, SensorSpec
from .washout import Washout

# the layout of the compiled step's state (ST_* of _kernels.c), checked against it
_ST_N = 59
if native.KERNELS is not None and native.KERNELS.ST_N != _ST_N:
    raise ImportError(f"_kernels.ST_N = {native.KERNELS.ST_N}, fafe_sensors expects {_ST_N}")

# Tuning keys of the sensors mode: the declared sensors (SPEC, defaults SensorSpec()) and
# the design (defaults: artifact observer.sensors).
_BALANCE = damper_efficiency.PARAMETERS
DESIGN = ("q_acc_bias", "tau_washout", "T_noise", "noise_ratio_max") + _BALANCE
TUNING = SPEC + DESIGN
OUTPUTS = ("f_hat", "alpha_hat", "zs_hat", "zs_dot_hat", "zus_hat", "zus_dot_hat",
           "zdef_hat", "zdef_dot_hat", "zt_hat", "ms_hat", "learning", "sensors_match",
           "noise_ratio")


class SensorFafeEstimator:
    """State and damper-efficiency estimate from zdef_m, zs_ddot_m, zus_ddot_m, F_req."""

    def __init__(self, design: SensorsObserverDesign, p: QuarterCarParameters,
                 **tuning: float):
        problems = p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        defaults = {**SensorSpec().__dict__, **design.tuning}
        t = resolve_tuning(defaults, tuning, TUNING,
                           nonnegative=("q_acc_bias",) + SPEC)
        self.tuning, self.p = t, p
        self.spec = spec = SensorSpec(**{k: t[k] for k in SPEC})
        for name in SPEC[:3]:
            if not t[name] > 0.0:
                raise ValueError(f"{name} = {t[name]!r} is not allowed: the estimator needs "
                                 "a declared noise > 0 on every sensor")
        if not t["noise_ratio_max"] > 1.0:
            raise ValueError(f"noise_ratio_max = {t['noise_ratio_max']!r} is not allowed: "
                             "must be > 1 (the ratio of a sensor as declared)")
        self._rate = DeflectionRateFilter(
            spec.sigma_zdef, math.hypot(spec.sigma_zs_ddot, spec.sigma_zus_ddot),
            t["q_acc_bias"], quantum_zdef=spec.q_zdef,
            quantum_acc=math.hypot(spec.q_zs_ddot, spec.q_zus_ddot))
        self._eff = DamperEfficiencyEstimator(p, spec, **{k: t[k] for k in _BALANCE})
        self._check = HeightNoiseCheck(spec, t["T_noise"])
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
        self._cf = np.array((p.ms, p.mus, p.ks, p.kt, p.c_min, p.c_max, self._rate.q_bias,
                             e.ks, e.snr_z, e.snr_v, e.z_gate_mass2, *e.k_box, *e.target,
                             e.floor_alpha, *ALPHA_BOX, e.t_settle, t["noise_ratio_max"],
                             e.var_founded))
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
    check = _part("_check", "The height-noise check (HeightNoiseCheck).")
    del _part

    def _pack(self) -> None:
        """The parts' state into ``_st`` (layout _ST_* = ST_* of _kernels.c)."""
        r, e, vs, zs, c = self._rate, self._eff, self._vs, self._zs, self._check
        lp = e.lowpass
        past = c.past + [0.0] * (8 - len(c.past))
        self._st[:] = (*r.x, *r.P, r.a_prev or 0.0, r.a_prev is not None, r.gain_rate,
                       *e.theta, *e.M, e.zbar, e.zvar, e.excited, e.zmean, e.p_z, e.p_v,
                       e.age, e.alpha_out, *lp.s, lp.started,
                       vs.x, vs.u_prev or 0.0, vs.u_prev is not None,
                       zs.x, zs.u_prev or 0.0, zs.u_prev is not None,
                       self._zt, self._F_prev or 0.0, self._F_prev is not None,
                       c.ratio, *past, len(c.past) // 4)

    def _unpack(self) -> None:
        st = self._st.tolist()
        r, e, vs, zs, c = self._rate, self._eff, self._vs, self._zs, self._check
        r.x, r.P = st[0:3], st[3:9]
        r.a_prev = st[9] if st[10] else None
        r.gain_rate = st[11]
        e.theta, e.M, e.zbar, e.zvar = st[12:15], st[15:21], st[21], st[22]
        e.excited, e.zmean, e.p_z, e.p_v, e.age = bool(st[23]), st[24], st[25], st[26], st[27]
        e.alpha_out = st[28]
        e.lowpass.s, e.lowpass.started = st[29:39], bool(st[39])
        vs.x, vs.u_prev = st[40], st[41] if st[42] else None
        zs.x, zs.u_prev = st[43], st[44] if st[45] else None
        self._zt = st[46]
        self._F_prev = st[47] if st[48] else None
        c.ratio, c.past = st[49], st[50:50 + 4 * int(st[58])]
        self._live = True

    def _coefficients(self, h: float) -> np.ndarray:
        """CH of _kernels.c at step h: the per-step coefficients of the parts' own code
        (the same functions, so the same values)."""
        c = self._ch.get(h)
        if c is None:
            e = self._eff
            w, w_mean, forget = e._coefficients(h)
            c = np.array((self._rate.sample_variance(h), self._rate.acc_density(h), w,
                          w_mean, *forget, *e.lowpass.coefficients(h), e.lowpass_gain(h),
                          *e.sample_noise(h), self._rho_v(h), self._vs.decay(h),
                          self._zs.decay(h), self._check.weight(h)))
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
            # alpha / ms is what the balance identifies (even while ms is not yet known)
            jump = -(1.0 / self.eff.mass + 1.0 / self.p.mus) * self._alpha_now() * dF
        self._F_prev = float(F_req)
        self.rate.step(h, zdef_m, zs_ddot_m - zus_ddot_m, jump)
        self.check.step(h, zdef_m, zs_ddot_m - zus_ddot_m)
        self.eff.step(h, zs_ddot_m, zdef_m, F_req, self.rate.rate, self.rate.var_rate,
                      self._rho_v(h), self.sensors_match)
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

    def _alpha_now(self) -> float:
        """The current estimate of alpha in [0, 1] (not yet well-founded, perhaps)."""
        return min(max(self.eff.alpha, 0.0), 1.0)

    @property
    def sensors_match(self) -> bool:
        """The height sensor is as noisy as declared (fmus/core/noise_check.py)."""
        return self.check.ratio <= self.tuning["noise_ratio_max"]

    @property
    def alpha_hat(self) -> float:
        """The last well-founded estimate, in [0, 1]."""
        return min(max(self.eff.alpha_out, 0.0), 1.0)

    def outputs(self, F_req: float) -> tuple[float, ...]:
        """The values of OUTPUTS (f_hat from the current request, the rest from the state)."""
        if not self._live:  # the compiled step's values
            a, zd, vd, vs, zs, zt, mass, learning, match, ratio = self._out
            return ((a - 1.0) * project(F_req, vd, self.p), a, zs, vs, zs - zd, vs - vd, zd,
                    vd, zt, mass, learning, match, ratio)
        a = self.alpha_hat
        zd, vd = self.rate.zdef, self.rate.rate
        vs, zs = self.vs.x, self.zs.x
        f_hat = (a - 1.0) * project(F_req, vd, self.p)
        return (f_hat, a, zs, vs, zs - zd, vs - vd, zd, vd, self.zt, self.eff.mass,
                1.0 if self.eff.excited else 0.0, 1.0 if self.sensors_match else 0.0,
                self.check.ratio)

    def get_state(self) -> dict:
        return {"rate": self.rate.get_state(), "eff": self.eff.get_state(),
                "vs": self.vs.get_state(), "zs": self.zs.get_state(), "zt": self.zt,
                "F_prev": self.F_prev, "check": self.check.get_state()}

    def set_state(self, d: dict) -> None:
        zt = float(d["zt"])
        if not math.isfinite(zt):
            raise ValueError("estimator state: zt must be finite")
        self.rate.set_state(d["rate"])
        self.eff.set_state(d["eff"])
        self.vs.set_state(d["vs"])
        self.zs.set_state(d["zs"])
        self.check.set_state(d["check"])
        self._zt = zt
        self._F_prev = None if d["F_prev"] is None else float(d["F_prev"])
