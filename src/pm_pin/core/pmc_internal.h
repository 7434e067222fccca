/* Helpers shared by the pmc sources (not part of the API). */
#ifndef PMC_INTERNAL_H
#define PMC_INTERNAL_H

#include "pmc.h"

/* Joint sizes of a kind (nq, nv); 0 for unknown kinds. */
int pmc_kind_nq(int kind);
int pmc_kind_nv(int kind);

/* SE3 as 12 doubles: R row-major, then p. */
void pmc_se3_mul(const double *A, const double *B, double *C);     /* C = A B        */
void pmc_se3_inv_mul(const double *A, const double *B, double *C); /* C = A^-1 B     */

/* SO3 / SE3 logarithms and their Jacobians (Pinocchio's log3, Jlog3, log6, Jlog6). */
void pmc_log3(const double *R, double *w);
void pmc_jlog3(const double *w, double *J);                /* 3 x 3, row-major    */
void pmc_exp3(const double *w, double *R);
void pmc_log6(const double *M, double *xi);                /* linear, angular     */
void pmc_jlog6(const double *M, const double *xi, double *J); /* 6 x 6, row-major */

/* Frame-task and closure rows: c (rows) and, when G != NULL, their Jacobian rows
 * (rows x nv) from oMi and the world joint Jacobian Jw; D: 6 * nv scratch. */
void pmc_closure_rows(const pmc_model *m, const double *oMi, const double *Jw, double *c,
                      double *G, double *D);
int pmc_task_rows(const pmc_model *m, const pmc_task *t, const double *oMi, const double *Jw,
                  double *e, double *J);

/* A block plan (NULL: none) fits the model's IK (fk = 0) or FK (fk = 1) system: 0 or
 * PMC_MODEL_BAD_BLOCKS (pmc_blocks.c). */
int pmc_blocks_check(const pmc_model *m, const pmc_blocks *b, int fk);

/* The workspace layout (offsets in doubles / ints), shared by every entry point:
 * oMi (12 nj), Jw (6 nv), D (6 nv) come first (pmc_residual uses only those). */
typedef struct pmc_layout {
    size_t oMi, Jw, D, c, ctry, G, A, F, F2, b, x, pw, q, qtry, q0, qs, v, dq, qa0, qav, qad,
        doubles;
    size_t piv, piv2, freev, sel, ints;
} pmc_layout;

static inline pmc_layout pmc_layout_of(const pmc_model *m)
{
    pmc_layout L;
    size_t nj = (size_t)m->njoints, nq = (size_t)m->nq, nv = (size_t)m->nv;
    size_t mt = (size_t)m->nrows + 6, ms = (size_t)m->nsolver_rows + 6;
    size_t big = ms > nv ? ms : nv, na = (size_t)m->nactuated + 1;
    size_t o = 0;
    L.oMi = o; o += 12 * nj;
    L.Jw = o; o += 6 * nv;
    L.D = o; o += 6 * nv;
    L.c = o; o += mt;
    L.ctry = o; o += mt;
    L.G = o; o += mt * nv;
    L.A = o; o += ms * nv;
    L.F = o; o += big * big;
    L.F2 = o; o += big * big;
    L.b = o; o += big;
    L.x = o; o += big;
    L.pw = o; o += big;
    L.q = o; o += nq;
    L.qtry = o; o += nq;
    L.q0 = o; o += nq;
    L.qs = o; o += nq;
    L.v = o; o += nv;
    L.dq = o; o += nv;
    L.qa0 = o; o += na;
    L.qav = o; o += na;
    L.qad = o; o += na;
    L.doubles = o;
    o = 0;
    L.piv = o; o += big;
    L.piv2 = o; o += big;
    L.freev = o; o += nv;
    L.sel = o; o += ms;
    L.ints = o + nj;
    return L;
}

#endif
