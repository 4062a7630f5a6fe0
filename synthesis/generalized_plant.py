"""Generalized plant (15): quarter car (4) + weights + the fast input filter.

State xi = [x (zs, zs_dot, zus, zus_dot), q_zs (2), q_zus (2), uf], input
w~ (normalised road, zr = Wzr w~), command v (kN). Deviation from the paper: the force
added to c0 zdef_dot is the state uf of a strictly proper filter uf' = wf (v - uf), and the
rho-weighted output is rho * uf. Then B2 and D12 do not depend on rho, the closed loop with
K(rho) = affine interpolation (19) is affine in rho, and the vertex LMIs (18) with a common
P certify every frozen rho in between (with the paper's Wu(rho) u on the direct input the
output term rho K(rho) is quadratic in rho and only the vertices are certified).

Performance outputs z = [Wzs zs_ddot, Wzus zus, rho uf, wv v]; D11 = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fmus.core.model import QuarterCarParameters, state_space

from .weights import Weights

STATE_NAMES = ("zs", "zs_dot", "zus", "zus_dot", "q_zs1", "q_zs2", "q_zus1", "q_zus2", "uf")
N_PLANT = 4
N_XI = len(STATE_NAMES)
UF = N_XI - 1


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


def _second_order(k: float, w: float, xi1: float, xi2: float):
    """k (s^2+2 xi1 w s+w^2)/(s^2+2 xi2 w s+w^2) as (Aq, bq, cq, d) with states of the
    input's magnitude: q1' = w q2, q2' = -w q1 - 2 xi2 w q2 + w in."""
    Aq = np.array([[0.0, w], [-w, -2.0 * xi2 * w]])
    bq = np.array([0.0, w])
    cq = np.array([0.0, 2.0 * k * (xi1 - xi2)])
    return Aq, bq, cq, k


def build(p: QuarterCarParameters, w: Weights) -> GeneralizedPlant:
    """The generalized plant of eq. (15) with the weights of :mod:`weights`."""
    ss = state_space(p)
    fu = w.force_unit
    A = np.zeros((N_XI, N_XI))
    A[:4, :4] = ss.A
    A[:4, UF] = ss.B2[:, 0] * fu
    # signals driving the weights: zs_ddot = a_row xi, zus = e_zus xi
    a_row = A[1, :].copy()
    e_zus = np.zeros(N_XI)
    e_zus[2] = 1.0
    Aq, bq, cq, dzs = _second_order(w.kzs, w.w_zs, w.xi_zs1, w.xi_zs2)
    A[4:6, 4:6] = Aq
    A[4:6, :] += np.outer(bq, a_row)
    Aq2, bq2, cq2, dzus = _second_order(w.kzus, w.w_zus, w.xi_zus1, w.xi_zus2)
    A[6:8, 6:8] = Aq2
    A[6:8, :] += np.outer(bq2, e_zus)
    wf = w.w_filter
    A[UF, UF] = -wf
    B1 = np.zeros((N_XI, 1))
    B1[:4, 0] = ss.B1[:, 0] * w.wzr
    B2 = np.zeros((N_XI, 1))
    B2[UF, 0] = wf
    C1a = np.zeros((4, N_XI))
    C1a[0, :] = dzs * a_row
    C1a[0, 4:6] += cq
    C1a[1, :] = dzus * e_zus
    C1a[1, 6:8] += cq2
    C1b = np.zeros((4, N_XI))
    C1b[2, UF] = 1.0
    D12 = np.array([[0.0], [0.0], [0.0], [w.wv]])
    D11 = np.zeros((4, 1))
    return GeneralizedPlant(A=A, B1=B1, B2=B2, C1a=C1a, C1b=C1b, D12=D12, D11=D11)


def interpolate(K_min: np.ndarray, K_max: np.ndarray, rho: float,
                rho_min: float, rho_max: float) -> np.ndarray:
    """Convex combination (19) of the vertex gains."""
    lam = (rho - rho_min) / (rho_max - rho_min)
    return (1.0 - lam) * K_min + lam * K_max


def closed_loop(g: GeneralizedPlant, K: np.ndarray, rho: float):
    """Frozen-rho closed loop (A + B2 K, B1, C1(rho) + D12 K, D11) from w~ to z."""
    return g.A + g.B2 @ K, g.B1, g.C1(rho) + g.D12 @ K, g.D11


def physical_channels(p: QuarterCarParameters, w: Weights, K: np.ndarray | None):
    """Closed loop from zr [m] to (zs_ddot, zus, zdef) in SI units; K=None: passive c0."""
    g = build(p, w)
    Acl = g.A if K is None else g.A + g.B2 @ K
    B = g.B1 / w.wzr
    C = np.zeros((3, N_XI))
    C[0, :] = g.A[1, :]
    C[1, 2] = 1.0
    C[2, 0], C[2, 2] = 1.0, -1.0
    return Acl, B, C


def passive_channels(p: QuarterCarParameters, c: float):
    """Passive car with damper c, zr [m] -> (zs_ddot, zus, zdef)."""
    ss = state_space(p, c)
    C = np.vstack([ss.A[1, :], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, -1.0, 0.0]])
    return ss.A, ss.B1, C
