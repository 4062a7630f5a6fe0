"""Polytopic LPV state feedback, LMI (18), with a common P and per-vertex levels.

For each vertex i (rho_min, rho_max), with X = P (common) and Y_i = K_i X:

    [ A X + B2 Y_i + (.)^T   B1    (C1(rho_i) X + D12 Y_i)^T ]
    [        *               -I          D11^T              ]  <  0
    [        *                *        -g_i I               ]

g_i = gamma_i^2. Because B2, D12 are rho-independent (input filter, generalized_plant.py),
the LMI is affine in (rho, Y, g): it then holds at every frozen rho with the interpolated
Y(rho), g(rho), i.e. the closed loop with K(rho) of (19) has norm <= sqrt(g(rho)).

Numerics: states are scaled by a diagonal T (open-loop Gramian magnitudes) so that CLARABEL
returns status exactly "optimal"; any other status raises SynthesisError.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from fmus.errors import SynthesisError

from .generalized_plant import UF, GeneralizedPlant

MARGIN = 1e-6  # strictness of the LMIs (scaled units)


def solve_checked(prob: cp.Problem, what: str) -> None:
    """Solve with CLARABEL; anything but 'optimal' is an error with a clear message."""
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:  # pragma: no cover - solver crash
        raise SynthesisError(f"{what}: CLARABEL failed ({exc})") from exc
    if prob.status != cp.OPTIMAL:
        raise SynthesisError(
            f"{what}: solver status is {prob.status!r}, expected 'optimal'; "
            "the solution is not used (infeasible or badly scaled problem)"
        )


def state_scaling(g: GeneralizedPlant) -> np.ndarray:
    """Diagonal scaling from the open-loop (K = 0) controllability Gramian; uf scale 1."""
    Wc = sla.solve_continuous_lyapunov(g.A, -g.B1 @ g.B1.T)
    d = np.sqrt(np.maximum(np.diag(Wc), 0.0))
    d[UF] = 1.0
    d[d < 1e-9] = 1.0
    return d


class VertexLmi:
    """The vertex LMIs (18) with a common X = P as a parametrised cvxpy problem (re-solved
    for the level scan).

    ``vertices``: (generalized plant, rho) per vertex; ``capped``: per vertex, whether its
    level is bounded by ``cap`` (the rho_max vertices) or minimised (the rho_min vertices).
    The scaling T is that of the first vertex's plant."""

    def __init__(self, vertices: list[tuple[GeneralizedPlant, float]], capped: list[bool],
                 pole_radius: float):
        self.vertices, self.capped = vertices, list(capped)
        g0 = vertices[0][0]
        d = state_scaling(g0)
        self.T = np.diag(d)
        Ti = np.diag(1.0 / d)
        n, nz = g0.A.shape[0], g0.C1a.shape[0]
        nv = len(vertices)
        self.X = cp.Variable((n, n), symmetric=True)
        self.Y = [cp.Variable((1, n)) for _ in range(nv)]
        self.gam2 = cp.Variable(nv)
        self.cap = [cp.Parameter(nonneg=True) for _ in range(nv)]  # bounds on capped g_i
        cons = [self.X >> MARGIN * np.eye(n)]
        for i, (g, r) in enumerate(vertices):
            A, B1, B2 = Ti @ g.A @ self.T, Ti @ g.B1, Ti @ g.B2
            C1 = g.C1(r) @ self.T
            AX = A @ self.X + B2 @ self.Y[i]
            Z = C1 @ self.X + g.D12 @ self.Y[i]
            M = cp.bmat([
                [AX + AX.T, B1, Z.T],
                [B1.T, -np.eye(1), g.D11.T],
                [Z, g.D11, -self.gam2[i] * np.eye(nz)],
            ])
            m = M.shape[0]
            cons.append(0.5 * (M + M.T) << -MARGIN * np.eye(m))
            # closed-loop poles in the disk |s| < pole_radius (implementable at 1 ms)
            D = cp.bmat([[-pole_radius * self.X, AX], [AX.T, -pole_radius * self.X]])
            cons.append(0.5 * (D + D.T) << -MARGIN * np.eye(2 * n))
            if self.capped[i]:
                cons.append(self.gam2[i] <= self.cap[i])
        free = [i for i in range(nv) if not self.capped[i]]
        objective = sum(self.gam2[i] for i in free) + 1e-3 * sum(
            self.gam2[i] for i in range(nv) if self.capped[i])
        self.prob = cp.Problem(cp.Minimize(objective), cons)

    def solve(self, caps: list[float]):
        """Minimise the free levels with each capped level <= its cap; returns
        (gains K_i, levels gamma_i, status)."""
        for i, c in enumerate(caps):
            self.cap[i].value = float(c) ** 2 if self.capped[i] else 0.0
        what = ", ".join(f"{c:.4g}" for c, m in zip(caps, self.capped) if m)
        solve_checked(self.prob, f"LMI (18) with capped levels <= {what}")
        Xs = self.X.value
        Ti = np.linalg.inv(self.T)
        Ks = [(Y.value @ np.linalg.inv(Xs)) @ Ti for Y in self.Y]
        gam = np.sqrt(np.maximum(self.gam2.value, 0.0))
        return Ks, gam, self.prob.status
