"""Generalized plant (15) in road-relative coordinates: quarter car + weights + input filter.

Coordinates a car can observe (deviation from eq. 4, which uses absolute positions): the
plant state is x = [zdef, zs_dot, zt, zus_dot] with zdef = zs - zus (height sensor),
zt = zus - zr the tyre deflection (from the two accelerometers: ms zs_ddot + mus zus_ddot =
-kt zt), and the two absolute velocities (integrated accelerations). The disturbance is the
road *rate* zr_dot = Wr w~: a static road offset moves nothing (x = 0 is the equilibrium for
any constant zr, so |zr -> zdef| -> 0 at DC), and the rate of an ISO 8608 road is white at
constant speed.

Damper: the force is c_b zdef_dot + u, c_b the base damping (weights.c_base_scale * c0). For
the fault-adapted design a leaking damper with efficiency alpha delivers alpha c_b zdef_dot +
u when the request compensates the active part (F_req = c_b zdef_dot + u / alpha): A(alpha)
is affine in alpha, B2 does not depend on it.

State xi = [x (4), q_zs (2), q_zt (2), q_zdef, uf]. As in the previous design the force u is the
state uf of the input filter uf' = wf (v - uf) (deviation 1), so B2 and D12 do not depend
on rho and the closed loop is affine in (rho, alpha).

Performance outputs z = [Wzs zs_ddot, Wzt zt, Wzdef zdef, rho uf, wv v]; D11 = 0. Wzdef is a
low-pass kzdef wd / (s + wd): suspension travel matters at and below the body mode, comfort
(Wzs) above it; so the design is hard at low and soft at high frequency.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fmus.core.model import QuarterCarParameters

from .weights import Weights

PLANT_STATES = ("zdef", "zs_dot", "zt", "zus_dot")
STATE_NAMES = PLANT_STATES + ("q_zs1", "q_zs2", "q_zt1", "q_zt2", "q_zdef", "uf")
N_PLANT = 4
N_XI = len(STATE_NAMES)
UF = N_XI - 1
N_Z = 5


@dataclass(frozen=True)
class GeneralizedPlant:
    """xi' = A xi + B1 w + B2 v ; z = (C1a + rho C1b) xi + D12 v (D11 = 0)."""

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1a: np.ndarray
    C1b: np.ndarray
    D12: np.ndarray
    D11: np.ndarray

    def C1(self, rho: float) -> np.ndarray:
        return self.C1a + rho * self.C1b


def base_damping(p: QuarterCarParameters, w: Weights) -> float:
    """c_b [N s/m]: the passive part of the requested force (c0 times c_base_scale)."""
    return w.c_base_scale * p.c0


def plant_matrices(p: QuarterCarParameters, c: float):
    """Road-relative quarter car with damper c: x' = A x + Bf F + Br zr_dot, F the extra force
    pushing the body down and the wheel up (as u in eq. 4)."""
    ms, mus, ks, kt = p.ms, p.mus, p.ks, p.kt
    A = np.array([
        [0.0, 1.0, 0.0, -1.0],
        [-ks / ms, -c / ms, 0.0, c / ms],
        [0.0, 0.0, 0.0, 1.0],
        [ks / mus, c / mus, -kt / mus, -c / mus],
    ])
    Bf = np.array([0.0, -1.0 / ms, 0.0, 1.0 / mus])
    Br = np.array([0.0, 0.0, -1.0, 0.0])
    return A, Bf, Br


def _second_order(k: float, w: float, xi1: float, xi2: float):
    """k (s^2+2 xi1 w s+w^2)/(s^2+2 xi2 w s+w^2) as (Aq, bq, cq, d) with states of the
    input's magnitude: q1' = w q2, q2' = -w q1 - 2 xi2 w q2 + w in."""
    Aq = np.array([[0.0, w], [-w, -2.0 * xi2 * w]])
    bq = np.array([0.0, w])
    cq = np.array([0.0, 2.0 * k * (xi1 - xi2)])
    return Aq, bq, cq, k


def comfort_filter(w: Weights):
    """Wzs as (Aq, bq, cq, d): its states q_zs are driven by bq zs_ddot."""
    return _second_order(w.kzs, w.w_zs, w.xi_zs1, w.xi_zs2)


def build(p: QuarterCarParameters, w: Weights, alpha: float = 1.0) -> GeneralizedPlant:
    """The generalized plant (15) with the weights of :mod:`weights`; damper efficiency
    ``alpha`` scales the passive part of the force (fault-adapted design)."""
    Ap, Bf, Br = plant_matrices(p, alpha * base_damping(p, w))
    fu = w.force_unit
    A = np.zeros((N_XI, N_XI))
    A[:4, :4] = Ap
    A[:4, UF] = Bf * fu
    a_row = A[1, :].copy()  # zs_ddot = a_row xi
    e_zt = np.zeros(N_XI)
    e_zt[2] = 1.0
    Aq, bq, cq, dzs = comfort_filter(w)
    A[4:6, 4:6] = Aq
    A[4:6, :] += np.outer(bq, a_row)
    Aq2, bq2, cq2, dzt = _second_order(w.kzt, w.w_zt, w.xi_zt1, w.xi_zt2)
    A[6:8, 6:8] = Aq2
    A[6:8, :] += np.outer(bq2, e_zt)
    wf = w.w_filter
    A[UF, UF] = -wf
    B1 = np.zeros((N_XI, 1))
    B1[:4, 0] = Br * w.road_rate
    B2 = np.zeros((N_XI, 1))
    B2[UF, 0] = wf
    C1a = np.zeros((N_Z, N_XI))
    C1a[0, :] = dzs * a_row
    C1a[0, 4:6] += cq
    C1a[1, :] = dzt * e_zt
    C1a[1, 6:8] += cq2
    wd = w.w_zdef
    A[8, 8] = -wd
    A[8, 0] = wd
    C1a[2, 8] = w.kzdef
    C1b = np.zeros((N_Z, N_XI))
    C1b[3, UF] = 1.0
    D12 = np.zeros((N_Z, 1))
    D12[4, 0] = w.wv
    D11 = np.zeros((N_Z, 1))
    return GeneralizedPlant(A=A, B1=B1, B2=B2, C1a=C1a, C1b=C1b, D12=D12, D11=D11)


def interpolate(K_min: np.ndarray, K_max: np.ndarray, rho: float,
                rho_min: float, rho_max: float) -> np.ndarray:
    """Convex combination (19) of the vertex gains."""
    lam = (rho - rho_min) / (rho_max - rho_min)
    return (1.0 - lam) * K_min + lam * K_max


def closed_loop(g: GeneralizedPlant, K: np.ndarray, rho: float):
    """Frozen-rho closed loop (A + B2 K, B1, C1(rho) + D12 K, D11) from w~ to z."""
    return g.A + g.B2 @ K, g.B1, g.C1(rho) + g.D12 @ K, g.D11


def physical_channels(p: QuarterCarParameters, w: Weights, K: np.ndarray | None,
                      alpha: float = 1.0):
    """Closed loop from zr [m] to (zs_ddot, zus, zdef) in SI units as (A, B, C, D);
    K=None: passive c_b. The plant is driven by zr_dot = s zr: with x = q + B zr the state
    q obeys q' = A q + A B zr, and y = C q + (C B + [0, 1, 0]) zr (zus = zt + zr)."""
    g = build(p, w, alpha)
    Acl = g.A if K is None else g.A + g.B2 @ K
    B = g.B1 / w.road_rate
    C = np.zeros((3, N_XI))
    C[0, :] = Acl[1, :]
    C[1, 2] = 1.0
    C[2, 0] = 1.0
    D = C @ B
    D[1, 0] += 1.0
    return Acl, Acl @ B, C, D


def passive_channels(p: QuarterCarParameters, c: float):
    """Passive car with damper c (absolute coordinates of eq. 4), zr [m] ->
    (zs_ddot, zus, zdef)."""
    from fmus.core.model import state_space

    ss = state_space(p, c)
    C = np.vstack([ss.A[1, :], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, -1.0, 0.0]])
    return ss.A, ss.B1, C, np.zeros((3, 1))
