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
