"""Theorem 1 of the paper (Rodrigues et al. 2014): LMIs (7), (8), relaxation (11), as written,
and a structural analysis of the quarter car (4) with y = [zdef, zdef_dot].

The analysis reports in plain words whether Theorem 1 can be satisfied and why not.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from fmus.core.model import QuarterCarParameters, state_space


def invariant_zeros(A, B, C, tol: float = 1e-7) -> list[complex]:
    """Finite s where rank [[sI - A, -B], [C, 0]] drops below its normal rank."""
    n, m = A.shape[0], B.shape[1]
    M = np.block([[A, B], [C, np.zeros((C.shape[0], m))]])
    N = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((C.shape[0], n + m))]])
    rng = np.random.default_rng(0)
    U = np.linalg.qr(rng.standard_normal((M.shape[0], n + m)))[0]
    import scipy.linalg as sla

    ev = sla.eigvals(U.T @ M, U.T @ N)
    ev = ev[np.isfinite(ev)]
    normal = np.linalg.matrix_rank(M - 1.2345 * N)
    ev = ev[np.abs(ev) < 1e6]  # spurious (infinite) eigenvalues of the random square-down
    out = []
    for z in ev:
        sv = np.linalg.svd(M - z * N, compute_uv=False)
        if sv[normal - 1] < tol * max(1.0, sv[0]):
            zr = 0.0 if abs(z.real) < 1e-3 else round(float(z.real), 6)
            zi = 0.0 if abs(z.imag) < 1e-3 else round(float(z.imag), 6)
            out.append(complex(zr, zi))
    return sorted(out, key=lambda z: (round(z.real, 6), round(z.imag, 6)))


# eigenvalues closer than this [1/s] are one mode: a multiple eigenvalue of a defective
# matrix splits by about (machine epsilon x norm)^(1/k) in floating point (T1 A has a
# triple eigenvalue at 0 that LAPACK returns as a ~5e-5 triangle, oriented differently by
# different numpy builds)
MODE_TOL = 1e-3


def _distinct_modes(eigenvalues) -> list[complex]:
    """The distinct modes of a spectrum: parts within MODE_TOL of 0 snapped to 0, values
    within MODE_TOL of one another merged, rounded to 6 decimals, sorted."""
    out: list[complex] = []
    for lam in eigenvalues:
        z = complex(0.0 if abs(lam.real) < MODE_TOL else round(float(lam.real), 6),
                    0.0 if abs(lam.imag) < MODE_TOL else round(float(lam.imag), 6))
        if all(abs(z - o) >= MODE_TOL for o in out):
            out.append(z)
    return sorted(out, key=lambda z: (z.real, z.imag))


def structural_analysis(p: QuarterCarParameters) -> dict:
    ss = state_space(p)
    A, B1, E, C = ss.A, ss.B1, ss.E, ss.C
    n = A.shape[0]
    obs = np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)])
    CB1 = C @ B1
    T2 = B1 @ np.linalg.pinv(CB1)  # solves T1 B1 = (I - T2 C) B1 = 0 when rank CB1 = rank B1
    T1 = np.eye(n) - T2 @ C
    T1A = T1 @ A
    # detectability of (T1 A, C): PBH at each distinct closed-right-half-plane eigenvalue
    undetect = []
    for lam in _distinct_modes(np.linalg.eigvals(T1A)):
        if lam.real >= 0.0:
            r = np.linalg.matrix_rank(np.vstack([lam * np.eye(n) - T1A, C]), tol=1e-8)
            if r < n:
                undetect.append(lam)
    CT1E = C @ T1 @ E
    z_b1 = invariant_zeros(A, B1, C)
    z_e = invariant_zeros(A, E, C)
    r = {
        "rank_CE": int(np.linalg.matrix_rank(C @ E)),
        "rank_CB1": int(np.linalg.matrix_rank(CB1)),
        "rank_C_B1_E": int(np.linalg.matrix_rank(C @ np.hstack([B1, E]))),
        "observable_A_C": bool(np.linalg.matrix_rank(obs) == n),
        "T2_exists": bool(np.allclose(T1 @ B1, 0.0, atol=1e-12)),
        "T1B1_norm": float(np.linalg.norm(T1 @ B1)),
        "zeros_A_B1_C": [[z.real, z.imag] for z in z_b1],
        "zeros_A_E_C": [[z.real, z.imag] for z in z_e],
        "detectable_T1A_C": not undetect,
        "undetectable_modes_T1A_C": [[z.real, z.imag] for z in undetect],
        "C_T1_E": CT1E.ravel().tolist(),
        "C_T1_E_is_zero": bool(np.allclose(CT1E, 0.0, atol=1e-9)),
    }
    return r


def theorem1_lmis(p: QuarterCarParameters, sigma: float = 1.0, mu: float = 1.0) -> dict:
    """LMI (7) with the relaxation (11) of the equality (8), solved with CLARABEL."""
    ss = state_space(p)
    A, B1, E, C = ss.A, ss.B1, ss.E, ss.C
    n, r, pp = A.shape[0], E.shape[1], C.shape[0]
    T1 = np.eye(n) - B1 @ np.linalg.pinv(C @ B1) @ C
    T1A = T1 @ A
    # scale the states (positions ~1 cm, speeds ~0.1 m/s) for conditioning
    S = np.diag([0.01, 0.1, 0.01, 0.1])
    Si = np.linalg.inv(S)
    T1A, Es, Cs = Si @ T1A @ S, Si @ E * 100.0, C @ S
    Q = cp.Variable((n, n), symmetric=True)
    P1 = cp.Variable((n, n), symmetric=True)
    P2 = cp.Variable((r, r), symmetric=True)
    P3 = cp.Variable((r, r), symmetric=True)
    W = cp.Variable((n, pp))
    U = cp.Variable((r, pp))
    g = cp.Variable()
    eps = 1e-6
    Pi = T1A.T @ Q + Q @ T1A + Cs.T @ W.T + W @ Cs + P1 / mu
    L21 = -(1.0 / sigma) * Es.T @ (Q @ T1A + W @ Cs)
    L22 = -(2.0 / sigma) * Es.T @ Q @ Es + (P2 + P3) / (sigma * mu)
    L = cp.bmat([[Pi, L21.T], [L21, L22]])
    R = Es.T @ Q - U @ Cs
    L11 = cp.bmat([[g * np.eye(r), R], [R.T, g * np.eye(n)]])
    cons = [Q >> eps * np.eye(n), P1 >> eps * np.eye(n), P2 >> eps, P3 >> eps,
            0.5 * (L + L.T) << -eps * np.eye(n + r), 0.5 * (L11 + L11.T) >> 0,
            cp.norm(Q, "fro") <= 1e3]
    prob = cp.Problem(cp.Minimize(g), cons)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.solve(solver=cp.CLARABEL)
    return {"status": prob.status, "gamma_11": None if g.value is None else float(g.value),
            "sigma": sigma, "mu": mu}


def analyse(p: QuarterCarParameters) -> dict:
    """Structural findings + LMI outcome + a plain-words verdict."""
    s = structural_analysis(p)
    lmi = theorem1_lmis(p)
    reasons = []
    if not s["detectable_T1A_C"]:
        reasons.append(
            "with T1 B1 = 0 the pair (T1 A, C) is not detectable (modes "
            f"{s['undetectable_modes_T1A_C']}), so no Hurwitz N = T1 A - K C exists and LMI (7) "
            "is infeasible: (A, B1, C) has invariant zeros "
            f"{s['zeros_A_B1_C']} (the road enters where y cannot separate it)")
    if s["C_T1_E_is_zero"]:
        reasons.append("C T1 E = 0: decoupling the road also hides the fault from y")
    if s["zeros_A_E_C"]:
        reasons.append(
            f"(A, E, C) has invariant zeros {s['zeros_A_E_C']} on the imaginary axis, so "
            "E^T Q = U C of (8) with Q > 0 cannot hold (not strictly positive real)")
    feasible = lmi["status"] == cp.OPTIMAL and not reasons
    if lmi["status"] != cp.OPTIMAL:
        reasons.append(f"CLARABEL status for LMI (7) + (11): {lmi['status']}")
    return {"structure": s, "lmi": lmi, "feasible": bool(feasible),
            "reason": "Theorem 1 cannot be satisfied: " + "; ".join(reasons) if reasons
            else "Theorem 1 is satisfiable"}
