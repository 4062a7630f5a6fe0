"""The field's semi-active laws, the baselines the LPV-FTC controller is compared with.

Pure numerical core (stdlib + numpy). Every law maps the controller's estimate of the
road-relative state x = [zdef, zs_dot, zt, zus_dot] (the observer of
fmus/core/suspension_observer.py, the LPV controller's own) and the measured body
acceleration zs_ddot to the force Fd it wants the damper to deliver; v = zdef_dot =
zs_dot - zus_dot. Sign convention of the plant (eq. 1): ms zs'' = -F_spring - F_sa, so a
force F_sa = c zs_dot opposes the body's motion.

* ``skyhook`` (Karnopp 1974, continuous): Fd = c_sky zs_dot;
* ``skyhook-onoff`` (two-state): Fd = c_max v if zs_dot v > 0, else c_min v;
* ``groundhook`` (Valasek 1997, continuous): Fd = -c_gnd zus_dot;
* ``hybrid`` (Ahmadian, continuous SH-GH): Fd = c_hyb (beta zs_dot - (1 - beta) zus_dot);
* ``add`` (Savaresi et al. 2005, acceleration-driven damper): Fd = c_max v if
  zs_ddot v > 0, else c_min v;
* ``sh-add`` (Savaresi and Spelta 2007, mixed SH-ADD): c_max if
  (zs_ddot^2 <= a^2 zs_dot^2 and zs_dot v > 0) or (zs_ddot^2 > a^2 zs_dot^2 and
  zs_ddot v > 0), else c_min; a = 2 pi f_mix the crossover of the two;
* ``lq`` (clipped optimal): Fd = -K x, K the LQR gain of the road-relative model with the
  damper force as input (:func:`lqr_gain`).

The damper clips Fd onto its domain D (eq. 12): a continuous law asking a force of the
wrong sign gets c_min v, the classical clipped form. The FTC layer (:class:`FtcLayer`) is
the LPV-FTC controller's (fmus/core/lpv_controller.py): g = max(alpha_hat, alpha_floor)^kappa
with kappa and lam from the same schedule, F_req = proj_{g^lam D}(Fd) / g; nominal: F_req =
proj_D(Fd). A request is computed at a sample and held (no direct feed-through), as the
LPV controller's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .lpv_controller import (
    ALPHA_FLOOR,
    CompensationSchedule,
    ExcitationSchedule,
    compensation_gain,
    domain_bounds,
)
from .model import QuarterCarParameters

LAWS = {1: "skyhook", 2: "skyhook-onoff", 3: "groundhook", 4: "hybrid", 5: "add",
        6: "sh-add", 7: "lq"}
LAW_IDS = {name: i for i, name in LAWS.items()}


@dataclass(frozen=True)
class BaselineGains:
    """The tunable gains of the laws; the defaults are tuned (studies/tune_baselines.py, one
    differential-evolution search per law on its training rows: docs/baseline_tuning.json).
    LQ weights: on zs_ddot^2 [1/(m/s2)^2], (kt zt)^2 [1/N^2], zdef^2 [1/m^2]; the force is
    weighted 1 / R_FORCE^2."""

    c_sky: float = 7222.0  # [N.s/m]
    c_gnd: float = 417.0  # [N.s/m]
    c_hyb: float = 6509.0  # [N.s/m]
    beta: float = 0.9358  # [1] skyhook share of the hybrid
    f_mix: float = 0.8813  # [Hz] SH-ADD crossover
    lq_acc: float = 27.04  # [s^4/m^2]
    lq_tyre: float = 0.0001698  # [1/N^2]
    lq_zdef: float = 43780.0  # [1/m^2]

    def problems(self) -> list[str]:
        out = []
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                out.append(f"{f.name} = {v!r} is not allowed: must be finite and >= 0")
        if math.isfinite(self.beta) and not 0.0 <= self.beta <= 1.0:
            out.append(f"beta = {self.beta!r} is not allowed: must be in [0, 1]")
        return out


R_FORCE = 1000.0  # [N] the LQ cost weighs (F / R_FORCE)^2


def road_relative_model(p: QuarterCarParameters) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of x' = A x + B F with x = [zdef, zs_dot, zt, zus_dot], F the damper force
    (the spring in A, no damper; the road rate is the disturbance)."""
    A = np.array([[0.0, 1.0, 0.0, -1.0], [-p.ks / p.ms, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0], [p.ks / p.mus, 0.0, -p.kt / p.mus, 0.0]])
    B = np.array([[0.0], [-1.0 / p.ms], [0.0], [1.0 / p.mus]])
    return A, B


def care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Stabilising solution P of A'P + PA - P B R^-1 B' P + Q = 0 (the Hamiltonian's stable
    invariant subspace: P = X2 X1^-1)."""
    n = A.shape[0]
    Ri = np.linalg.inv(R)
    H = np.block([[A, -B @ Ri @ B.T], [-Q, -A.T]])
    w, V = np.linalg.eig(H)
    stable = V[:, np.real(w) < 0.0]
    if stable.shape[1] != n:
        raise ValueError("the LQ Riccati equation has no stabilising solution for these "
                         "weights (lq_acc, lq_tyre, lq_zdef)")
    P = np.real(stable[n:] @ np.linalg.inv(stable[:n]))
    return 0.5 * (P + P.T)


def lqr_gain(p: QuarterCarParameters, g: BaselineGains) -> np.ndarray:
    """K (1 x 4) minimising the integral of lq_acc zs_ddot^2 + lq_tyre (kt zt)^2 +
    lq_zdef zdef^2 + (F / R_FORCE)^2 with F = -K x (zs_ddot = (-ks zdef - F) / ms gives
    the cross term N)."""
    A, B = road_relative_model(p)
    Cz = np.array([[-p.ks / p.ms, 0.0, 0.0, 0.0], [0.0, 0.0, p.kt, 0.0],
                   [1.0, 0.0, 0.0, 0.0]])
    Dz = np.array([[-1.0 / p.ms], [0.0], [0.0]])
    W = np.diag([g.lq_acc, g.lq_tyre, g.lq_zdef])
    Q = Cz.T @ W @ Cz
    N = Cz.T @ W @ Dz
    R = Dz.T @ W @ Dz + np.array([[1.0 / R_FORCE**2]])
    Ri = np.linalg.inv(R)
    P = care(A - B @ Ri @ N.T, B, Q - N @ Ri @ N.T, R)
    return (Ri @ (B.T @ P + N.T)).reshape(-1)


def law_force(law: str, x, zs_ddot: float, p: QuarterCarParameters, g: BaselineGains,
              K: np.ndarray | None = None) -> float:
    """The force Fd a law wants from the damper (module docstring)."""
    zs_dot, zus_dot = float(x[1]), float(x[3])
    v = zs_dot - zus_dot
    if law == "skyhook":
        return g.c_sky * zs_dot
    if law == "groundhook":
        return -g.c_gnd * zus_dot
    if law == "hybrid":
        return g.c_hyb * (g.beta * zs_dot - (1.0 - g.beta) * zus_dot)
    if law == "lq":
        return -float(np.dot(K, [float(xi) for xi in x]))
    if law == "skyhook-onoff":
        hard = zs_dot * v > 0.0
    elif law == "add":
        hard = zs_ddot * v > 0.0
    elif law == "sh-add":
        a = 2.0 * math.pi * g.f_mix
        hard = (zs_dot * v > 0.0) if zs_ddot * zs_ddot <= a * a * zs_dot * zs_dot else (
            zs_ddot * v > 0.0)
    else:
        raise ValueError(f"law = {law!r} is not allowed: must be one of {list(LAW_IDS)}")
    return (p.c_max if hard else p.c_min) * v


class FtcLayer:
    """The LPV-FTC controller's fault-tolerance layer around any law's force (module doc)."""

    def __init__(self, p: QuarterCarParameters, fault_tolerant: bool,
                 schedule: CompensationSchedule | None = None,
                 alpha_floor: float = ALPHA_FLOOR):
        if not (math.isfinite(alpha_floor) and 0.0 < alpha_floor <= 1.0):
            raise ValueError(f"alpha_floor = {alpha_floor!r} is not allowed: must be in "
                             "(0.0, 1.0]")
        self.p, self.fault_tolerant = p, bool(fault_tolerant)
        self.schedule = schedule if schedule is not None else ExcitationSchedule()
        self.alpha_floor = float(alpha_floor)
        self.kappa = 0.0

    def reset(self) -> None:
        self.kappa = 0.0
        self.schedule.reset()

    def request(self, h: float, x, zs_ddot: float, alpha_hat: float, Fd: float,
                v_var: float = 0.0) -> float:
        """F_req for the force Fd, the current estimate alpha_hat and the excitation (v_var:
        the variance of the error of x[1] - x[3], which the schedule weighs the measured
        excitation against, as the LPV-FTC controller's)."""
        v = float(x[1]) - float(x[3])
        if self.fault_tolerant:
            self.kappa, lam = self.schedule.update(h, x, zs_ddot, v_var)
            g = compensation_gain(alpha_hat, self.alpha_floor, self.kappa)
        else:
            self.kappa, lam, g = 0.0, 1.0, 1.0
        lo, hi = domain_bounds(v, self.p, g**lam)
        clipped = lo if Fd < lo else hi if Fd > hi else Fd
        return clipped / g


class BaselineLaw:
    """One law and its FTC layer, sampled like an ECU: the interface ControllerEcu drives
    (``step``, ``outputs``, ``kappa``, ``get_state``/``set_state``)."""

    def __init__(self, law: str, p: QuarterCarParameters, gains: BaselineGains,
                 layer: FtcLayer):
        if law not in LAW_IDS:
            raise ValueError(f"law = {law!r} is not allowed: must be one of {list(LAW_IDS)}")
        problems = gains.problems() + p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        self.law, self.p, self.gains, self.layer = law, p, gains, layer
        self.K = lqr_gain(p, gains) if law == "lq" else None
        self.reset()

    @property
    def kappa(self) -> float:
        return self.layer.kappa

    def reset(self) -> None:
        self.F_req, self.Fd = 0.0, 0.0
        self.layer.reset()

    def outputs(self) -> tuple[float, float]:
        """(F_req, Fd) computed at the last sample."""
        return self.F_req, self.Fd

    def step(self, h: float, x, zs_ddot: float, alpha_hat: float, v_var: float = 0.0) -> None:
        """One sample (:meth:`LpvController.step`'s arguments); the request is then held."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
        if not math.isfinite(alpha_hat):
            raise ValueError(f"alpha_hat = {alpha_hat!r} is not allowed: must be finite")
        self.Fd = law_force(self.law, x, zs_ddot, self.p, self.gains, self.K)
        self.F_req = self.layer.request(h, x, zs_ddot, alpha_hat, self.Fd, v_var)

    def get_state(self) -> dict:
        return {"F_req": self.F_req, "Fd": self.Fd, "kappa": self.layer.kappa,
                "schedule": self.layer.schedule.get_state()}

    def set_state(self, d: dict) -> None:
        vals = [float(d[k]) for k in ("F_req", "Fd", "kappa")]
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("baseline controller state: every entry must be finite")
        self.layer.schedule.set_state(d["schedule"])
        self.F_req, self.Fd, self.layer.kappa = vals


def with_gains(gains: BaselineGains, **changes: float) -> BaselineGains:
    """``gains`` with some entries replaced (a tuning candidate)."""
    return replace(gains, **changes)
