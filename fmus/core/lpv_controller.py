"""LPV fault-scheduled state feedback, the controller of section 4 (eq. 12-14, 19).

Pure numerical core (stdlib + numpy). ``design`` is ``artifact["controller"]``.

Structure (see synthesis/NOTES.md): the command v = K(rho) xi, K(rho) the convex combination
(19) of the vertex gains, xi = [x; eta], eta = [weighting-filter states q_zs (2), q_zus (2),
input-filter state uf]. The force added to c0 zdef_dot is u = uf (times the force unit), the
output of the fast input filter uf' = wf (v - uf) (deviation from the paper, which applies
u = K x directly: with the filter the H-inf bound holds over the whole rho range).

rho loop: Fd = c0 zdef_dot + u depends on the filter *state*, not on rho, so eps (14) and rho
(13) are computed from the current state and inputs without any algebraic loop; rho is then
held over the step [t, t+h] in the ZOH-exact update of eta (x held too).

Modes: nominal (D = healthy domain, F_req = Fd) and fault tolerant (domain alpha_hat D,
F_req = Fd / max(alpha_hat, ALPHA_FLOOR): a leaking damper delivers alpha proj_D(F_req)).
"""

from __future__ import annotations

import math

import numpy as np

from .model import QuarterCarParameters, project

ALPHA_FLOOR = 0.2  # the request compensates at most a 5x loss of force
DEFAULT_MU = 50.0  # [N] dead zone of rho(eps), eq. (13); see README ("mu")
_CACHE_SIZE = 64


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a degree-18 Taylor polynomial."""
    M = np.asarray(M, dtype=float)
    nrm = float(np.max(np.sum(np.abs(M), axis=1))) if M.size else 0.0
    s = max(0, int(math.ceil(math.log2(nrm / 0.25)))) if nrm > 0.25 else 0
    A = M / (2.0**s)
    n = M.shape[0]
    E = np.eye(n)
    term = np.eye(n)
    for k in range(1, 19):
        term = term @ A / k
        E = E + term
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


class LpvController:
    """LPV-(FTC) controller core; see the module docstring."""

    def __init__(self, design: dict, p: QuarterCarParameters, *, mu: float, rho_min: float,
                 rho_max: float, fault_tolerant: bool):
        problems = p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        d_lo, d_hi = float(design["rho_min"]), float(design["rho_max"])
        _check("mu", mu, 0.0, math.inf, lo_open=True)
        _check("rho_min", rho_min, d_lo, d_hi)
        _check("rho_max", rho_max, d_lo, d_hi)
        if not rho_max > rho_min:
            raise ValueError(
                f"rho_max = {rho_max!r} is not allowed: must be > rho_min = {rho_min!r}")
        self.p = p
        self.mu, self.rho_min, self.rho_max = float(mu), float(rho_min), float(rho_max)
        self.fault_tolerant = bool(fault_tolerant)
        self._d_lo, self._d_hi = d_lo, d_hi
        self.fu = float(design["force_unit"])
        self.A_eta = np.array(design["A_eta"], dtype=float)
        self.B_eta_x = np.array(design["B_eta_x"], dtype=float)
        self.b_v = np.array(design["B_eta_v"], dtype=float).reshape(-1, 1)
        self.K_min = np.array(design["K_rho_min"], dtype=float).reshape(-1)
        self.K_max = np.array(design["K_rho_max"], dtype=float).reshape(-1)
        self.n_eta = self.A_eta.shape[0]
        self.eta = [0.0] * self.n_eta
        self._cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}

    # -- pure functions ---------------------------------------------------------------
    def gain(self, rho: float) -> np.ndarray:
        """K(rho), convex combination (19) of the design vertex gains."""
        lam = (rho - self._d_lo) / (self._d_hi - self._d_lo)
        return (1.0 - lam) * self.K_min + lam * self.K_max

    def command(self, x, rho: float) -> float:
        """Filter input v = K(rho) [x; eta] (force units)."""
        K = self.gain(rho)
        xi = list(x) + self.eta
        return float(sum(k * v for k, v in zip(K, xi)))

    def outputs(self, x, zdef_dot: float, alpha_hat: float) -> tuple[float, float, float, float]:
        """(F_req, u, rho, eps) at the current state; no state change."""
        if not math.isfinite(alpha_hat):
            raise ValueError(f"alpha_hat = {alpha_hat!r} is not allowed: must be finite")
        u = self.fu * self.eta[-1]
        Fd = self.p.c0 * zdef_dot + u
        a = min(max(alpha_hat, 0.0), 1.0) if self.fault_tolerant else 1.0
        eps = abs(Fd - project(Fd, zdef_dot, self.p, a))
        rho = rho_of_eps(eps, self.mu, self.rho_min, self.rho_max)
        F_req = Fd / max(a, ALPHA_FLOOR) if self.fault_tolerant else Fd
        return F_req, u, rho, eps

    # -- state update -----------------------------------------------------------------
    def _discrete(self, h: float, rho: float):
        key = (h, rho)
        hit = self._cache.get(key)
        if hit is None:
            K = self.gain(rho)
            n = self.n_eta
            Acl = self.A_eta + self.b_v @ K[None, 4:]
            Bcl = self.B_eta_x + self.b_v @ K[None, :4]
            hit = zoh(Acl, Bcl, h)
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.clear()
            self._cache[key] = hit
            assert hit[0].shape == (n, n)
        return hit

    def step(self, h: float, x, zdef_dot: float, alpha_hat: float) -> None:
        """Advance eta over [t, t+h], x and rho = rho(eps(t)) held (exact ZOH)."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
        rho = self.outputs(x, zdef_dot, alpha_hat)[2]
        Phi, Gam = self._discrete(float(h), rho)
        eta = Phi @ np.array(self.eta) + Gam @ np.array([float(v) for v in x])
        self.eta = [float(v) for v in eta]

    def get_state(self) -> dict:
        return {"eta": list(self.eta)}

    def set_state(self, d: dict) -> None:
        eta = [float(v) for v in d["eta"]]
        if len(eta) != self.n_eta:
            raise ValueError(f"eta has {len(eta)} entries, expected {self.n_eta}")
        self.eta = eta
