"""Damper efficiency alpha (and sprung mass) from the body's force balance.

The body of eq. (1) with a leaking damper (eq. 3): ms zs'' = -ks zdef - alpha Fc,
Fc = proj_D(F_req, zdef_dot) the force a healthy damper would deliver for the known
request. Measured: zdef_m, zs_ddot_m; zdef_dot is estimated (fmus/core/deflection_rate.py).
Divided by ms, the balance is linear in theta = [ks/ms, alpha/ms, b]:

    zs_ddot_m = -theta_1 zdef - theta_2 Fc + theta_3 + n_s,

the noisy acceleration on the left (output noise: no bias), the offset b absorbing a
constant accelerometer or height-sensor bias; alpha = theta_2 ks / theta_1 and
ms = ks / theta_1 (the sprung mass is learned: a loaded car), ks is the spring's.

Errors in variables. Fc is known only through v_hat = v + e, e the rate filter's error
(variance var_v, its posterior covariance, which matches the real error since the filter's
noise model is the sensors'), independent of v (filtered sensor noise), and Fc enters
through the projection, nonlinear at v = 0. Least squares on Fc(v_hat) is biased towards
zero by E[(Fc_hat - Fc)^2] / E[Fc^2] (regression dilution), which is large wherever the
damper moves slowly (a 1 cm bump at 10 km/h: Fc 12 N RMS against a rate error of 2.2 mm/s
times c_max). Three measures, together, make the estimating equation unbiased:
1. the regressor is Fc~ = E[Fc(v)], v ~ N(v_hat, var_v) (closed form, :func:`force_posterior`),
   smooth across the kink, with E[(dFc/dv)^2] the squared slope it has there;
2. both sides of the balance go through the same low-pass (``f_regression``; the balance is
   linear in the signals, so the filtered signals satisfy it): the accelerometer noise and
   most of e lie above the damper's motion, only a fraction rho_v of var(e) stays in band
   (stationary, :func:`~fmus.core.deflection_rate.filtered_rate_error`);
3. bias compensation (BCLS): with phi_hat = phi + delta, E[phi_hat phi_hat^T] = E[phi phi^T]
   + Sigma, so theta solves sum(phi_hat phi_hat^T - Sigma_k) theta = sum(phi_hat y), Sigma_k
   holding var(L[e dFc/dv]) = L[E[(dFc/dv)^2]] rho_v var_v and var(L[n_z]).
Each sample is weighted by the inverse noise density of its residual: n_s (white) plus
theta_2 L[e dFc/dv], correlated over the filter's memory (it, not the accelerometer, limits
how fast alpha may be learned on a weak excitation). studies/estimator_eiv.py measures
each step's effect.

Estimation: information form (theta, M = the compensated information, with a prior).
- Gate: a sample is used only while the data hold motion that the declared sensor noise
  (fmus/core/sensors.py, SensorSpec) cannot explain, measured in the regression's band
  over ``T_gate`` (EWMAs) by two signal-to-noise ratios:
    snr_z = P_z / N_z - 1,  P_z = mean (L[zdef_m] - its 1 s mean)^2,  N_z = var(L[n_z]),
    snr_v = P_v / N_v - 1,  P_v = mean L[v_hat]^2,  N_v = rho_v var_v,
  the in-band deflection against the in-band height-sensor noise (a test with the many
  degrees of freedom of white per-sample noise, blind to the accelerometers), and the
  in-band deflection rate, which makes the regressor Fc, against its declared in-band
  error. Learning needs snr_z >= ``snr_zdef`` and snr_v >= ``snr_rate``, and that the
  sensors be as declared (``consistent``, from the rate filter's innovations,
  fmus/core/fafe_sensors.py): noise larger than declared would pass for motion. At rest or
  on a smooth road nothing passes and the estimate keeps its last value (the prior at
  start-up). The mass is learned only while the deflection's own variance over ``T_gate``
  (the declared noise's subtracted) exceeds ``zdef_gate_mass``^2 (it needs more
  excitation); otherwise the sample updates alpha and b with the mass held (a conditional
  update), its weight lowered by the held mass's uncertainty (var(theta_1) zdef^2,
  correlated over the filter's memory): a car whose load is not yet known does not read
  its mass error as a fault.
- Bounded forgetting, per parameter and only on used samples: M_ij <- q_i q_j M_ij,
  q_i = exp(-h / T_i) (alpha fast, mass slow), but no parameter forgets below its target
  information (precision sigma_alpha_target, sigma_mass_target): a weakly excited car keeps
  a longer memory instead of a noisier estimate. The information of alpha never falls below
  that of sigma_alpha_max (bounded covariance).
- A sample whose compensated information would not leave M positive definite is skipped.
- Well-founded output: alpha is told from a load only once the mass is known, so the
  reported ``alpha_out`` follows the estimate only while the posterior std of alpha, the
  mass's uncertainty included, is at most ``sigma_alpha_founded``; otherwise it keeps its
  last such value (the prior at start-up): an unknown load is not read as a fault.
Per-sample noise variances from the declared SensorSpec at the step h, filters and
forgetting in continuous time: the same estimator at every step h.
"""

from __future__ import annotations

import math

from .lowpass import LowPass, noise_gain
from .model import QuarterCarParameters, project
from .sensors import SensorSpec

ALPHA_BOX = (0.0, 1.2)  # internal alpha kept here (slightly above 1: no bias at alpha = 1)
MASS_BOX = (0.5, 2.0)  # ms_hat / ms0 kept in this range


def projection_slope(F_req: float, v: float, p: QuarterCarParameters) -> float:
    """d proj_D(F_req, v) / dv: c_min or c_max on the faces of D, 0 inside."""
    lo, hi = p.c_min * v, p.c_max * v
    c_lo, c_hi = p.c_min, p.c_max
    if lo > hi:
        lo, hi, c_lo, c_hi = hi, lo, c_hi, c_lo
    if F_req < lo:
        return c_lo
    if F_req > hi:
        return c_hi
    return 0.0


_SQRT2 = math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


def _cdf(x: float) -> float:
    return 0.5 * math.erfc(-x / _SQRT2)


def _ramp_mean(m: float, s: float, a: float) -> float:
    """E[max(v - a, 0)] for v ~ N(m, s^2), s > 0."""
    d = (m - a) / s
    return (m - a) * _cdf(d) + s * _INV_SQRT_2PI * math.exp(-0.5 * d * d)


def force_posterior(F_req: float, v_mean: float, v_var: float,
                    p: QuarterCarParameters) -> tuple[float, float]:
    """(E[Fc], E[(dFc/dv)^2]) for Fc = proj_D(F_req, v), v ~ N(v_mean, v_var).

    For F_req >= 0, Fc(v) = c_min v + (c_max - c_min) R(v) - c_max R(v - F/c_max)
    + c_min R(v - F/c_min), R(x) = max(x, 0) (slopes c_min, c_max, 0, c_min on the four
    intervals); for F_req < 0, Fc(F, v) = -Fc(-F, -v)."""
    s = math.sqrt(v_var) if v_var > 0.0 else 0.0
    if s <= 1e-12 * (abs(v_mean) + 1e-9):
        g = projection_slope(F_req, v_mean, p)
        return project(F_req, v_mean, p), g * g
    sign = 1.0
    F, m = F_req, v_mean
    if F < 0.0:
        sign, F, m = -1.0, -F, -m
    c0, c1 = p.c_min, p.c_max
    mean = c0 * m + (c1 - c0) * _ramp_mean(m, s, 0.0)
    slope2 = c0 * c0 * _cdf(-m / s)  # v < 0
    if c1 > 0.0:
        v1 = F / c1
        mean -= c1 * _ramp_mean(m, s, v1)
        slope2 += c1 * c1 * (_cdf((v1 - m) / s) - _cdf(-m / s))
        if c0 > 0.0:
            v2 = F / c0
            mean += c0 * _ramp_mean(m, s, v2)
            slope2 += c0 * c0 * (1.0 - _cdf((v2 - m) / s))
    return sign * mean, slope2


def _solve3(M: list[float], b: list[float]) -> list[float] | None:
    """x with M x = b, M symmetric as 6 floats [m00, m01, m02, m11, m12, m22]; None unless
    M is positive definite (Cholesky)."""
    m00, m01, m02, m11, m12, m22 = M
    if not m00 > 0.0:
        return None
    l00 = math.sqrt(m00)
    l10, l20 = m01 / l00, m02 / l00
    d1 = m11 - l10 * l10
    if not d1 > 0.0:
        return None
    l11 = math.sqrt(d1)
    l21 = (m12 - l20 * l10) / l11
    d2 = m22 - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        return None
    l22 = math.sqrt(d2)
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return [x0, x1, x2]


def _solve2(m11: float, m12: float, m22: float, b1: float, b2: float):
    det = m11 * m22 - m12 * m12
    if not (m11 > 0.0 and det > 0.0):
        return None
    return (m22 * b1 - m12 * b2) / det, (m11 * b2 - m12 * b1) / det


PARAMETERS = ("alpha0", "f_regression", "snr_zdef", "snr_rate", "zdef_gate_mass", "T_gate",
              "T_alpha", "T_mass", "T_offset", "sigma_alpha0", "sigma_alpha_max",
              "sigma_alpha_target", "sigma_alpha_founded", "sigma_mass0",
              "sigma_mass_target", "sigma_offset0")
T_MEAN = 1.0  # [s] the deflection's slow mean, removed from its in-band motion
SETTLE = 5.0  # time constants of the regression low-pass before the excitation counts


class DamperEfficiencyEstimator:
    """Gated, bounded-forgetting, bias-compensated least squares on the body balance."""

    def __init__(self, p: QuarterCarParameters, spec: SensorSpec, **kw: float):
        missing = sorted(set(PARAMETERS) - set(kw))
        unknown = sorted(set(kw) - set(PARAMETERS))
        if missing or unknown:
            raise ValueError(f"damper-efficiency parameters: missing {missing}, unknown "
                             f"{unknown}")
        for name, v in kw.items():
            ok = math.isfinite(v) and (0.0 <= v <= 1.0 if name == "alpha0" else v > 0.0)
            if not ok:
                rule = "in [0, 1]" if name == "alpha0" else "finite and > 0"
                raise ValueError(f"{name} = {v!r} is not allowed: must be {rule}")
        self.p, self.spec = p, spec
        self.ks, self.ms0 = p.ks, p.ms
        self.snr_z, self.snr_v = kw["snr_zdef"], kw["snr_rate"]
        self.z_gate_mass2 = kw["zdef_gate_mass"] ** 2
        self.T_gate = kw["T_gate"]
        self.T = (kw["T_mass"], kw["T_alpha"], kw["T_offset"])
        k1 = self.ks / self.ms0
        self.k_box = (self.ks / (MASS_BOX[1] * self.ms0), self.ks / (MASS_BOX[0] * self.ms0))
        self.theta = [k1, kw["alpha0"] / self.ms0, 0.0]
        self.M = [1.0 / (kw["sigma_mass0"] * k1) ** 2, 0.0, 0.0,
                  (self.ms0 / kw["sigma_alpha0"]) ** 2, 0.0, 1.0 / kw["sigma_offset0"] ** 2]
        # information below which a parameter does not forget; floor of alpha's
        self.target = (1.0 / (kw["sigma_mass_target"] * k1) ** 2,
                       (self.ms0 / kw["sigma_alpha_target"]) ** 2)
        self.floor_alpha = (self.ms0 / kw["sigma_alpha_max"]) ** 2
        self.var_founded = kw["sigma_alpha_founded"] ** 2
        self.alpha_out = kw["alpha0"]  # the last well-founded estimate (the prior at first)
        self.zbar = 0.0  # mean and variance of zdef_m over T_gate (the mass gate)
        self.zvar = 0.0
        self.zmean = 0.0  # slow mean of L[zdef_m] (T_MEAN)
        self.age = 0.0  # [s] since the first sample (the excitation counts after t_settle)
        # the low-pass starts on the first (noisy) sample: its excitation measures count
        # once it has forgotten it, SETTLE time constants 1 / (zeta w_c) later
        self.t_settle = SETTLE / (2.0 * math.pi * kw["f_regression"] / math.sqrt(2.0))
        self.p_z = 0.0  # in-band powers over T_gate: deflection motion, rate
        self.p_v = 0.0
        self.excited = False
        self._coef: dict[float, tuple] = {}
        self.lowpass = LowPass(kw["f_regression"], 5)
        self._gain: tuple[float, float] = (math.nan, math.nan)

    def lowpass_gain(self, h: float) -> float:
        """White-noise variance gain of the regression low-pass at step h."""
        if self._gain[0] != h:
            self._gain = (h, noise_gain(self.lowpass.coefficients(h)))
        return self._gain[1]

    @property
    def alpha(self) -> float:
        """The internal estimate (in ALPHA_BOX, not clipped to [0, 1])."""
        return self.theta[1] * self.ks / self.theta[0]

    def alpha_variance(self) -> float:
        """Posterior variance of alpha = theta_2 ks / theta_1, the mass's uncertainty
        included (first order: J M^-1 J', J = ks / theta_1 [-theta_2 / theta_1, 1, 0])."""
        th0, th1 = self.theta[0], self.theta[1]
        k = self.ks / th0
        J = [-k * th1 / th0, k, 0.0]
        x = _solve3(self.M, J)
        return math.inf if x is None else J[0] * x[0] + J[1] * x[1]

    @property
    def mass(self) -> float:
        return self.ks / self.theta[0]

    def sample_noise(self, h: float) -> tuple[float, float, float]:
        """(variance of the low-passed zdef_m noise, variance of one zs_ddot_m sample, of
        one zdef_m sample) at step h, from the declared sensors."""
        var_z = self.spec.variance("zdef", h)
        return var_z * self.lowpass_gain(h), self.spec.variance("zs_ddot", h), var_z

    def _coefficients(self, h: float) -> tuple:
        """(EWMA weight over T_gate, over T_MEAN, the forgetting factors) at step h."""
        c = self._coef.get(h)
        if c is None:
            if len(self._coef) > 16:
                self._coef.clear()
            c = self._coef[h] = (1.0 - math.exp(-h / self.T_gate),
                                 1.0 - math.exp(-h / T_MEAN),
                                 tuple(math.exp(-h / T) for T in self.T))
        return c

    def _excitation(self, h: float, w: float, w_mean: float, z: float, vl: float, cz: float,
                    n_v: float) -> bool:
        """Update the in-band powers; True while they hold motion the declared noise cannot
        explain: snr_z = P_z / N_z - 1 >= snr_zdef and snr_v = P_v / N_v - 1 >= snr_rate
        (module docstring). False while the filters still remember their first sample."""
        if self.age < self.t_settle:
            self.age += h
            self.zmean = z
            return False
        self.zmean += w_mean * (z - self.zmean)
        dz = z - self.zmean
        self.p_z += w * (dz * dz - self.p_z)
        self.p_v += w * (vl * vl - self.p_v)
        return self.p_z >= (1.0 + self.snr_z) * cz and self.p_v >= (1.0 + self.snr_v) * n_v

    def step(self, h: float, zs_ddot_m: float, zdef_m: float, F_req: float, v_hat: float,
             var_v: float, rho_v: float, consistent: bool = True) -> None:
        """One sample. ``v_hat``, ``var_v``: the deflection rate's posterior mean and error
        variance; ``rho_v``: the fraction of that variance inside the regression's band;
        ``consistent``: the sensors behave as declared (nothing is learned otherwise)."""
        w, w_mean, forget = self._coefficients(h)
        self.zbar += w * (zdef_m - self.zbar)
        d = zdef_m - self.zbar
        self.zvar += w * (d * d - self.zvar)
        x, g2 = force_posterior(F_req, v_hat, var_v, self.p)
        # both sides of the balance through the same low-pass (the balance is linear in
        # the signals, so it holds for the filtered ones): out-of-band noise goes
        y, z, x, g2, vl = self.lowpass.step(h, [zs_ddot_m, zdef_m, x, g2, v_hat])
        cz, r_acc_h, var_z = self.sample_noise(h)  # var of filtered n_z, of n_s, of n_z
        # the powers are updated whether or not the sensors are as declared
        self.excited = self._excitation(h, w, w_mean, z, vl, cz, rho_v * var_v) and consistent
        if not self.excited:
            return
        f0, f1 = -z, -x
        gain = self.lowpass_gain(h)
        # var of the filtered regressor error L[g e]; the low-pass of the squared slope,
        # which jumps between 0 and c_max^2, rings below 0 after a jump: a variance is not
        cx = max(g2, 0.0) * rho_v * var_v
        th0, th1, th2 = self.theta
        # weight: 1 / the residual's noise density per sample. n_s is white (the filter
        # keeps its density); theta_2 L[g e] is correlated over the filter's memory, about
        # 1 / gain samples, so its variance counts 1 / gain times: on a weak excitation it,
        # not the accelerometer, is what limits how fast alpha may be learned.
        iR = 1.0 / (r_acc_h + th1 * th1 * cx / gain)
        m00, m01, m02, m11, m12, m22 = self.M
        d11 = (f1 * f1 - cx) * iR
        d12 = f1 * iR
        if self.zvar - var_z >= self.z_gate_mass2:  # full update: mass, alpha, offset
            b = [m00 * th0 + m01 * th1 + m02 * th2 + f0 * y * iR,
                 m01 * th0 + m11 * th1 + m12 * th2 + f1 * y * iR,
                 m02 * th0 + m12 * th1 + m22 * th2 + y * iR]
            M = [m00 + (f0 * f0 - cz) * iR, m01 + f0 * f1 * iR, m02 + f0 * iR, m11 + d11,
                 m12 + d12, m22 + iR]
            theta = _solve3(M, b)
            if theta is None:  # compensation larger than the information: skip the sample
                return
        else:  # mass held: y + theta_1 zdef = -theta_2 Fc + theta_3 + noise
            # the held mass is uncertain: its error times zdef is a residual correlated over
            # the memory, counted like the rate error (the weight falls while ms is unknown)
            v0 = _solve3(self.M, [1.0, 0.0, 0.0])  # (M^-1)_00: variance of theta_1
            var_k1 = v0[0] if v0 is not None else 0.0
            iR = 1.0 / (1.0 / iR + var_k1 * z * z / gain)
            d11 = (f1 * f1 - cx) * iR
            d12 = f1 * iR
            y1 = y + th0 * z
            M = [m00, m01, m02, m11 + d11, m12 + d12, m22 + iR]
            sol = _solve2(M[3], M[4], M[5], m11 * th1 + m12 * th2 + f1 * y1 * iR,
                          m12 * th1 + m22 * th2 + y1 * iR)
            if sol is None:
                return
            theta = [th0, sol[0], sol[1]]
        t0 = min(max(theta[0], self.k_box[0]), self.k_box[1])
        scale = t0 / self.ks  # theta_2 = alpha theta_1 / ks
        t1 = min(max(theta[1], ALPHA_BOX[0] * scale), ALPHA_BOX[1] * scale)
        # gated, bounded forgetting: M <- Q M Q, never below the target information
        q = list(forget)
        for i, j in ((0, 0), (1, 3)):
            if M[j] * q[i] * q[i] < self.target[i]:
                q[i] = math.sqrt(self.target[i] / M[j]) if M[j] > self.target[i] else 1.0
        q0, q1, q2 = q
        M = [M[0] * q0 * q0, M[1] * q0 * q1, M[2] * q0 * q2, M[3] * q1 * q1, M[4] * q1 * q2,
             M[5] * q2 * q2]
        if M[3] < self.floor_alpha:
            M[3] = self.floor_alpha
        self.theta, self.M = [t0, t1, theta[2]], M
        if self.alpha_variance() <= self.var_founded:  # well-founded: alpha told from a load
            self.alpha_out = self.alpha

    def get_state(self) -> dict:
        return {"theta": list(self.theta), "M": list(self.M), "alpha_out": self.alpha_out,
                "zbar": self.zbar,
                "zvar": self.zvar, "zmean": self.zmean, "p_z": self.p_z, "p_v": self.p_v,
                "age": self.age,
                "excited": self.excited, "lowpass": self.lowpass.get_state()}

    def set_state(self, d: dict) -> None:
        theta = [float(v) for v in d["theta"]]
        M = [float(v) for v in d["M"]]
        stats = [float(d[k]) for k in ("zbar", "zvar", "zmean", "p_z", "p_v", "age",
                                        "alpha_out")]
        if len(theta) != 3 or len(M) != 6 or \
                not all(math.isfinite(v) for v in theta + M + stats):
            raise ValueError("damper-efficiency state: theta (3), M (6) and the excitation "
                             "statistics must be finite")
        if not theta[0] > 0.0:
            raise ValueError("damper-efficiency state: theta[0] = ks/ms must be > 0")
        self.lowpass.set_state(d["lowpass"])
        self.theta, self.M = theta, M
        self.zbar, self.zvar, self.zmean, self.p_z, self.p_v, self.age, self.alpha_out = stats
        self.excited = bool(d["excited"])
