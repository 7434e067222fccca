/* pmc: the linear systems of many solved configurations in one call (the workspace map's
 * and the sizing's measures): for each q, the closure Jacobian G and the rows
 * [G[rows]; J_task[twist]] of a frame task, J in the frame's LOCAL_WORLD_ALIGNED
 * reference (Pinocchio's getFrameJacobian). The same kinematics as pmc_residual and
 * pmc_frame_jacobian, sample by sample; nothing is kept between calls. */
#include "pmc.h"
#include "pmc_internal.h"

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
