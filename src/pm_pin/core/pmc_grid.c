/* pmc: the linear systems of many solved configurations in one call (the workspace map's
 * and the sizing's measures): for each q, the closure Jacobian G and the rows
 * [G[rows]; J_task[twist]] of a frame task, J in the frame's LOCAL_WORLD_ALIGNED
 * reference (Pinocchio's getFrameJacobian). The same kinematics as pmc_residual and
 * pmc_frame_jacobian, sample by sample; nothing is kept between calls. */
#include "pmc.h"
#include "pmc_internal.h"
#include "pmc_linalg.h"

#include <math.h>
#include <string.h>

PMC_API int pmc_system_batch(const pmc_model *m, int n, const double *q, int joint,
                             const double *frame, int nsel, const int *rows, int ntwist,
                             const int *twist, double *work, double *A, double *G)
{
    if (pmc_check(m) != PMC_MODEL_OK)
        return -1;
    if (joint < 0 || joint >= m->njoints || nsel < 0 || ntwist < 0 || ntwist > 6)
        return -1;
    for (int i = 0; i < nsel; ++i)
        if (rows[i] < 0 || rows[i] >= m->nrows)
            return -1;
    for (int t = 0; t < ntwist; ++t)
        if (twist[t] < 0 || twist[t] > 5)
            return -1;
    pmc_layout L = pmc_layout_of(m);
    int nq = m->nq, nv = m->nv, nr = m->nrows, na = nsel + ntwist, bad = 0;
    double *oMi = work + L.oMi, *Jw = work + L.Jw, *D = work + L.D, *c = work + L.c;
    double *Gs = work + L.G, *J = work + L.F; /* F: (ms or nv)^2 >= 6 nv doubles */
    for (int k = 0; k < n; ++k) {
        const double *qk = q + (size_t)k * nq;
        double *Ak = A + (size_t)k * na * nv;
        double *Gk = G ? G + (size_t)k * nr * nv : Gs;
        int finite = 1;
        for (int i = 0; i < nq; ++i)
            if (!isfinite(qk[i]))
                finite = 0;
        if (!finite) { /* not solved: NaN rows, as the per-sample path leaves them */
            for (int i = 0; i < na * nv; ++i)
                Ak[i] = NAN;
            for (int i = 0; G && i < nr * nv; ++i)
                Gk[i] = NAN;
            ++bad;
            continue;
        }
        pmc_forward(m, qk, oMi);
        pmc_joint_jacobians(m, qk, oMi, Jw);
        pmc_closure_rows(m, oMi, Jw, c, Gk, D);
        pmc_frame_jacobian(m, oMi, Jw, joint, frame, PMC_LOCAL_WORLD_ALIGNED, J);
        for (int i = 0; i < nsel; ++i)
            memcpy(Ak + (size_t)i * nv, Gk + (size_t)rows[i] * nv, (size_t)nv * sizeof(double));
        for (int t = 0; t < ntwist; ++t)
            memcpy(Ak + (size_t)(nsel + t) * nv, J + (size_t)twist[t] * nv,
                   (size_t)nv * sizeof(double));
    }
    return bad;
}

/* The measures of n square systems A (n x k x k, row-major) beside their condition
 * numbers: sign det A (s1), the block P = A[prow][:, pcol] (np x np) and sign det P (s2),
 * and X = (A^-1 E)[xrow] (nx x ne), E the columns e_{ecol[0]}, ..., of the identity
 * (the solves of A x = e). Signs by LU with partial pivoting (0 where a pivot is exactly
 * zero; X is then NaN). work: k * k + k doubles; iwork: 2 k ints. Returns the number of
 * A found exactly singular. */
PMC_API int pmc_square_measures(int n, int k, const double *A, int np, const int *prow,
                                const int *pcol, int nx, const int *xrow, int ne,
                                const int *ecol, double *work, int *iwork, int *s1,
                                double *P, int *s2, double *X)
{
    double *F = work, *b = work + (size_t)k * k;
    int *piv = iwork, *cols = iwork + k, singular = 0;
    for (int s = 0; s < n; ++s) {
        const double *As = A + (size_t)s * k * k;
        double *Ps = P + (size_t)s * np * np, *Xs = X + (size_t)s * nx * ne;
        int sign = 0;
        for (int i = 0; i < np; ++i)
            for (int j = 0; j < np; ++j)
                Ps[i * np + j] = As[(size_t)prow[i] * k + pcol[j]];
        memcpy(F, Ps, (size_t)np * np * sizeof(double));
        pmc_lu_factor(np, F, piv, &sign, 0.0, cols, 0);
        s2[s] = sign;
        memcpy(F, As, (size_t)k * k * sizeof(double));
        pmc_lu_factor(k, F, piv, &sign, 0.0, cols, 0);
        s1[s] = sign;
        if (sign == 0)
            ++singular;
        for (int e = 0; e < ne; ++e) {
            for (int i = 0; i < k; ++i)
                b[i] = i == ecol[e] ? 1.0 : 0.0;
            if (sign != 0)
                pmc_lu_solve(k, F, piv, b);
            for (int i = 0; i < nx; ++i)
                Xs[i * ne + e] = sign != 0 ? b[xrow[i]] : NAN;
        }
    }
    return singular;
}

/* x . y over len entries, four partial sums (shorter dependency chains). */
static double dot4(int len, const double *x, const double *y)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int i = 0;
    for (; i + 3 < len; i += 4) {
        s0 += x[i] * y[i];
        s1 += x[i + 1] * y[i + 1];
        s2 += x[i + 2] * y[i + 2];
        s3 += x[i + 3] * y[i + 3];
    }
    for (; i < len; ++i)
        s0 += x[i] * y[i];
    return (s0 + s1) + (s2 + s3);
}

/* One plane rotation of Hestenes' one-sided Jacobi method: makes the vectors x and y
 * (length len) orthogonal; *ax and *ay hold their squared norms and are updated.
 * Rotates only where the cosine of their angle exceeds tol; returns 1 when it did. */
static int jacobi_pair(int len, double *x, double *y, double *ax, double *ay, double tol)
{
    double g = dot4(len, x, y);
    if (!(fabs(g) > tol * sqrt(*ax * *ay)))
        return 0;
    double zeta = (*ay - *ax) / (2.0 * g), t, c, s;
    if (fabs(zeta) > 1e8) { /* t = 1 / (2 zeta) and c = 1 to rounding: no square roots */
        t = 0.5 / zeta;
        c = 1.0;
    } else {
        t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
        c = 1.0 / sqrt(1.0 + t * t);
    }
    s = c * t;
    for (int i = 0; i < len; ++i) {
        double xi = x[i], yi = y[i];
        x[i] = c * xi - s * yi;
        y[i] = s * xi + c * yi;
    }
    *ax -= t * g;
    *ay += t * g;
    return 1;
}

/* Householder QR with column pivoting of the p columns (length m >= p, each contiguous)
 * in W: on return W's columns hold R's (R[i][j] = W[j * m + i], i <= j), the largest
 * remaining column first at each step. Orthogonal transformations from the left and a
 * permutation from the right: the singular values are unchanged. */
static void qr_pivoted(int m, int p, double *W)
{
    for (int k = 0; k < p; ++k) {
        int best = k;
        double bn = -1.0;
        for (int j = k; j < p; ++j) {
            const double *w = W + (size_t)j * m + k;
            double a = dot4(m - k, w, w);
            if (a > bn) {
                bn = a;
                best = j;
            }
        }
        if (best != k)
            for (int i = 0; i < m; ++i) {
                double t = W[(size_t)k * m + i];
                W[(size_t)k * m + i] = W[(size_t)best * m + i];
                W[(size_t)best * m + i] = t;
            }
        double *v = W + (size_t)k * m + k;
        int len = m - k;
        if (!(bn > 0.0))
            continue;
        double norm = sqrt(bn), alpha = v[0] >= 0.0 ? -norm : norm;
        v[0] -= alpha; /* v = x - alpha e1, v . v = 2 (norm^2 - alpha x0) */
        double beta = bn - alpha * (v[0] + alpha);
        for (int j = k + 1; j < p; ++j) {
            double *w = W + (size_t)j * m + k;
            double f = dot4(len, v, w) / beta;
            for (int i = 0; i < len; ++i)
                w[i] -= f * v[i];
        }
        v[0] = alpha;
        for (int i = 1; i < len; ++i)
            v[i] = 0.0;
    }
}

/* The singular values of n matrices A (n x r x c, row-major), each's min(r, c) values in
 * descending order in sv (n x min(r, c)), by Hestenes' one-sided Jacobi method: plane
 * rotations from the right orthogonalise the columns (the rows where r < c) until every
 * pair's cosine is below tol = 4 eps sqrt(r); the singular values are then the column
 * norms. Why this rather than bidiagonalisation (LAPACK's, numpy's): the rotations act
 * on each column with errors relative to that column, so the computed values carry an
 * error of a few eps times cond(A D^-1), relative to each value, where D scales the
 * columns to unit length (Demmel and Veselic, 1992) - the small singular values of a
 * matrix whose ill-conditioning comes from its column scaling come out to full relative
 * precision, and never worse than bidiagonalisation's eps * sigma_max absolute error in
 * the common case. A matrix with a non-finite entry gives NaN values. work: r * c
 * doubles. Returns the number of matrices whose sweeps did not converge (their values
 * are still written: those of the last sweep). */
PMC_API int pmc_singular_values(int n, int r, int c, const double *A, double *work,
                                double *sv)
{
    int m = r >= c ? r : c, p = r >= c ? c : r, unconverged = 0;
    double tol = 4.0 * 2.220446049250313e-16 * sqrt((double)p);
    for (int s = 0; s < n; ++s) {
        const double *As = A + (size_t)s * r * c;
        double *out = sv + (size_t)s * p;
        int finite = 1;
        for (int i = 0; i < r * c; ++i)
            if (!isfinite(As[i]))
                finite = 0;
        if (!finite) {
            for (int j = 0; j < p; ++j)
                out[j] = NAN;
            continue;
        }
        /* scaled by the power of two e of the largest entry (|entries| <= 1): the squared
         * norms neither overflow nor underflow for entries near the ends of the double
         * range, and, the scaling being exact, in-range results are the same to the bit */
        double amax = 0.0;
        int e = 0;
        for (int i = 0; i < r * c; ++i)
            amax = fabs(As[i]) > amax ? fabs(As[i]) : amax;
        if (amax > 0.0)
            frexp(amax, &e);
        double *W = work + (size_t)p * p, *V = work;
        if (r >= c) { /* the columns, each contiguous */
            for (int i = 0; i < r; ++i)
                for (int j = 0; j < c; ++j)
                    W[(size_t)j * r + i] = ldexp(As[(size_t)i * c + j], -e);
        } else { /* the rows are the vectors */
            for (int i = 0; i < r * c; ++i)
                W[i] = ldexp(As[i], -e);
        }
        /* first R of a pivoted QR (Drmac and Veselic's preconditioner): the rows of R,
         * graded by the pivoting, are near orthogonal already and the sweeps on them
         * (sv(R^T) = sv(A)) converge in a few */
        qr_pivoted(m, p, W);
        for (int i = 0; i < p; ++i)
            for (int j = 0; j < p; ++j)
                V[(size_t)i * p + j] = j >= i ? W[(size_t)j * m + i] : 0.0;
        for (int j = 0; j < p; ++j)
            out[j] = dot4(p, V + (size_t)j * p, V + (size_t)j * p);
        int sweep = 0, rotated = 1;
        for (; rotated && sweep < 60; ++sweep) {
            rotated = 0;
            for (int i = 0; i < p - 1; ++i)
                for (int j = i + 1; j < p; ++j)
                    rotated |= jacobi_pair(p, V + (size_t)i * p, V + (size_t)j * p,
                                           out + i, out + j, tol);
            for (int j = 0; j < p; ++j) /* the updated squared norms drift: recompute */
                out[j] = dot4(p, V + (size_t)j * p, V + (size_t)j * p);
        }
        if (rotated)
            ++unconverged;
        for (int j = 0; j < p; ++j)
            out[j] = ldexp(sqrt(out[j]), e);
        for (int j = 1; j < p; ++j) { /* insertion sort, descending */
            double v = out[j];
            int i = j - 1;
            for (; i >= 0 && out[i] < v; --i)
                out[i + 1] = out[i];
            out[i + 1] = v;
        }
    }
    return unconverged;
}
