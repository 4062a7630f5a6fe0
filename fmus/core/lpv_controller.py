"""LPV fault-scheduled controller of section 4 (eq. 12-14, 19), sampled like an ECU.

Pure numerical core (stdlib + numpy). ``design``: the artifact's controller
(:class:`~.design.ControllerDesign`).

Coordinates (synthesis/generalized_plant.py): the plant state is x = [zdef, zs_dot, zt,
zus_dot] (zt = zus - zr), what a car can observe; the command v = K(rho) xi, K(rho) the
convex combination (19) of the vertex gains, xi = [x; eta], eta = [q_zs (2), q_zt (2),
q_zdef, uf] the weighting-filter states and the input-filter state. The requested force is

    Fd = c_b zdef_dot + u,   u = force_unit * uf,   uf' = wf (v - uf)   (deviation 1)

with c_b the design's base damping. The weighting filters are driven by the measured signals
(q_zs by zs_ddot, q_zt by zt, q_zdef by zdef): what the damper really delivered, not a model
of it.

Sample (``step``): over [t, t + h], eta advances exactly (ZOH) with x, zs_ddot and rho held
(rho of the previous sample); then at the new filter state

    eps = |Fd - proj(Fd)| on the domain  (14),  rho = rho(eps)  (13), held over the next step,

and uf is clamped so that Fd lies in the domain (anti-windup: the filter state never holds a
force the damper cannot deliver). The request F_req is computed here and held until the next
sample: F_req has no direct feed-through from any input (the one-sample compute delay of an
ECU; no algebraic loop through the plant's accelerations).

Fault tolerance (the FTC law, docs/design.md "The FTC law"): a leaking damper delivers alpha
proj_D(F_req). With alpha_hat the estimated efficiency and (kappa, lam) from the schedule,
g = max(alpha_hat, alpha_floor)^kappa; eps (14) is measured on the fault-adapted domain g D
(the paper's mechanism), the anti-windup clamp acts on g^lam D, and F_req = Fd / g. So with
alpha_hat = alpha the damper delivers alpha^(1 - kappa) Fd wherever Fd is inside alpha^kappa D:
kappa = 1 restores the healthy design's force, kappa = 0 is the nominal controller.
:class:`ExcitationSchedule` (the law shipped) sets kappa and lam from the measured
deflection rate; :class:`CompensationSchedule` is full compensation (kappa = lam = 1).
Nominal mode: g = 1.

Travel guard (docs/design.md "The travel guard"): while the suspension extends (rebound,
zdef = zs - zus growing) faster than v_guard, the request is never softer than c_guard v
(default c0): F_req = v max(F_req / v, c_guard) for v > v_guard. The design's linear
weights are for the small motions of a road; on a pothole, where the wheel drops away from
the body, the soft LPV car reached 1.36 times the passive car's peak deflection.
c_guard = 0 switches the guard off.
"""

from __future__ import annotations

import math

import numpy as np

from . import native
from .design import ControllerDesign
from .model import QuarterCarParameters

ALPHA_FLOOR = 0.2  # the request compensates at most a 5x loss of force
V_GUARD = 0.6  # [m/s] rebound rate above which the travel guard holds the request
DEFAULT_MU = 50.0  # [N] dead zone of rho(eps), eq. (13); see docs/design.md, deviation 5
_CACHE_SIZE = 64


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a degree-18 Taylor polynomial (the
    compiled kernel's when there is one: the same algorithm, another summation order)."""
    M = np.asarray(M, dtype=float)
    k = native.KERNELS
    if k is not None and M.ndim == 2 and M.shape[0] == M.shape[1] and 0 < M.shape[0] <= 32:
        M = np.ascontiguousarray(M)
        E = np.empty_like(M)
        k.expm(M, E, M.shape[0])
        return E
    nrm = float(np.max(np.sum(np.abs(M), axis=1))) if M.size else 0.0
    s = max(0, int(math.ceil(math.log2(nrm / 0.25)))) if nrm > 0.25 else 0
    A = M / (2.0**s)
    n = M.shape[0]
    E = np.eye(n)
    term = np.eye(n)
    tmp = np.empty((n, n))
    for k in range(1, 19):  # term = term @ A / k, E = E + term, without temporaries
        np.matmul(term, A, out=tmp)
        np.divide(tmp, k, out=term)
        np.add(E, term, out=E)
    for _ in range(s):
        E = E @ E
    return E


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of x' = A x + B u with u held over h."""
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


def rho_of_eps(eps: float, mu: float, rho_min: float, rho_max: float) -> float:
    """Scheduling law (13): rho_min below mu, linear on [mu, 2 mu], rho_max above 2 mu."""
    if eps < mu:
        return rho_min
    if eps > 2.0 * mu:
        return rho_max
    return rho_min + (rho_max - rho_min) / mu * (eps - mu)


def _check(name: str, value: float, lo: float, hi: float, lo_open: bool = False) -> None:
    ok = isinstance(value, (int, float)) and math.isfinite(value)
    ok = ok and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise ValueError(f"{name} = {value!r} is not allowed: must be in {bracket}{lo}, {hi}]")


def domain_bounds(v: float, p: QuarterCarParameters, scale: float) -> tuple[float, float]:
    """Bounds of scale * D(v) (model.domain), sorted."""
    a, b = scale * p.c_min * v, scale * p.c_max * v
    return (a, b) if a <= b else (b, a)



def compensation_gain(alpha_hat: float, alpha_floor: float, kappa: float) -> float:
    """g = min(max(alpha_hat, alpha_floor), 1)^kappa: how much of the estimated loss of
    force the request makes up (kappa = 1 all of it, 0 none); every FTC law layer's."""
    return min(max(alpha_hat, alpha_floor), 1.0) ** kappa

class LpvController:
    """LPV-(FTC) controller core; see the module docstring."""

    def __init__(self, design: ControllerDesign, p: QuarterCarParameters, *, mu: float,
                 rho_min: float, rho_max: float, fault_tolerant: bool,
                 schedule: CompensationSchedule | None = None,
                 alpha_floor: float = ALPHA_FLOOR, v_guard: float = V_GUARD,
                 c_guard: float | None = None):
        problems = p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        d_lo, d_hi = float(design.rho_min), float(design.rho_max)
        _check("mu", mu, 0.0, math.inf, lo_open=True)
        _check("rho_min", rho_min, d_lo, d_hi)
        _check("rho_max", rho_max, d_lo, d_hi)
        if not rho_max > rho_min:
            raise ValueError(
                f"rho_max = {rho_max!r} is not allowed: must be > rho_min = {rho_min!r}")
        self.p = p
        self.mu, self.rho_min, self.rho_max = float(mu), float(rho_min), float(rho_max)
        self.fault_tolerant = bool(fault_tolerant)
        _check("alpha_floor", alpha_floor, 0.0, 1.0, lo_open=True)
        self.alpha_floor = float(alpha_floor)
        c_guard = p.c0 if c_guard is None else c_guard
        _check("v_guard", v_guard, 0.0, math.inf)
        _check("c_guard", c_guard, 0.0, p.c_max)
        self.v_guard, self.c_guard = float(v_guard), float(c_guard)
        self.schedule = schedule if schedule is not None else ExcitationSchedule()
        self._d_lo, self._d_hi = d_lo, d_hi
        self.fu = float(design.force_unit)
        self.c_b = float(design.c_base)
        self.A_eta = np.array(design.A_eta, dtype=float)
        self.B_eta = np.array(design.B_eta, dtype=float)  # columns: x (4), zs_ddot
        self.b_v = np.array(design.B_eta_v, dtype=float).reshape(-1, 1)
        self.K_min = np.array(design.K_rho_min, dtype=float).reshape(-1)
        self.K_max = np.array(design.K_rho_max, dtype=float).reshape(-1)
        self.n_eta = self.A_eta.shape[0]
        self._cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}
        self._k = native.KERNELS  # the compiled step (fmus/core/native.py), or None
        self._cfg = self._native_config()
        self.reset()

    def _native_config(self) -> np.ndarray | None:
        """The constants of the compiled step (``law_step`` in _kernels.c, in the order of
        its LAW_* enum), or None for a schedule it does not know (then Python runs)."""
        sc = self.schedule
        if type(sc) is CompensationSchedule:
            kind, sp = 0.0, (1.0,) * 6 + (0.0, 0.0, 1.0, 1.0) + (0.0, 1.0, 0.0, 1.0)
        elif type(sc) is ExcitationSchedule:
            kind, sp = 1.0, (sc.tau_short, sc.tau_long, sc.r0, sc.r1, sc.w_hp, sc.phi0,
                             sc.phi1, sc.snr0, sc.snr1, sc.tau_release, sc.kurt0, sc.kurt1,
                             sc.phi_long0, sc.phi_long1)
        else:
            return None
        p = self.p
        return np.array((float(self.fault_tolerant), kind, self.alpha_floor, self.c_b,
                         self.fu, p.c_min, p.c_max, self.mu, self.rho_min, self.rho_max,
                         *sp, self.v_guard, self.c_guard, ExcitationSchedule.V_FLOOR))

    def reset(self) -> None:
        self.eta = np.zeros(self.n_eta)
        self.F_req, self.u, self.rho, self.eps = 0.0, 0.0, self.rho_min, 0.0
        self.kappa = 0.0
        self.schedule.reset()

    # -- pure functions ---------------------------------------------------------------
    def gain(self, rho: float) -> np.ndarray:
        """K(rho), convex combination (19) of the design vertex gains."""
        lam = (rho - self._d_lo) / (self._d_hi - self._d_lo)
        return (1.0 - lam) * self.K_min + lam * self.K_max

    def compensation(self, alpha_hat: float) -> float:
        """g = max(alpha_hat, ALPHA_FLOOR)^kappa (FTC), 1 (nominal)."""
        if not self.fault_tolerant:
            return 1.0
        return compensation_gain(alpha_hat, self.alpha_floor, self.kappa)

    def outputs(self) -> tuple[float, float, float, float]:
        """(F_req, u, rho, eps) computed at the last sample (no direct feed-through)."""
        return self.F_req, self.u, self.rho, self.eps

    # -- the sample -------------------------------------------------------------------
    def _discrete(self, h: float, rho: float):
        key = (h, rho)
        hit = self._cache.get(key)
        if hit is None:
            K = self.gain(rho)
            Acl = self.A_eta + self.b_v @ K[None, 4:]
            Bcl = self.B_eta.copy()
            Bcl[:, :4] += self.b_v @ K[None, :4]
            hit = tuple(np.ascontiguousarray(m) for m in zoh(Acl, Bcl, h))
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def step(self, h: float, x, zs_ddot: float, alpha_hat: float, v_var: float = 0.0) -> None:
        """One sample: x = [zdef, zs_dot, zt, zus_dot] and zs_ddot measured (or estimated)
        now, alpha_hat the current estimate, v_var the variance of the error of
        x[1] - x[3] (0 for the true state); the request for the next step is then held."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
        if not math.isfinite(alpha_hat):
            raise ValueError(f"alpha_hat = {alpha_hat!r} is not allowed: must be finite")
        if self._k is not None and self._cfg is not None:  # the same step in C
            Phi, Gam = self._discrete(float(h), self.rho)
            self.F_req, self.u, self.rho, self.eps, self.kappa = self._k.law_step(
                Phi, Gam, self.eta, self.schedule.state, self._cfg, self.n_eta, h,
                x[0], x[1], x[2], x[3], zs_ddot, alpha_hat, v_var)
            return
        x = [float(v) for v in x]
        Phi, Gam = self._discrete(float(h), self.rho)
        self.eta = Phi @ self.eta + Gam @ np.array(x + [float(zs_ddot)])
        v = x[1] - x[3]
        if self.fault_tolerant:
            self.kappa, lam = self.schedule.update(h, x, zs_ddot, v_var)
        else:
            self.kappa, lam = 0.0, 1.0
        g = self.compensation(alpha_hat)
        base = self.c_b * v
        Fd = base + self.fu * self.eta[-1]
        lo, hi = domain_bounds(v, self.p, g)  # eq. (14) on the fault-adapted domain g D
        clipped = lo if Fd < lo else hi if Fd > hi else Fd
        self.eps = abs(Fd - clipped)
        self.rho = rho_of_eps(self.eps, self.mu, self.rho_min, self.rho_max)
        if lam != 1.0:  # the anti-windup domain g^lam D: between g D (lam = 1) and D
            lo, hi = domain_bounds(v, self.p, g**lam)
            clipped = lo if Fd < lo else hi if Fd > hi else Fd
        if clipped != Fd:  # anti-windup: the filter holds a force the damper can deliver
            self.eta[-1] = (clipped - base) / self.fu
        self.u = self.fu * self.eta[-1]
        self.F_req = clipped / g
        if v > self.v_guard:  # the travel guard, in rebound: never softer than c_guard
            self.F_req = v * max(self.F_req / v, self.c_guard)

    def get_state(self) -> dict:
        return {"eta": [float(v) for v in self.eta], "F_req": self.F_req, "u": self.u,
                "rho": self.rho, "eps": self.eps, "kappa": self.kappa,
                "schedule": self.schedule.get_state()}

    def set_state(self, d: dict) -> None:
        eta = [float(v) for v in d["eta"]]
        if len(eta) != self.n_eta:
            raise ValueError(f"eta has {len(eta)} entries, expected {self.n_eta}")
        vals = [float(d[k]) for k in ("F_req", "u", "rho", "eps", "kappa")]
        if not all(math.isfinite(v) for v in eta + vals):
            raise ValueError("controller state: every entry must be finite")
        self.schedule.set_state(d["schedule"])
        self.eta = np.array(eta)
        self.F_req, self.u, self.rho, self.eps, self.kappa = vals


class CompensationSchedule:
    """The compensation exponent kappa of the FTC law: full compensation (kappa = 1)."""

    state = np.zeros(8)  # none; the compiled step's argument (never written for this one)

    def reset(self) -> None:
        pass

    def update(self, h: float, x, zs_ddot: float, v_var: float = 0.0) -> tuple[float, float]:
        return 1.0, 1.0

    def get_state(self) -> dict:
        return {}

    def set_state(self, d: dict) -> None:
        pass


class ExcitationSchedule(CompensationSchedule):
    """kappa and the anti-windup domain from features of the deflection rate v.

    - excitation: the mean square of v over a short window (tau_short) against the variance
      of v's own estimation error (``v_var``, the observer's; V_FLOOR^2 with the true
      state), a signal-to-noise ratio mapped from [snr0, snr1] to arm(snr) in [0, 1]: only
      motion the sensor noise cannot explain asks for compensation;
    - stationarity sigma: mean square of v over a long window (tau_long) against the short
      one: about 1 on a continuous rough road, near 0 while an isolated event (a bump on a
      smooth road) is under way;
    - high-frequency fraction phi: mean square of v high-passed at f_hp against that of v,
      both over tau_short (a bump's frequency grows with the speed), s(phi) the ramp from
      phi0 to phi1.
    - impulsiveness: the kurtosis of v over tau_long (mean fourth power over the squared
      mean square), mapped from [kurt0, kurt1] to imp in [0, 1]: about 3 on a random road (the
      response to a Gaussian road), 10-50 and more while sharp events stand out of a quiet
      road (a train of speed bumps), with s_long the ramp of the high-frequency fraction over
      tau_long from phi_long0 to phi_long1 (a slow bump's aftermath is low-frequency).
    The target is arm * (1 - max((1 - sigma) s(phi), imp s_long)): compensate a continuous
    excitation and an isolated one at or below the body mode, not an isolated high-frequency
    event (where the leaking damper's softness pays), nor between sharp events that follow
    each other (the body's low-frequency aftermath of one is the run-up to the next, and a
    compensation armed there would be in place at the next one). Causal safety: kappa
    follows a higher target at once, but comes down to a lower one only while the excitation
    is not above its running level (short mean square <= long), with time constant
    tau_release; so a compensation in place when an event starts is kept through the event
    instead of being withdrawn at its sharpest point, and a quiet road leaves nothing armed
    for the next event. The clamp exponent is 1 - sigma: the filter state keeps the healthy
    intent on a continuous road (the faulty damper is used at its ceiling for as long as the
    healthy controller wants more) and is bound to the faulty domain during an event.

    Both the ratios divide by a mean square plus V_FLOOR^2 (1 mm/s): they stay continuous
    functions of the signal instead of 0/0 at rest."""

    V_FLOOR = 1e-3  # [m/s] deflection rate below which nothing is an event

    def __init__(self, tau_short: float = 0.1, tau_long: float = 2.0, r0: float = 0.2,
                 r1: float = 0.6, f_hp: float = 3.0, phi0: float = 0.15, phi1: float = 0.3,
                 snr0: float = 4.0, snr1: float = 16.0, tau_release: float = 2.0,
                 kurt0: float = 8.0, kurt1: float = 12.0, phi_long0: float = 0.3,
                 phi_long1: float = 0.5):
        for name, v in (("tau_short", tau_short), ("tau_long", tau_long), ("f_hp", f_hp),
                        ("tau_release", tau_release)):
            _check(name, v, 0.0, math.inf, lo_open=True)
        for name, v in (("r0", r0), ("phi0", phi0), ("snr0", snr0), ("kurt0", kurt0),
                        ("phi_long0", phi_long0)):
            _check(name, v, 0.0, math.inf)
        for lo, hi, a, b in (("r0", "r1", r0, r1), ("phi0", "phi1", phi0, phi1),
                             ("snr0", "snr1", snr0, snr1), ("kurt0", "kurt1", kurt0, kurt1),
                             ("phi_long0", "phi_long1", phi_long0, phi_long1)):
            if not b > a:
                raise ValueError(f"{hi} = {b!r} is not allowed: must be > {lo} = {a!r}")
        self.tau_short, self.tau_long, self.r0, self.r1 = tau_short, tau_long, r0, r1
        self.w_hp, self.phi0, self.phi1 = 2.0 * math.pi * f_hp, phi0, phi1
        self.snr0, self.snr1, self.tau_release = snr0, snr1, tau_release
        self.kurt0, self.kurt1 = kurt0, kurt1
        self.phi_long0, self.phi_long1 = phi_long0, phi_long1
        self.reset()

    _KEYS = ("e_s", "e_l", "e_hp", "v_hp", "v_prev", "kappa", "e_4", "e_hpl")  # ``state``

    def reset(self) -> None:
        self.state = np.zeros(8)  # _KEYS (the compiled step's too): nothing armed at first

    def update(self, h: float, x, zs_ddot: float, v_var: float = 0.0) -> tuple[float, float]:
        e_s, e_l, e_hp, v_hp, v_prev, kappa, e_4, e_hpl = self.state.tolist()
        v = x[1] - x[3]
        a = 1.0 / (1.0 + self.w_hp * h)  # backward-Euler first-order high-pass
        v_hp = a * (v_hp + v - v_prev)
        ks, kl = min(1.0, h / self.tau_short), min(1.0, h / self.tau_long)
        e_s += (v * v - e_s) * ks
        e_hp += (v_hp * v_hp - e_hp) * ks
        e_l += (v * v - e_l) * kl
        e_4 += ((v * v) * (v * v) - e_4) * kl
        e_hpl += (v_hp * v_hp - e_hpl) * kl
        floor = self.V_FLOOR * self.V_FLOOR
        ratio = (e_l + floor) / (e_s + floor)
        sigma = min(max((ratio - self.r0) / (self.r1 - self.r0), 0.0), 1.0)
        phi = e_hp / (e_s + floor)
        s = min(max((phi - self.phi0) / (self.phi1 - self.phi0), 0.0), 1.0)
        snr = e_s / (v_var + floor)
        arm = min(max((snr - self.snr0) / (self.snr1 - self.snr0), 0.0), 1.0)
        kurt = e_4 / ((e_l + floor) * (e_l + floor))
        imp = min(max((kurt - self.kurt0) / (self.kurt1 - self.kurt0), 0.0), 1.0)
        phi_l = e_hpl / (e_l + floor)
        s_l = min(max((phi_l - self.phi_long0) / (self.phi_long1 - self.phi_long0), 0.0), 1.0)
        target = arm * (1.0 - max((1.0 - sigma) * s, imp * s_l))
        if target >= kappa:
            kappa = target
        elif e_s <= e_l:  # calm: the compensation may come down
            kappa += (target - kappa) * min(1.0, h / self.tau_release)
        self.state[:] = (e_s, e_l, e_hp, v_hp, v, kappa, e_4, e_hpl)
        return kappa, 1.0 - sigma

    def get_state(self) -> dict:
        return dict(zip(self._KEYS, self.state.tolist()))

    def set_state(self, d: dict) -> None:
        self.state[:] = [float(d[k]) for k in self._KEYS]
