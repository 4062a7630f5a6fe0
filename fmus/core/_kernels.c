/* Compiled per-step kernels of the FMU cores (fmus/core/native.py loads them).
 *
 * Each function is the per-step arithmetic of one Python core, written out in C with the
 * same floating-point operations, so that a communication step costs a few hundred
 * nanoseconds instead of tens of microseconds of interpreted Python and small numpy
 * calls. The Python cores stay the reference: tests/cores/test_kernels.py checks each kernel
 * against them (bit-identical where the Python is scalar code, within a stated tolerance
 * where it is numpy linear algebra, whose summation order differs).
 *
 * Compiled with -ffp-contract=off (no fused multiply-add): the results are those of
 * IEEE double arithmetic in the written order, whatever the optimisation level.
 *
 *   expm        lpv_controller.expm         (scaling and squaring, Taylor degree 18)
 *   plant_rk4   QuarterCar.step_reference  (quarter_car.py, eq. 1-3)
 *   law_step    LpvController.step          (lpv_controller.py, eq. 13, 14, 19)
 *   fafe_step   FafeEstimator.step          (fafe.py, the three Kalman filters)
 *   observer_step SuspensionObserver.update (suspension_observer.py, the time-varying
 *                 Kalman filter)
 *   sensors_step  SensorFafeEstimator.step  (fafe_sensors.py with deflection_rate.py,
 *                 noise_check.py, damper_efficiency.py, lowpass.py, washout.py)
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* Python's max(a, b) / min(a, b) for floats: the first argument unless the second is
 * strictly larger / smaller (the same result for -0.0 and 0.0 as the Python code). */
#define PYMAX(a, b) ((b) > (a) ? (b) : (a))
#define PYMIN(a, b) ((b) < (a) ? (b) : (a))
#define CLIP(x, lo, hi) ((x) < (lo) ? (lo) : (x) > (hi) ? (hi) : (x))

static int doubles(PyObject *const *args, Py_ssize_t first, Py_ssize_t n, double *out) {
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *o = args[first + i];
        out[i] = PyFloat_CheckExact(o) ? PyFloat_AS_DOUBLE(o) : PyFloat_AsDouble(o);
        if (out[i] == -1.0 && PyErr_Occurred())
            return -1;
    }
    return 0;
}

static int nargs_is(const char *name, Py_ssize_t nargs, Py_ssize_t want) {
    if (nargs == want)
        return 0;
    PyErr_Format(PyExc_TypeError, "%s takes %zd arguments (%zd given)", name, want, nargs);
    return -1;
}

/* A C-contiguous float64 buffer of exactly n doubles (writable if asked). */
static double *f64(PyObject *obj, Py_buffer *view, Py_ssize_t n, int writable,
                   const char *name) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) != 0)
        return NULL;
    if (view->itemsize != 8 || (view->format && strcmp(view->format, "d") != 0)
        || view->len != n * 8) {
        PyErr_Format(PyExc_ValueError, "%s must be %zd contiguous float64 values", name, n);
        PyBuffer_Release(view);
        return NULL;
    }
    return (double *)view->buf;
}

/* n from a Python int, in [1, max] (0), or -1 with the exception set */
static int size_arg(const char *name, PyObject *o, Py_ssize_t max, Py_ssize_t *n) {
    *n = PyLong_AsSsize_t(o);
    if (*n == -1 && PyErr_Occurred())
        return -1;
    if (*n < 1 || *n > max) {
        PyErr_Format(PyExc_ValueError, "%s: n = %zd must be in [1, %zd]", name, *n, max);
        return -1;
    }
    return 0;
}

/* ---- lpv_controller.expm ----------------------------------------------------------- */

#define EXPM_MAX 32

/* expm(M, E, n): E = exp(M) for the n x n M, the algorithm of lpv_controller.expm:
 * scaled by 2^-s to a max row sum <= 0.25, Taylor polynomial of degree 18, squared s
 * times. (The ZOH of the LPV filter at every new rho, 11 x 11: ~40 us with its Python
 * wrapper instead of ~100 us.) */
static PyObject *expm_k(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    Py_ssize_t n;
    if (nargs_is("expm", nargs, 3) || size_arg("expm", args[2], EXPM_MAX, &n))
        return NULL;
    Py_buffer vm, ve;
    const double *M = f64(args[0], &vm, n * n, 0, "M");
    if (!M)
        return NULL;
    double *E = f64(args[1], &ve, n * n, 1, "E");
    if (!E) {
        PyBuffer_Release(&vm);
        return NULL;
    }
    double nrm = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double r = 0.0;
        for (Py_ssize_t j = 0; j < n; j++)
            r += fabs(M[i * n + j]);
        if (!(r <= nrm)) nrm = r;  /* a NaN row sum propagates */
    }
    if (!isfinite(nrm)) {  /* the Python code raises too (math.log2 of inf / nan) */
        PyBuffer_Release(&vm);
        PyBuffer_Release(&ve);
        PyErr_SetString(PyExc_ValueError, "expm: M must be finite");
        return NULL;
    }
    int sq = nrm > 0.25 ? (int)ceil(log2(nrm / 0.25)) : 0;
    if (sq < 0) sq = 0;
    double scale = pow(2.0, (double)sq);
    double A[EXPM_MAX * EXPM_MAX], T[EXPM_MAX * EXPM_MAX], W[EXPM_MAX * EXPM_MAX];
    for (Py_ssize_t i = 0; i < n * n; i++) {
        A[i] = M[i] / scale;
        E[i] = T[i] = 0.0;
    }
    for (Py_ssize_t i = 0; i < n; i++)
        E[i * n + i] = T[i * n + i] = 1.0;
    for (int k = 1; k <= 18; k++) {
        for (Py_ssize_t i = 0; i < n; i++)
            for (Py_ssize_t j = 0; j < n; j++) {
                double acc = 0.0;
                for (Py_ssize_t l = 0; l < n; l++)
                    acc += T[i * n + l] * A[l * n + j];
                W[i * n + j] = acc;
            }
        for (Py_ssize_t i = 0; i < n * n; i++) {
            T[i] = W[i] / (double)k;
            E[i] += T[i];
        }
    }
    for (int q = 0; q < sq; q++) {
        for (Py_ssize_t i = 0; i < n; i++)
            for (Py_ssize_t j = 0; j < n; j++) {
                double acc = 0.0;
                for (Py_ssize_t l = 0; l < n; l++)
                    acc += E[i * n + l] * E[l * n + j];
                W[i * n + j] = acc;
            }
        memcpy(E, W, (size_t)(n * n) * sizeof(double));
    }
    PyBuffer_Release(&vm);
    PyBuffer_Release(&ve);
    Py_RETURN_NONE;
}

/* ---- plant: QuarterCar.step_reference --------------------------------------------- */

/* One RK4 stage of eq. (1) at y with the road at r: the derivative (a, b, c, d), the
 * damper force alpha * proj_D(F_req) at y's deflection rate (model.delivered_force). */
static inline void stage(double y0, double y1, double y2, double y3, double r,
                         const double *q, double F_req, double alpha, double *k) {
    /* q: ms, mus, ks, kt, c_min, c_max */
    double v = y1 - y3, lo = q[4] * v, hi = q[5] * v, t;
    if (lo > hi) { t = lo; lo = hi; hi = t; }
    double F_sa = alpha * (F_req < lo ? lo : F_req > hi ? hi : F_req);
    double F_spring = q[2] * (y0 - y2);
    k[0] = y1;
    k[1] = (-F_spring - F_sa) / q[0];
    k[2] = y3;
    k[3] = (F_spring + F_sa - q[3] * (y2 - r)) / q[1];
}

static PyObject *plant_rk4(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    double a[16];
    if (nargs_is("plant_rk4", nargs, 16) || doubles(args, 0, 16, a))
        return NULL;
    double zs = a[0], vs = a[1], zus = a[2], vus = a[3], h = a[4], max_substep = a[5];
    const double *q = a + 6;  /* ms, mus, ks, kt, c_min, c_max */
    double zr = a[12], zr_dot = a[13], F_req = a[14], alpha = a[15];
    double steps = ceil(h / max_substep - 1e-9);
    if (!(steps < 1e9)) {
        PyErr_SetString(PyExc_ValueError, "plant_rk4: h / max_substep must be < 1e9");
        return NULL;
    }
    long n = steps < 1.0 ? 1 : (long)steps;
    double dt = h / (double)n, half = 0.5 * dt, sixth = dt / 6.0;
    for (long i = 0; i < n; i++) {
        double t0 = (double)i * dt;
        double r0 = zr + zr_dot * t0;
        double r1 = zr + zr_dot * (t0 + 0.5 * dt);
        double r2 = zr + zr_dot * (t0 + dt);
        double k1[4], k2[4], k3[4], k4[4];
        stage(zs, vs, zus, vus, r0, q, F_req, alpha, k1);
        stage(zs + half * k1[0], vs + half * k1[1], zus + half * k1[2], vus + half * k1[3],
              r1, q, F_req, alpha, k2);
        stage(zs + half * k2[0], vs + half * k2[1], zus + half * k2[2], vus + half * k2[3],
              r1, q, F_req, alpha, k3);
        stage(zs + dt * k3[0], vs + dt * k3[1], zus + dt * k3[2], vus + dt * k3[3], r2, q,
              F_req, alpha, k4);
        zs = zs + sixth * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
        vs = vs + sixth * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
        zus = zus + sixth * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]);
        vus = vus + sixth * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]);
    }
    return Py_BuildValue("(dddd)", zs, vs, zus, vus);
}

/* ---- controller: LpvController.step (+ ExcitationSchedule.update) ------------------ */

enum { LAW_FT, LAW_SCHED, LAW_FLOOR, LAW_CB, LAW_FU, LAW_CMIN, LAW_CMAX, LAW_MU,
       LAW_RHO_MIN, LAW_RHO_MAX, LAW_TAU_S, LAW_TAU_L, LAW_R0, LAW_R1, LAW_WHP, LAW_PHI0,
       LAW_PHI1, LAW_SNR0, LAW_SNR1, LAW_TAU_REL, LAW_KURT0, LAW_KURT1, LAW_PHIL0,
       LAW_PHIL1, LAW_VGUARD, LAW_CGUARD, LAW_VFLOOR, LAW_N };
#define ETA_MAX 32

/* law_step(Phi, Gam, eta, sched, cfg, n, h, x0, x1, x2, x3, zs_ddot, alpha_hat, v_var)
 *   Phi (n x n), Gam (n x 5): the sample's ZOH of the filter with K(rho) closed around
 *   it; eta (n, updated); sched (8: e_s, e_l, e_hp, v_hp, v_prev, kappa, e_4, e_hpl,
 *   updated); cfg:
 *   LAW_N constants (see lpv_controller.py, _native_config). Returns (F_req, u, rho, eps,
 *   kappa). */
static PyObject *law_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    Py_ssize_t n;
    if (nargs_is("law_step", nargs, 14) || size_arg("law_step", args[5], ETA_MAX, &n))
        return NULL;
    double a[8];
    if (doubles(args, 6, 8, a))
        return NULL;
    double h = a[0], x[5] = {a[1], a[2], a[3], a[4], a[5]}, alpha_hat = a[6], v_var = a[7];
    Py_buffer vb[5];
    int got = 0;
    PyObject *result = NULL;
    double *Phi = f64(args[0], &vb[0], n * n, 0, "Phi");
    if (!Phi) goto done;
    got = 1;
    double *Gam = f64(args[1], &vb[1], n * 5, 0, "Gam");
    if (!Gam) goto done;
    got = 2;
    double *eta = f64(args[2], &vb[2], n, 1, "eta");
    if (!eta) goto done;
    got = 3;
    double *sc = f64(args[3], &vb[3], 8, 1, "sched");
    if (!sc) goto done;
    got = 4;
    double *c = f64(args[4], &vb[4], LAW_N, 0, "cfg");
    if (!c) goto done;
    got = 5;
    {
        double e[ETA_MAX];
        for (Py_ssize_t i = 0; i < n; i++) {
            double s1 = 0.0, s2 = 0.0;
            for (Py_ssize_t j = 0; j < n; j++)
                s1 += Phi[i * n + j] * eta[j];
            for (Py_ssize_t j = 0; j < 5; j++)
                s2 += Gam[i * 5 + j] * x[j];
            e[i] = s1 + s2;
        }
        memcpy(eta, e, (size_t)n * sizeof(double));
        double v = x[1] - x[3], kappa, lam;
        int ft = c[LAW_FT] != 0.0;
        if (!ft) {
            kappa = 0.0;
            lam = 1.0;
        } else if (c[LAW_SCHED] == 0.0) {  /* CompensationSchedule: full compensation */
            kappa = 1.0;
            lam = 1.0;
        } else {  /* ExcitationSchedule.update */
            double ahp = 1.0 / (1.0 + c[LAW_WHP] * h);
            sc[3] = ahp * (sc[3] + v - sc[4]);
            sc[4] = v;
            double kss = PYMIN(1.0, h / c[LAW_TAU_S]), kl = PYMIN(1.0, h / c[LAW_TAU_L]);
            sc[0] += (v * v - sc[0]) * kss;
            sc[2] += (sc[3] * sc[3] - sc[2]) * kss;
            sc[1] += (v * v - sc[1]) * kl;
            sc[6] += ((v * v) * (v * v) - sc[6]) * kl;
            sc[7] += (sc[3] * sc[3] - sc[7]) * kl;
            double floor_ = c[LAW_VFLOOR] * c[LAW_VFLOOR];
            double ratio = (sc[1] + floor_) / (sc[0] + floor_);
            double sigma = (ratio - c[LAW_R0]) / (c[LAW_R1] - c[LAW_R0]);
            sigma = PYMAX(sigma, 0.0);
            sigma = PYMIN(sigma, 1.0);
            double phi = sc[2] / (sc[0] + floor_);
            double s = (phi - c[LAW_PHI0]) / (c[LAW_PHI1] - c[LAW_PHI0]);
            s = PYMAX(s, 0.0);
            s = PYMIN(s, 1.0);
            double snr = sc[0] / (v_var + floor_);
            double arm = (snr - c[LAW_SNR0]) / (c[LAW_SNR1] - c[LAW_SNR0]);
            arm = PYMAX(arm, 0.0);
            arm = PYMIN(arm, 1.0);
            double kurt = sc[6] / ((sc[1] + floor_) * (sc[1] + floor_));
            double imp = (kurt - c[LAW_KURT0]) / (c[LAW_KURT1] - c[LAW_KURT0]);
            imp = PYMAX(imp, 0.0);
            imp = PYMIN(imp, 1.0);
            double phi_l = sc[7] / (sc[1] + floor_);
            double s_l = (phi_l - c[LAW_PHIL0]) / (c[LAW_PHIL1] - c[LAW_PHIL0]);
            s_l = PYMAX(s_l, 0.0);
            s_l = PYMIN(s_l, 1.0);
            double target = arm * (1.0 - PYMAX((1.0 - sigma) * s, imp * s_l));
            kappa = sc[5];
            if (target >= kappa)
                kappa = target;
            else if (sc[0] <= sc[1])  /* calm: the compensation may come down */
                kappa += (target - kappa) * PYMIN(1.0, h / c[LAW_TAU_REL]);
            sc[5] = kappa;
            lam = 1.0 - sigma;
        }
        double g = 1.0;
        if (ft) {
            double al = PYMAX(alpha_hat, c[LAW_FLOOR]);
            al = PYMIN(al, 1.0);
            g = pow(al, kappa);
        }
        double base = c[LAW_CB] * v;
        double Fd = base + c[LAW_FU] * eta[n - 1];
        double lo = g * c[LAW_CMIN] * v, hi = g * c[LAW_CMAX] * v, t;
        if (!(lo <= hi)) { t = lo; lo = hi; hi = t; }
        double clipped = CLIP(Fd, lo, hi);
        double eps = fabs(Fd - clipped), mu = c[LAW_MU];
        double rho = eps < mu ? c[LAW_RHO_MIN] : eps > 2.0 * mu ? c[LAW_RHO_MAX]
                   : c[LAW_RHO_MIN] + (c[LAW_RHO_MAX] - c[LAW_RHO_MIN]) / mu * (eps - mu);
        if (lam != 1.0) {
            double gl = pow(g, lam);
            lo = gl * c[LAW_CMIN] * v;
            hi = gl * c[LAW_CMAX] * v;
            if (!(lo <= hi)) { t = lo; lo = hi; hi = t; }
            clipped = CLIP(Fd, lo, hi);
        }
        if (clipped != Fd)
            eta[n - 1] = (clipped - base) / c[LAW_FU];
        double u = c[LAW_FU] * eta[n - 1];
        double F_req = clipped / g;
        if (v > c[LAW_VGUARD])  /* the travel guard, in rebound: never softer than c_guard */
            F_req = v * PYMAX(F_req / v, c[LAW_CGUARD]);
        result = Py_BuildValue("(ddddd)", F_req, u, rho, eps, kappa);
    }
done:
    for (int i = 0; i < got; i++)
        PyBuffer_Release(&vb[i]);
    return result;
}

/* ---- estimator: FafeEstimator.step (paper mode) ----------------------------------- */

#define FN 7                /* [zdef, zdef_dot, zt, zus_dot, v, a, alpha] */
#define FROW (FN + FN * FN) /* one filter: s, then P row by row */
#define FMODEL (FN * FN + FN + FN * FN) /* one model: Phi0, (bFd, 0), Q */

/* fafe_step(Z, models, zdef, zdef_dot, Fc, r0, r1, r_zdef, r_zdef_dot, gamma, z_gate,
 *           t_hold, hold, h)
 *   Z: 3 filters (detector, output, road) of FROW doubles, updated; models: flat, smooth
 *   of FMODEL doubles (Phi0 with a zero alpha column above its 1, bFd, Q); r0, r1 the
 *   per-sample measurement variances. Each filter: correct with y = (zdef, zdef_dot),
 *   alpha projected onto [0, 1], predict with Phi = Phi0 + (Fc bFd, 0) e_alpha'. Returns
 *   (hold, s of the output filter). */
static PyObject *fafe_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    double a[12];
    if (nargs_is("fafe_step", nargs, 14) || doubles(args, 2, 12, a))
        return NULL;
    double zdef = a[0], zdef_dot = a[1], Fc = a[2], r0 = a[3], r1 = a[4];
    double r_zdef = a[5], r_zdef_dot = a[6], gamma = a[7], z_gate = a[8], t_hold = a[9];
    double hold = a[10], h = a[11];
    Py_buffer vz, vm;
    double *Z = f64(args[0], &vz, 3 * FROW, 1, "Z");
    if (!Z)
        return NULL;
    double *models = f64(args[1], &vm, 2 * FMODEL, 0, "models");
    if (!models) {
        PyBuffer_Release(&vz);
        return NULL;
    }
    double q0 = (zdef - Z[0]) / r_zdef, q1 = (zdef_dot - Z[1]) / r_zdef_dot;
    if (q0 * q0 + q1 * q1 > z_gate)
        hold = t_hold + h;
    for (int f = 0; f < 3; f++) {
        double *s = Z + f * FROW, *P = s + FN;
        const double *m = models + (f == 2 ? FMODEL : 0);
        const double *Phi0 = m, *b = m + FN * FN, *Q = m + FN * FN + FN;
        if (P[FN * FN - 1] > gamma)  /* P_alpha,alpha capped at gamma */
            P[FN * FN - 1] = gamma;
        double p00 = P[0], p01 = P[1], p11 = P[FN + 1];
        double p0a = P[FN - 1], p1a = P[2 * FN - 1];
        double sa = s[FN - 1];
        double A_ = p00 + r0, D_ = p11 + r1;
        double r = 1.0 / (A_ * D_ - p01 * p01);
        double i00 = D_ * r, i01 = -p01 * r, i11 = A_ * r;
        double e0 = zdef - s[0], e1 = zdef_dot - s[1];
        double alpha = sa + (p0a * i00 + p1a * i01) * e0 + (p0a * i01 + p1a * i11) * e1;
        double delta = 0.0;
        int clip = !(0.0 <= alpha && alpha <= 1.0);
        if (clip) {
            double cl = PYMAX(alpha, 0.0);
            cl = PYMIN(cl, 1.0);
            delta = cl - alpha;
        }
        /* Phi = Phi0 with its alpha column (Fc bFd, 1) */
        double Phi[FN * FN];
        memcpy(Phi, Phi0, sizeof Phi);
        for (int i = 0; i < FN - 1; i++)
            Phi[i * FN + FN - 1] = Fc * b[i];
        /* PhiP = Phi P, W = PhiP[:, :2], M = W S^-1 */
        double PhiP[FN * FN], M0[FN], M1[FN], sn[FN];
        for (int i = 0; i < FN; i++) {
            for (int j = 0; j < FN; j++) {
                double acc = 0.0;
                for (int k = 0; k < FN; k++)
                    acc += Phi[i * FN + k] * P[k * FN + j];
                PhiP[i * FN + j] = acc;
            }
            double w0 = PhiP[i * FN], w1 = PhiP[i * FN + 1];
            M0[i] = w0 * i00 + w1 * i01;
            M1[i] = w0 * i01 + w1 * i11;
            double acc = 0.0;
            for (int k = 0; k < FN; k++)
                acc += Phi[i * FN + k] * s[k];
            sn[i] = acc + (M0[i] * e0 + M1[i] * e1);
        }
        /* P' = Phi P Phi' + Q - M W' (upper triangle, mirrored: P stays symmetric) */
        for (int i = 0; i < FN; i++) {
            for (int j = i; j < FN; j++) {
                double acc = 0.0;
                for (int k = 0; k < FN; k++)
                    acc += PhiP[i * FN + k] * Phi[j * FN + k];
                double v = acc + Q[i * FN + j]
                           - (M0[i] * PhiP[j * FN] + M1[i] * PhiP[j * FN + 1]);
                P[i * FN + j] = P[j * FN + i] = v;
            }
        }
        if (clip) {  /* + delta Phi e_alpha = delta (Fc bFd, 1) */
            for (int i = 0; i < FN - 1; i++)
                sn[i] += delta * Fc * b[i];
            sn[FN - 1] += delta;
        }
        memcpy(s, sn, sizeof sn);
    }
    if (hold > 0.0)  /* unknown road: the output filter takes the smooth-road filter */
        memcpy(Z + FROW, Z + 2 * FROW, FROW * sizeof(double));
    hold = hold - h > 1e-6 * h ? hold - h : 0.0;
    double *s = Z + FROW;
    PyObject *res = Py_BuildValue("(dddddddd)", hold, s[0], s[1], s[2], s[3], s[4], s[5],
                                  s[6]);
    PyBuffer_Release(&vz);
    PyBuffer_Release(&vm);
    return res;
}


/* ---- controller observer: SuspensionObserver.update -------------------------------- */

/* observer_step(M, x, P, zdef_m, a0, a1, zt_m): the time-varying Kalman filter of the
 *   six kinematic states, x (6) and P (6 x 6, full) updated in place; M: F (6 x 6), G (6 x 2),
 *   Q (6 x 6), R (2: the diagonal), c (6: the row of zt_m) at this step size; zt_m the tyre
 *   deflection of the two accelerations (computed by the caller, as the Python code does). */
#define OBS_N 6
static PyObject *observer_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    enum { N = OBS_N };
    double a[4];
    if (nargs_is("observer_step", nargs, 7) || doubles(args, 3, 4, a))
        return NULL;
    Py_buffer vb[3];
    const double *m = f64(args[0], &vb[0], N * N * 2 + N * 2 + 2 + N, 0, "M");
    if (!m) return NULL;
    double *x = f64(args[1], &vb[1], N, 1, "x");
    if (!x) { PyBuffer_Release(&vb[0]); return NULL; }
    double *P = f64(args[2], &vb[2], N * N, 1, "P");
    if (!P) { PyBuffer_Release(&vb[0]); PyBuffer_Release(&vb[1]); return NULL; }
    const double *F = m, *G = m + N * N, *Q = G + 2 * N, *R = Q + N * N, *c = R + 2;
    double zdef_m = a[0], a0 = a[1], a1 = a[2], zt_m = a[3];
    double xp[N], FP[N * N], Pp[N * N], PC0[N], PC1[N], K0[N], K1[N], acc;
    for (int i = 0; i < N; i++) {
        acc = 0.0;
        for (int j = 0; j < N; j++)
            acc += F[i * N + j] * x[j];
        xp[i] = acc + G[2 * i] * a0 + G[2 * i + 1] * a1;
    }
    for (int i = 0; i < N; i++)
        for (int j = 0; j < N; j++) {
            acc = 0.0;
            for (int k = 0; k < N; k++)
                acc += F[i * N + k] * P[k * N + j];
            FP[i * N + j] = acc;
        }
    for (int i = 0; i < N; i++)
        for (int j = i; j < N; j++) {
            acc = 0.0;
            for (int k = 0; k < N; k++)
                acc += FP[i * N + k] * F[j * N + k];
            Pp[i * N + j] = Pp[j * N + i] = acc + Q[i * N + j];
        }
    for (int i = 0; i < N; i++) {
        PC0[i] = Pp[i * N];
        acc = 0.0;
        for (int j = 0; j < N; j++)
            acc += Pp[i * N + j] * c[j];
        PC1[i] = acc;
    }
    double s00 = PC0[0] + R[0], s01 = PC1[0];
    acc = 0.0;
    for (int j = 0; j < N; j++)
        acc += c[j] * PC1[j];
    double s11 = acc + R[1];
    double det = s00 * s11 - s01 * s01;
    double i00 = s11 / det, i01 = -s01 / det, i11 = s00 / det;
    double e0 = zdef_m - xp[0];
    acc = 0.0;
    for (int j = 0; j < N; j++)
        acc += c[j] * xp[j];
    double e1 = zt_m - acc;
    for (int i = 0; i < N; i++) {
        K0[i] = PC0[i] * i00 + PC1[i] * i01;
        K1[i] = PC0[i] * i01 + PC1[i] * i11;
    }
    for (int i = 0; i < N; i++)
        x[i] = xp[i] + K0[i] * e0 + K1[i] * e1;
    for (int i = 0; i < N; i++)
        for (int j = i; j < N; j++)
            P[i * N + j] = P[j * N + i] = Pp[i * N + j] - (K0[i] * PC0[j] + K1[i] * PC1[j]);
    for (int i = 0; i < 3; i++)
        PyBuffer_Release(&vb[i]);
    Py_RETURN_NONE;
}

/* ---- estimator, sensors mode: SensorFafeEstimator.step ----------------------------- */

/* The state ST (fafe_sensors.py, _ST_*): the deflection-rate filter, the damper-efficiency
 * least squares with its low-pass, the two washouts, zt and the previous request. */
enum { ST_RX = 0, ST_RP = 3, ST_APREV = 9, ST_HAS_APREV, ST_GAIN_RATE, ST_THETA = 12,
       ST_M = 15, ST_ZBAR = 21, ST_ZVAR, ST_EXCITED, ST_ZMEAN, ST_PZ, ST_PV, ST_AGE,
       ST_AOUT, ST_LP = 29, ST_LP_STARTED = 39, ST_VS_X, ST_VS_U, ST_VS_HAS, ST_ZS_X,
       ST_ZS_U, ST_ZS_HAS, ST_ZT, ST_FPREV, ST_HAS_FPREV, ST_RATIO, ST_PAST, ST_NPAST = 58,
       ST_N };
/* The constants CF and the per-step-size coefficients CH (fafe_sensors.py). */
enum { CF_MS, CF_MUS, CF_KS, CF_KT, CF_CMIN, CF_CMAX, CF_QBIAS, CF_EKS, CF_SNRZ, CF_SNRV,
       CF_ZGATE_MASS2, CF_KBOX0, CF_KBOX1, CF_TARGET0, CF_TARGET1, CF_FLOOR_ALPHA,
       CF_ABOX0, CF_ABOX1, CF_SETTLE, CF_RATIO_MAX, CF_VAR_FOUNDED, CF_N };
enum { CH_RZ, CH_QA, CH_W, CH_WMEAN, CH_FORGET, CH_LP = 7, CH_GAIN = 12, CH_CZ, CH_RA,
       CH_VZ, CH_RHO_V, CH_D_VS, CH_D_ZS, CH_WNOISE, CH_N };

static const double SQRT2 = 1.4142135623730951;  /* math.sqrt(2.0) */

static double project_d(double F, double v, double c_min, double c_max) {
    double lo = c_min * v, hi = c_max * v, t;
    if (!(lo <= hi)) { t = lo; lo = hi; hi = t; }
    return F < lo ? lo : F > hi ? hi : F;
}

static double cdf(double x) { return 0.5 * erfc(-x / SQRT2); }

static double ramp_mean(double m, double s, double a, double inv_sqrt_2pi) {
    double d = (m - a) / s;
    return (m - a) * cdf(d) + s * inv_sqrt_2pi * exp(-0.5 * d * d);
}

/* damper_efficiency.force_posterior */
static void force_posterior(double F_req, double v_mean, double v_var, double c0,
                            double c1, double *mean_out, double *slope2_out) {
    double s = v_var > 0.0 ? sqrt(v_var) : 0.0;
    if (s <= 1e-12 * (fabs(v_mean) + 1e-9)) {
        double lo = c0 * v_mean, hi = c1 * v_mean, c_lo = c0, c_hi = c1, t, g;
        if (lo > hi) { t = lo; lo = hi; hi = t; t = c_lo; c_lo = c_hi; c_hi = t; }
        g = F_req < lo ? c_lo : F_req > hi ? c_hi : 0.0;
        *mean_out = project_d(F_req, v_mean, c0, c1);
        *slope2_out = g * g;
        return;
    }
    const double inv = 1.0 / sqrt(2.0 * 3.141592653589793);
    double sign = 1.0, F = F_req, m = v_mean;
    if (F < 0.0) { sign = -1.0; F = -F; m = -m; }
    double mean = c0 * m + (c1 - c0) * ramp_mean(m, s, 0.0, inv);
    double slope2 = c0 * c0 * cdf(-m / s);
    if (c1 > 0.0) {
        double v1 = F / c1;
        mean -= c1 * ramp_mean(m, s, v1, inv);
        slope2 += c1 * c1 * (cdf((v1 - m) / s) - cdf(-m / s));
        if (c0 > 0.0) {
            double v2 = F / c0;
            mean += c0 * ramp_mean(m, s, v2, inv);
            slope2 += c0 * c0 * (1.0 - cdf((v2 - m) / s));
        }
    }
    *mean_out = sign * mean;
    *slope2_out = slope2;
}

/* damper_efficiency._solve3: 0 unless M is positive definite */
static int solve3(const double *M, const double *b, double *x) {
    double m00 = M[0], m01 = M[1], m02 = M[2], m11 = M[3], m12 = M[4], m22 = M[5];
    if (!(m00 > 0.0)) return 0;
    double l00 = sqrt(m00), l10 = m01 / l00, l20 = m02 / l00;
    double d1 = m11 - l10 * l10;
    if (!(d1 > 0.0)) return 0;
    double l11 = sqrt(d1), l21 = (m12 - l20 * l10) / l11;
    double d2 = m22 - l20 * l20 - l21 * l21;
    if (!(d2 > 0.0)) return 0;
    double l22 = sqrt(d2);
    double y0 = b[0] / l00, y1 = (b[1] - l10 * y0) / l11;
    double y2 = (b[2] - l20 * y0 - l21 * y1) / l22;
    x[2] = y2 / l22;
    x[1] = (y1 - l21 * x[2]) / l11;
    x[0] = (y0 - l10 * x[1] - l20 * x[2]) / l00;
    return 1;
}

/* deflection_rate.DeflectionRateFilter.step */
static void rate_step(double *st, const double *cf, const double *ch, double h,
                      double zdef_m, double a_m, double jump) {
    double z = st[ST_RX], v = st[ST_RX + 1], b = st[ST_RX + 2];
    double a0 = st[ST_HAS_APREV] != 0.0 ? st[ST_APREV] + jump : a_m;
    double hh = h * h;
    z = z + h * v + hh / 6.0 * (2.0 * a0 + a_m) - 0.5 * hh * b;
    v = v + 0.5 * h * (a0 + a_m) - h * b;
    double *P = st + ST_RP;
    double p00 = P[0], p01 = P[1], p02 = P[2], p11 = P[3], p12 = P[4], p22 = P[5];
    double f02 = -0.5 * hh;
    double r00 = p00 + h * p01 + f02 * p02;
    double r01 = p01 + h * p11 + f02 * p12;
    double r02 = p02 + h * p12 + f02 * p22;
    double r11 = p11 - h * p12;
    double r12 = p12 - h * p22;
    double n00 = r00 + h * r01 + f02 * r02;
    double n01 = r01 - h * r02;
    double n02 = r02;
    double n11 = r11 - h * r12;
    double n12 = r12;
    double n22 = p22;
    double qa = ch[CH_QA], qb = cf[CF_QBIAS], h3 = hh * h;
    n00 += qa * h3 / 3.0 + qb * hh * h3 / 20.0;
    n01 += qa * hh / 2.0 + qb * hh * hh / 8.0;
    n02 += -qb * h3 / 6.0;
    n11 += qa * h + qb * h3 / 3.0;
    n12 += -qb * hh / 2.0;
    n22 += qb * h;
    double S = n00 + ch[CH_RZ];
    double k0 = n00 / S, k1 = n01 / S, k2 = n02 / S;
    st[ST_GAIN_RATE] = k1;
    double e = zdef_m - z;
    st[ST_RX] = z + k0 * e;
    st[ST_RX + 1] = v + k1 * e;
    st[ST_RX + 2] = b + k2 * e;
    P[0] = n00 - k0 * n00; P[1] = n01 - k0 * n01; P[2] = n02 - k0 * n02;
    P[3] = n11 - k1 * n01; P[4] = n12 - k1 * n02; P[5] = n22 - k2 * n02;
    st[ST_APREV] = a_m;
    st[ST_HAS_APREV] = 1.0;
}

/* damper_efficiency.DamperEfficiencyEstimator.step (with its LowPass of 5 signals) */
static void eff_step(double *st, const double *cf, const double *ch, double h,
                     double zs_ddot_m, double zdef_m, double F_req, double v_hat, double var_v,
                     int consistent) {
    double w = ch[CH_W];
    st[ST_ZBAR] += w * (zdef_m - st[ST_ZBAR]);
    double d = zdef_m - st[ST_ZBAR];
    st[ST_ZVAR] += w * (d * d - st[ST_ZVAR]);
    double x, g2;
    force_posterior(F_req, v_hat, var_v, cf[CF_CMIN], cf[CF_CMAX], &x, &g2);
    /* lowpass.LowPass.step on [zs_ddot_m, zdef_m, x, g2, v_hat] */
    double u[5] = {zs_ddot_m, zdef_m, x, g2, v_hat}, yv[5];
    const double *lp = ch + CH_LP;
    double b0 = lp[0], b1 = lp[1], b2 = lp[2], a1 = lp[3], a2 = lp[4];
    double *s = st + ST_LP;
    if (st[ST_LP_STARTED] == 0.0) {
        for (int i = 0; i < 5; i++) {
            s[2 * i] = u[i] - b0 * u[i];
            s[2 * i + 1] = b2 * u[i] - a2 * u[i];
        }
        st[ST_LP_STARTED] = 1.0;
    }
    for (int i = 0; i < 5; i++) {
        double yy = b0 * u[i] + s[2 * i];
        s[2 * i] = b1 * u[i] - a1 * yy + s[2 * i + 1];
        s[2 * i + 1] = b2 * u[i] - a2 * yy;
        yv[i] = yy;
    }
    double y = yv[0], z = yv[1], vl = yv[4];
    x = yv[2];
    g2 = yv[3];
    double cz = ch[CH_CZ], var_z = ch[CH_VZ];
    if (st[ST_AGE] < cf[CF_SETTLE]) {  /* the filters still remember their first sample */
        st[ST_AGE] += h;
        st[ST_ZMEAN] = z;
        st[ST_EXCITED] = 0.0;
        return;
    }
    st[ST_ZMEAN] += ch[CH_WMEAN] * (z - st[ST_ZMEAN]);
    double dz = z - st[ST_ZMEAN];
    st[ST_PZ] += w * (dz * dz - st[ST_PZ]);
    st[ST_PV] += w * (vl * vl - st[ST_PV]);
    double n_v = ch[CH_RHO_V] * var_v;
    int excited = consistent && st[ST_PZ] >= (1.0 + cf[CF_SNRZ]) * cz
                  && st[ST_PV] >= (1.0 + cf[CF_SNRV]) * n_v;
    st[ST_EXCITED] = excited ? 1.0 : 0.0;
    if (!excited)
        return;
    double f0 = -z, f1 = -x, gain = ch[CH_GAIN];
    double cx = PYMAX(g2, 0.0) * ch[CH_RHO_V] * var_v;
    double *theta = st + ST_THETA, *Ms = st + ST_M;
    double th0 = theta[0], th1 = theta[1], th2 = theta[2];
    double iR = 1.0 / (ch[CH_RA] + th1 * th1 * cx / gain);
    double m00 = Ms[0], m01 = Ms[1], m02 = Ms[2], m11 = Ms[3], m12 = Ms[4], m22 = Ms[5];
    double d11 = (f1 * f1 - cx) * iR, d12 = f1 * iR;
    double M[6], th[3];
    if (st[ST_ZVAR] - var_z >= cf[CF_ZGATE_MASS2]) {
        double bb[3] = {m00 * th0 + m01 * th1 + m02 * th2 + f0 * y * iR,
                        m01 * th0 + m11 * th1 + m12 * th2 + f1 * y * iR,
                        m02 * th0 + m12 * th1 + m22 * th2 + y * iR};
        M[0] = m00 + (f0 * f0 - cz) * iR; M[1] = m01 + f0 * f1 * iR; M[2] = m02 + f0 * iR;
        M[3] = m11 + d11; M[4] = m12 + d12; M[5] = m22 + iR;
        if (!solve3(M, bb, th))
            return;
    } else {
        double e0[3] = {1.0, 0.0, 0.0}, v0[3];
        double var_k1 = solve3(Ms, e0, v0) ? v0[0] : 0.0;
        iR = 1.0 / (1.0 / iR + var_k1 * z * z / gain);
        d11 = (f1 * f1 - cx) * iR;
        d12 = f1 * iR;
        double y1 = y + th0 * z;
        M[0] = m00; M[1] = m01; M[2] = m02; M[3] = m11 + d11; M[4] = m12 + d12;
        M[5] = m22 + iR;
        double q11 = M[3], q12 = M[4], q22 = M[5];
        double r1 = m11 * th1 + m12 * th2 + f1 * y1 * iR, r2 = m12 * th1 + m22 * th2 + y1 * iR;
        double det = q11 * q22 - q12 * q12;
        if (!(q11 > 0.0 && det > 0.0))
            return;
        th[0] = th0;
        th[1] = (q22 * r1 - q12 * r2) / det;
        th[2] = (q11 * r2 - q12 * r1) / det;
    }
    double t0 = PYMAX(th[0], cf[CF_KBOX0]);
    t0 = PYMIN(t0, cf[CF_KBOX1]);
    double scale = t0 / cf[CF_EKS];
    double t1 = PYMAX(th[1], cf[CF_ABOX0] * scale);
    t1 = PYMIN(t1, cf[CF_ABOX1] * scale);
    double q[3] = {ch[CH_FORGET], ch[CH_FORGET + 1], ch[CH_FORGET + 2]};
    const int qi[2] = {0, 1}, mj[2] = {0, 3};
    for (int k = 0; k < 2; k++) {
        int i = qi[k], j = mj[k];
        double target = cf[CF_TARGET0 + k];
        if (M[j] * q[i] * q[i] < target)
            q[i] = M[j] > target ? sqrt(target / M[j]) : 1.0;
    }
    double q0 = q[0], q1 = q[1], q2 = q[2];
    Ms[0] = M[0] * q0 * q0; Ms[1] = M[1] * q0 * q1; Ms[2] = M[2] * q0 * q2;
    Ms[3] = M[3] * q1 * q1; Ms[4] = M[4] * q1 * q2; Ms[5] = M[5] * q2 * q2;
    if (Ms[3] < cf[CF_FLOOR_ALPHA])
        Ms[3] = cf[CF_FLOOR_ALPHA];
    theta[0] = t0;
    theta[1] = t1;
    theta[2] = th[2];
    /* DamperEfficiencyEstimator.alpha_variance: well-founded, alpha told from a load */
    double k = cf[CF_EKS] / t0, J[3] = {-k * t1 / t0, k, 0.0}, xj[3];
    double var_a = solve3(Ms, J, xj) ? J[0] * xj[0] + J[1] * xj[1] : INFINITY;
    if (var_a <= cf[CF_VAR_FOUNDED])
        st[ST_AOUT] = t1 * cf[CF_EKS] / t0;
}

/* washout.Washout.step on the state triple (x, u_prev, has_u_prev) */
static double washout_step(double *w, double d, double h, double u) {
    double u0 = w[2] != 0.0 ? w[1] : u;
    w[0] = d * w[0] + 0.5 * h * (d * u0 + u);
    w[1] = u;
    w[2] = 1.0;
    return w[0];
}

/* noise_check.HeightNoiseCheck.step on the state (ratio, past samples, their count) */
static void check_step(double *st, const double *ch, double h, double zdef_m, double a_m) {
    double v = ch[CH_VZ], *past = st + ST_PAST;
    if (st[ST_NPAST] == 2.0) {
        double z0 = past[0], a0 = past[1], v0 = past[2], z1 = past[4], a1 = past[5];
        double v1 = past[6], h1 = past[7];
        double r = (zdef_m - z1) / h - (z1 - z0) / h1
                   - (h1 * (a0 + 2.0 * a1) + h * (2.0 * a1 + a_m)) / 6.0;
        double c = 1.0 / h1 + 1.0 / h;
        double var = v / (h * h) + v1 * c * c + v0 / (h1 * h1);
        st[ST_RATIO] += ch[CH_WNOISE] * (r * r / var - st[ST_RATIO]);
        for (int i = 0; i < 4; i++)
            past[i] = past[4 + i];
        past[4] = zdef_m; past[5] = a_m; past[6] = v; past[7] = h;
    } else {
        double *q = past + 4 * (int)st[ST_NPAST];
        q[0] = zdef_m; q[1] = a_m; q[2] = v; q[3] = h;
        st[ST_NPAST] += 1.0;
    }
}

/* sensors_step(ST, CF, CH, h, zdef_m, zs_ddot_m, zus_ddot_m, F_req)
 *   -> (alpha_hat, zdef_hat, zdef_dot_hat, zs_dot_hat, zs_hat, zt_hat, ms_hat, learning,
 *       sensors_match, noise_ratio) */
static PyObject *sensors_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    double a[5];
    if (nargs_is("sensors_step", nargs, 8) || doubles(args, 3, 5, a))
        return NULL;
    double h = a[0], zdef_m = a[1], zs_ddot_m = a[2], zus_ddot_m = a[3], F_req = a[4];
    Py_buffer vb[3];
    double *st = f64(args[0], &vb[0], ST_N, 1, "ST");
    if (!st) return NULL;
    const double *cf = f64(args[1], &vb[1], CF_N, 0, "CF");
    if (!cf) { PyBuffer_Release(&vb[0]); return NULL; }
    const double *ch = f64(args[2], &vb[2], CH_N, 0, "CH");
    if (!ch) { PyBuffer_Release(&vb[0]); PyBuffer_Release(&vb[1]); return NULL; }
    double eks = cf[CF_EKS], c_min = cf[CF_CMIN], c_max = cf[CF_CMAX];
    double jump = 0.0;
    if (st[ST_HAS_FPREV] != 0.0 && F_req != st[ST_FPREV]) {
        double v = st[ST_RX + 1];
        double dF = project_d(F_req, v, c_min, c_max) - project_d(st[ST_FPREV], v, c_min,
                                                                   c_max);
        double al = st[ST_THETA + 1] * eks / st[ST_THETA];
        al = PYMAX(al, 0.0);
        al = PYMIN(al, 1.0);
        jump = -(1.0 / (eks / st[ST_THETA]) + 1.0 / cf[CF_MUS]) * al * dF;
    }
    st[ST_FPREV] = F_req;
    st[ST_HAS_FPREV] = 1.0;
    rate_step(st, cf, ch, h, zdef_m, zs_ddot_m - zus_ddot_m, jump);
    check_step(st, ch, h, zdef_m, zs_ddot_m - zus_ddot_m);
    int match = st[ST_RATIO] <= cf[CF_RATIO_MAX];
    eff_step(st, cf, ch, h, zs_ddot_m, zdef_m, F_req, st[ST_RX + 1], st[ST_RP + 3], match);
    washout_step(st + ST_ZS_X, ch[CH_D_ZS], h,
                 washout_step(st + ST_VS_X, ch[CH_D_VS], h, zs_ddot_m));
    double mass = eks / st[ST_THETA];
    st[ST_ZT] = -(mass * zs_ddot_m + cf[CF_MUS] * zus_ddot_m) / cf[CF_KT];
    double al = PYMAX(st[ST_AOUT], 0.0);
    al = PYMIN(al, 1.0);
    PyObject *res = Py_BuildValue("(dddddddddd)", al, st[ST_RX], st[ST_RX + 1], st[ST_VS_X],
                                  st[ST_ZS_X], st[ST_ZT], mass, st[ST_EXCITED],
                                  match ? 1.0 : 0.0, st[ST_RATIO]);
    for (int i = 0; i < 3; i++)
        PyBuffer_Release(&vb[i]);
    return res;
}

static PyMethodDef methods[] = {
    {"expm", (PyCFunction)(void (*)(void))expm_k, METH_FASTCALL,
     "expm(M, E, n): E = exp(M), n x n, C-contiguous float64: lpv_controller.expm"},
    {"plant_rk4", (PyCFunction)(void (*)(void))plant_rk4, METH_FASTCALL,
     "plant_rk4(zs, zs_dot, zus, zus_dot, h, max_substep, ms, mus, ks, kt, c_min, c_max, "
     "zr, zr_dot, F_req, alpha) -> new state: QuarterCar.step_stages"},
    {"law_step", (PyCFunction)(void (*)(void))law_step, METH_FASTCALL,
     "law_step(Phi, Gam, eta, sched, cfg, n, h, x0, x1, x2, x3, zs_ddot, alpha_hat, v_var) "
     "-> (F_req, u, rho, eps, kappa): LpvController.step"},
    {"fafe_step", (PyCFunction)(void (*)(void))fafe_step, METH_FASTCALL,
     "fafe_step(Z, models, zdef, zdef_dot, Fc, r0, r1, r_zdef, r_zdef_dot, gamma, z_gate, "
     "t_hold, hold, h) -> (hold, s): FafeEstimator.step"},
    {"observer_step", (PyCFunction)(void (*)(void))observer_step, METH_FASTCALL,
     "observer_step(M, x, P, zdef_m, zs_ddot_m, zus_ddot_m, zt_m): x, P updated in place: "
     "SuspensionObserver.update"},
    {"sensors_step", (PyCFunction)(void (*)(void))sensors_step, METH_FASTCALL,
     "sensors_step(ST, CF, CH, h, zdef_m, zs_ddot_m, zus_ddot_m, F_req) -> (alpha_hat, "
     "zdef_hat, zdef_dot_hat, zs_dot_hat, zs_hat, zt_hat, ms_hat, learning, sensors_match, "
     "noise_ratio): SensorFafeEstimator.step"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels", "Compiled per-step kernels of the FMU cores.", -1,
    methods, NULL, NULL, NULL, NULL,
};

/* SHA-256 of this file, given by the build (setup.py, fmus/build.py): fmus/core/native.py
   loads the module only if it was compiled from the source beside it. */
#ifndef SFTC_KERNELS_SHA256
#define SFTC_KERNELS_SHA256 ""
#endif

PyMODINIT_FUNC PyInit__kernels(void) {
    PyObject *m = PyModule_Create(&module);
    if (m && (PyModule_AddStringConstant(m, "SOURCE_SHA256", SFTC_KERNELS_SHA256) < 0
              || PyModule_AddIntConstant(m, "LAW_N", LAW_N) < 0
              || PyModule_AddIntConstant(m, "ST_N", ST_N) < 0
              || PyModule_AddIntConstant(m, "CF_N", CF_N) < 0
              || PyModule_AddIntConstant(m, "CH_N", CH_N) < 0)) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
