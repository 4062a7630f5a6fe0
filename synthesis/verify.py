"""Independent H-infinity norm checks (no reuse of the LMI).

hinf_norm: Hamiltonian bisection (Boyd-Balakrishnan-Kabamba) for strictly proper systems,
started from a dense frequency sweep lower bound; the imaginary-axis eigenvalue test of
H(gamma) = [[A, B B^T/gamma^2], [-C^T C, -A^T]] decides gamma < ||G||inf.
"""

from __future__ import annotations

import numpy as np


def freq_response(A, B, C, w: np.ndarray, D=None) -> np.ndarray:
    """Frequency response G(jw), shape (len(w), ny, nu)."""
    n = A.shape[0]
    out = np.empty((len(w), C.shape[0], B.shape[1]), dtype=complex)
    eye = np.eye(n)
    for i, wi in enumerate(w):
        out[i] = C @ np.linalg.solve(1j * wi * eye - A, B)
        if D is not None:
            out[i] += D
    return out


def sigma_max(A, B, C, w: np.ndarray) -> np.ndarray:
    G = freq_response(A, B, C, w)
    return np.array([np.linalg.norm(g, 2) for g in G])


def is_stable(A, margin: float = 0.0) -> bool:
    return bool(np.max(np.linalg.eigvals(A).real) < -margin)


def _has_imag_eig(A, B, C, gamma: float, tol: float = 1e-8) -> bool:
    n = A.shape[0]
    H = np.block([[A, (B @ B.T) / gamma**2], [-C.T @ C, -A.T]])
    ev = np.linalg.eigvals(H)
    scale = max(1.0, np.max(np.abs(ev)))
    return bool(np.any(np.abs(ev.real) < tol * scale)) and n > 0


def hinf_norm(A, B, C, D=None, rtol: float = 1e-7) -> tuple[float, float]:
    """(||C (sI - A)^-1 B||inf, peak frequency in rad/s) of a stable strictly proper system."""
    if D is not None and np.any(np.asarray(D) != 0.0):
        raise ValueError("hinf_norm: only strictly proper systems (D = 0) are handled")
    if not is_stable(A):
        return float("inf"), float("nan")
    ev = np.linalg.eigvals(A)
    wgrid = np.unique(np.concatenate([np.logspace(-2, 4, 600), np.abs(ev)]))
    s = sigma_max(A, B, C, wgrid)
    i = int(np.argmax(s))
    lo, wpk = float(s[i]), float(wgrid[i])
    if lo == 0.0:
        return 0.0, 0.0
    hi = lo * 2.0
    while _has_imag_eig(A, B, C, hi):
        hi *= 2.0
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if _has_imag_eig(A, B, C, mid):
            lo = mid
        else:
            hi = mid
    return hi, wpk
