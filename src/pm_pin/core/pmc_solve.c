/* pmc: Newton solvers of the closures (FK) and of the closures plus a frame task (IK).
 *
 * The same iteration as pm_pin.chain.solve: Gauss-Newton steps on the closure rows the
 * model lists as independent (plus every task row) over the free coordinates, exact when
 * square, least squares when tall, least norm when wide; a rank-revealing step where
 * that system is singular (a pivoted Cholesky of its Gram matrix: the R of a column-
 * pivoted QR, cheaper than the SVD chain/solve.py uses there, and as exact on the
 * rows that matter, since each step is checked on the evaluated residual); a step that does not reduce |[c; e]| is retried with a fresh
 * Jacobian, then with Levenberg-Marquardt damping (x10 per failure, /10 per success); a
 * step is at most PMC_MAX_STEP long; convergence is |[c; e]| <= tol on every row. The
 * factors of one Jacobian are reused while each step shrinks |[c; e]|^2 by
 * PMC_CHORD^2 (chord steps). The working mode (sign of det of the square system) of the
 * guess is kept; when Newton from the guess fails or changes mode, the target is
 * approached in 2, 4, 8, 16 equal steps. Nothing is kept between calls. */
#include "pmc.h"
#include "pmc_internal.h"
#include "pmc_linalg.h"

#include <math.h>
#include <string.h>

#define PMC_MAX_STEP 0.3
#define PMC_CHORD 1e-2
#define PMC_STEP_TOL 1e-6 /* tolerance of the intermediate continuation steps */
/* FK path tracking, chains without an assembly sign (as chain/solve.py's _track): the
 * corrector's iteration cap on the way, its tolerance there, the largest correction
 * relative to the predicted move, the smallest step (fraction of the path) */
#define PMC_TRACK_ITER 12
#define PMC_TRACK_TOL 1e-9
#define PMC_TRACK_CORRECTION 0.5
#define PMC_TRACK_MIN_STEP 1e-6
/* pivots of the LU (relative to the largest entry) below which a system is taken as
 * singular and stepped on by the SVD: square systems, and Gram matrices (A^T A, A A^T,
 * whose pivots go as the squared singular values) */
#define PMC_LU_RTOL 1e-13
#define PMC_GRAM_RTOL 1e-15
/* pivots of the pivoted Cholesky of a Gram matrix dropped below this fraction of its
 * largest diagonal (singular values below ~3e-8 of the largest: the numerical rank) */
#define PMC_PCHOL_RTOL 1e-15

/* step operators: LU of A, of A^T A or of A A^T; where those are singular, pivoted
 * Choleskys of both A^T A and A A^T (OP_LS: x = A^+ b, see op_step) */
enum { OP_SQUARE, OP_TALL, OP_WIDE, OP_LS, OP_BLOCKS }; /* OP_BLOCKS: pmc_blocks.c */

typedef struct ws {
    const pmc_model *m;
    double *oMi, *Jw, *D, *c, *ctry, *G, *A, *F, *F2, *b, *x, *pw, *q, *qtry, *q0, *qs, *v, *dq;
    double *qa0, *qav, *qad;
    int *piv, *piv2, *freev, *sel;
    int nfree, nsel, ntask, op, rank, rank2;
    int gram_kept; /* F2 holds the Gram matrix (lam 0) of A: 1 A^T A, 2 A A^T, 0 none */
    const pmc_task *task;
    const pmc_blocks *blk; /* the system's block plan, or NULL (setup_rows) */
} ws;

static void carve(ws *w, const pmc_model *m, double *work, int *iwork)
{
    pmc_layout L = pmc_layout_of(m);
    w->m = m;
    w->oMi = work + L.oMi;
    w->Jw = work + L.Jw;
    w->D = work + L.D;
    w->c = work + L.c;
    w->ctry = work + L.ctry;
    w->G = work + L.G;
    w->A = work + L.A;
    w->F = work + L.F;
    w->F2 = work + L.F2;
    w->b = work + L.b;
    w->x = work + L.x;
    w->pw = work + L.pw;
    w->q = work + L.q;
    w->qtry = work + L.qtry;
    w->q0 = work + L.q0;
    w->qs = work + L.qs;
    w->v = work + L.v;
    w->dq = work + L.dq;
    w->qa0 = work + L.qa0;
    w->qav = work + L.qav;
    w->qad = work + L.qad;
    w->piv = iwork + L.piv;
    w->piv2 = iwork + L.piv2;
    w->freev = iwork + L.freev;
    w->sel = iwork + L.sel;
    w->task = NULL;
    w->ntask = 0;
    w->gram_kept = 0;
    w->blk = NULL;
}

static int task_nrows(const pmc_task *t)
{
    return t ? 3 * ((t->kind & PMC_TASK_POSITION ? 1 : 0) + (t->kind & PMC_TASK_ROTATION ? 1 : 0))
             : 0;
}

/* R (row-major) passes pm_pin.validate.rotation's check: every entry of R^T R - I within
 * [-tol, tol] and det R > 0, in the same order of operations (False for NaN); tol <= 0:
 * not checked */
static int is_rotation(const double *R, double tol)
{
    if (tol <= 0.0)
        return 1;
    double a0 = R[0], b0 = R[1], c0 = R[2], a1 = R[3], b1 = R[4], c1 = R[5], a2 = R[6],
           b2 = R[7], c2 = R[8], lo = -tol, e;
    e = a0 * a0 + a1 * a1 + a2 * a2 - 1.0;
    if (!(lo <= e && e <= tol))
        return 0;
    e = b0 * b0 + b1 * b1 + b2 * b2 - 1.0;
    if (!(lo <= e && e <= tol))
        return 0;
    e = c0 * c0 + c1 * c1 + c2 * c2 - 1.0;
    if (!(lo <= e && e <= tol))
        return 0;
    e = a0 * b0 + a1 * b1 + a2 * b2;
    if (!(lo <= e && e <= tol))
        return 0;
    e = a0 * c0 + a1 * c1 + a2 * c2;
    if (!(lo <= e && e <= tol))
        return 0;
    e = b0 * c0 + b1 * c1 + b2 * c2;
    if (!(lo <= e && e <= tol))
        return 0;
    return a0 * (b1 * c2 - b2 * c1) - b0 * (a1 * c2 - a2 * c1) + c0 * (a1 * b2 - a2 * b1) > 0.0;
}

static int all_finite(const double *a, int n)
{
    for (int i = 0; i < n; ++i)
        if (!isfinite(a[i]))
            return 0;
    return 1;
}

/* c (closure rows, then task rows) at q, and G when asked; returns |c|^2. fwd = 0: the
 * placements oMi in the workspace are those of q already (the last eval was at q). */
static double eval_fwd(ws *w, const double *q, double *c, int with_G, int fwd)
{
    const pmc_model *m = w->m;
    if (fwd)
        pmc_forward(m, q, w->oMi);
    if (with_G) {
        pmc_joint_jacobians(m, q, w->oMi, w->Jw);
        w->gram_kept = 0; /* a new G: a new A at the next gather */
    }
    pmc_closure_rows(m, w->oMi, w->Jw, c, with_G ? w->G : NULL, w->D);
    if (w->task)
        pmc_task_rows(m, w->task, w->oMi, w->Jw, c + m->nrows,
                      with_G ? w->G + (size_t)m->nrows * m->nv : NULL);
    double n2 = 0.0;
    for (int i = 0; i < m->nrows + w->ntask; ++i)
        n2 += c[i] * c[i];
    return n2;
}

static double eval(ws *w, const double *q, double *c, int with_G)
{
    return eval_fwd(w, q, c, with_G, 1);
}

/* A = G[sel][:, free] (nsel x nfree) */
static void gather(ws *w)
{
    int nv = w->m->nv, n = w->nfree;
    for (int i = 0; i < w->nsel; ++i) {
        const double *g = w->G + (size_t)w->sel[i] * nv;
        for (int j = 0; j < n; ++j)
            w->A[i * n + j] = g[w->freev[j]];
    }
}

/* F = A^T A + lam I (n x n) or A A^T + lam I (m x m) (into out, default F). Each entry is
 * the sum of its products in the order of the shared index, the products of a zero left
 * out (adding them would not change the sum: it starts at +0 and is never -0): an outer
 * product per row (tall) or column (wide) of A, over its nonzero entries (listed in
 * w->piv2, free while a step operator is made). */
static void gram_into(ws *w, int tall, double lam, double *F)
{
    int m = w->nsel, n = w->nfree, k = tall ? n : m, *nz = w->piv2;
    const double *A = w->A;
    for (int i = 0; i < k; ++i)
        for (int j = 0; j <= i; ++j)
            F[i * k + j] = 0.0;
    for (int r = 0, len = tall ? m : n; r < len; ++r) {
        int cnt = 0; /* the nonzero entries of row r (tall) or column r (wide) of A */
        for (int i = 0; i < k; ++i)
            if ((tall ? A[r * n + i] : A[i * n + r]) != 0.0)
                nz[cnt++] = i;
        for (int a = 0; a < cnt; ++a) {
            int i = nz[a];
            double ai = tall ? A[r * n + i] : A[i * n + r];
            for (int b = 0; b <= a; ++b) {
                int j = nz[b];
                F[i * k + j] += ai * (tall ? A[r * n + j] : A[j * n + r]);
            }
        }
    }
    for (int i = 0; i < k; ++i) {
        F[i * k + i] += lam;
        for (int j = 0; j < i; ++j)
            F[j * k + i] = F[i * k + j];
    }
}

/* Gather A (where a block plan does not take the system from G directly) and factor its
 * step operator; returns the sign of det A when square (else 0). */
static int factor(ws *w)
{
    int m = w->nsel, n = w->nfree, sign = 0;
    w->gram_kept = 0; /* F2 is overwritten below, or A is not gathered (blocks) */
    if (m == n && w->blk &&
        !pmc_blocks_factor(w->blk, w->G, w->m->nv, w->sel, w->freev, w->F, w->piv, &sign,
                           PMC_LU_RTOL, w->piv2)) {
        w->op = OP_BLOCKS; /* A is not gathered: only OP_BLOCKS's solve runs on F */
        return sign;
    }
    gather(w);
    if (m == n) {
        memcpy(w->F, w->A, (size_t)n * n * sizeof(double));
        w->op = pmc_lu_factor(n, w->F, w->piv, &sign, PMC_LU_RTOL, w->piv2, 0) ? OP_LS
                                                                                : OP_SQUARE;
        if (w->op == OP_LS) {
            gram_into(w, 1, 0.0, w->F);
            gram_into(w, 0, 0.0, w->F2);
        }
    } else { /* the Gram matrix in F2 as well: one of the two OP_LS needs */
        int s, k = m > n ? n : m;
        gram_into(w, m > n, 0.0, w->F2);
        memcpy(w->F, w->F2, (size_t)k * k * sizeof(double));
        int singular = pmc_lu_factor(k, w->F, w->piv, &s, PMC_GRAM_RTOL, w->piv2, 1);
        w->op = singular ? OP_LS : (m > n ? OP_TALL : OP_WIDE);
        if (w->op == OP_LS) { /* F = A^T A, F2 = A A^T: the one made, then the other */
            if (m > n) {
                memcpy(w->F, w->F2, (size_t)n * n * sizeof(double));
                gram_into(w, 0, 0.0, w->F2);
            } else {
                gram_into(w, 1, 0.0, w->F);
            }
        }
    }
    if (w->op == OP_LS) { /* singular: rank-revealing factors of both Gram matrices */
        w->rank = pmc_pchol_factor(n, w->F, w->piv, PMC_PCHOL_RTOL, w->pw);
        w->rank2 = pmc_pchol_factor(m, w->F2, w->piv2, PMC_PCHOL_RTOL, w->pw);
    }
    return sign;
}

/* dq = -(operator) b, b = c[sel]; returns 0 when dq is not finite */
static int op_step(ws *w, const double *c, double *dq)
{
    int m = w->nsel, n = w->nfree;
    for (int i = 0; i < m; ++i)
        w->b[i] = c[w->sel[i]];
    switch (w->op) {
    case OP_SQUARE:
        memcpy(w->x, w->b, (size_t)n * sizeof(double));
        pmc_lu_solve(n, w->F, w->piv, w->x);
        break;
    case OP_TALL:
        for (int j = 0; j < n; ++j) {
            double s = 0.0;
            for (int i = 0; i < m; ++i)
                s += w->A[i * n + j] * w->b[i];
            w->x[j] = s;
        }
        pmc_lu_solve(n, w->F, w->piv, w->x);
        break;
    case OP_WIDE:
        pmc_lu_solve(m, w->F, w->piv, w->b);
        for (int j = 0; j < n; ++j) {
            double s = 0.0;
            for (int i = 0; i < m; ++i)
                s += w->A[i * n + j] * w->b[i];
            w->x[j] = s;
        }
        break;
    case OP_BLOCKS:
        pmc_blocks_solve(w->blk, w->F, w->piv, w->b, w->x, w->pw);
        break;
    default: /* OP_LS. A basic least-squares solution x_b (A^T A x_b = A^T b on the
              * pivots of A^T A), then the least-norm solution of A x = A x_b:
              * x = A^T y, A A^T y = A x_b on the pivots of A A^T. That is A^+ b, the
              * rank-revealing step of chain/solve.py. */
        for (int j = 0; j < n; ++j) {
            double s = 0.0;
            for (int i = 0; i < m; ++i)
                s += w->A[i * n + j] * w->b[i];
            w->x[j] = s;
        }
        pmc_pchol_solve(n, w->rank, w->F, w->piv, w->x, w->pw);
        for (int i = 0; i < m; ++i) {
            double s = 0.0;
            for (int j = 0; j < n; ++j)
                s += w->A[i * n + j] * w->x[j];
            w->b[i] = s;
        }
        pmc_pchol_solve(m, w->rank2, w->F2, w->piv2, w->b, w->pw);
        for (int j = 0; j < n; ++j) {
            double s = 0.0;
            for (int i = 0; i < m; ++i)
                s += w->A[i * n + j] * w->b[i];
            w->x[j] = s;
        }
        break;
    }
    for (int j = 0; j < n; ++j)
        dq[j] = -w->x[j];
    return all_finite(dq, n);
}

/* F = the Gram matrix of A plus lam I, as gram(w, tall, lam) bit for bit: the Gram
 * matrix without lam is kept in F2 while A is unchanged (a damped step retried at the same
 * q with another lam reuses it; gram_into adds lam to the diagonal sums last, so
 * (sum + 0) + lam is the same double as sum + lam, the sums being of products >= +0 on
 * the diagonal). */
static void damped_gram(ws *w, int tall, double lam)
{
    int k = tall ? w->nfree : w->nsel;
    if (w->gram_kept != (tall ? 1 : 2)) {
        gram_into(w, tall, 0.0, w->F2);
        w->gram_kept = tall ? 1 : 2;
    }
    memcpy(w->F, w->F2, (size_t)k * k * sizeof(double));
    for (int i = 0; i < k; ++i)
        w->F[i * k + i] += lam;
}

/* the damped step (Levenberg-Marquardt) of A = G[sel][:, free] at the current q */
static int damped_step(ws *w, const double *c, double lam, double *dq)
{
    int m = w->nsel, n = w->nfree, s;
    for (int i = 0; i < m; ++i)
        w->b[i] = c[w->sel[i]];
    if (n <= m) {
        damped_gram(w, 1, lam);
        for (int j = 0; j < n; ++j) {
            double t = 0.0;
            for (int i = 0; i < m; ++i)
                t += w->A[i * n + j] * w->b[i];
            w->x[j] = t;
        }
        if (pmc_lu_factor(n, w->F, w->piv, &s, 0.0, w->piv2, 0))
            return 0;
        pmc_lu_solve(n, w->F, w->piv, w->x);
    } else {
        damped_gram(w, 0, lam);
        if (pmc_lu_factor(m, w->F, w->piv, &s, 0.0, w->piv2, 0))
            return 0;
        pmc_lu_solve(m, w->F, w->piv, w->b);
        for (int j = 0; j < n; ++j) {
            double t = 0.0;
            for (int i = 0; i < m; ++i)
                t += w->A[i * n + j] * w->b[i];
            w->x[j] = t;
        }
    }
    for (int j = 0; j < n; ++j)
        dq[j] = -w->x[j];
    return all_finite(dq, n);
}

/* Working mode at q: sign of det A (square systems), 0 otherwise. It leaves the step
 * operator of the system at q factored (A, F, piv, op): the next Newton may start with it. */
static int mode_at(ws *w, const double *q, int fwd)
{
    eval_fwd(w, q, w->ctry, 1, fwd);
    return factor(w);
}

/* The working mode at a solution q of a solve from w->q0 whose mode there is ref: where q
 * is w->q0 itself, bit for bit (Newton took no step: the guess solves it), its system is
 * the guess's and so is its mode; elsewhere mode_at. */
static int mode_at_solution(ws *w, const double *q, int ref)
{
    if (memcmp(q, w->q0, (size_t)w->m->nq * sizeof(double)) == 0)
        return ref;
    return mode_at(w, q, 0);
}

/* Newton on the free coordinates of q (in place). Returns 1 when |c| <= tol.
 * given: 0, or the operator factored by mode_at is ready: 1 made at another point (a
 * chord operator), 2 made at q itself. have_c: w->c already holds c(q) (it0 steps were
 * taken to reach q). On return the workspace's placements are those of q. */
static int newton(ws *w, double *q, double tol, int max_iter, int given, int have_c, int it0,
                  int *iters, double *res)
{
    const pmc_model *m = w->m;
    int nv = m->nv, n = w->nfree, have_op = given > 0, fresh = given == 2, g_here = fresh, it;
    double tol2 = tol * tol, lam = 0.0, n2 = 0.0;
    if (have_c)
        for (int i = 0; i < m->nrows + w->ntask; ++i)
            n2 += w->c[i] * w->c[i];
    else
        n2 = eval(w, q, w->c, !have_op);
    if (!have_op) { /* the Jacobian came with c: the operator of q */
        factor(w);
        have_op = fresh = g_here = 1;
    }
    double *dq = w->dq;
    int stale = 0; /* the placements are of a rejected trial, not of q */
    for (it = it0; it <= max_iter; ++it) {
        if (n2 <= tol2) {
            if (stale)
                pmc_forward(m, q, w->oMi);
            *iters = it;
            *res = sqrt(n2);
            return 1;
        }
        if (it == max_iter)
            break;
        int ok;
        if (lam == 0.0) {
            if (!have_op) {
                if (!g_here) { /* the placements are of q unless a trial was rejected */
                    eval_fwd(w, q, w->c, 1, stale);
                    stale = 0;
                }
                factor(w);
                have_op = fresh = g_here = 1;
            }
            ok = op_step(w, w->c, dq);
        } else {
            if (!g_here) {
                eval_fwd(w, q, w->c, 1, stale);
                g_here = 1;
                stale = 0;
            }
            gather(w);
            have_op = 0; /* the damped step overwrites the factors */
            ok = damped_step(w, w->c, lam, dq);
        }
        if (!ok) {
            lam = lam == 0.0 ? 1e-6 : 10.0 * lam;
            if (lam > 1e6)
                break;
            continue;
        }
        double s2 = 0.0;
        for (int j = 0; j < n; ++j)
            s2 += dq[j] * dq[j];
        if (s2 > PMC_MAX_STEP * PMC_MAX_STEP) {
            double f = PMC_MAX_STEP / sqrt(s2);
            for (int j = 0; j < n; ++j)
                dq[j] *= f;
        }
        memset(w->v, 0, (size_t)nv * sizeof(double));
        for (int j = 0; j < n; ++j)
            w->v[w->freev[j]] = dq[j];
        pmc_integrate(m, q, w->v, w->qtry);
        double n2t = eval(w, w->qtry, w->ctry, 0);
        stale = !(n2t < n2);
        if (n2t < n2) {
            double ratio = n2t / n2;
            memcpy(q, w->qtry, (size_t)m->nq * sizeof(double));
            memcpy(w->c, w->ctry, (size_t)(m->nrows + w->ntask) * sizeof(double));
            n2 = n2t;
            g_here = 0;
            if (lam > 0.0 || ratio > PMC_CHORD * PMC_CHORD)
                have_op = 0;
            fresh = 0;
            lam = lam < 1e-9 ? 0.0 : 0.1 * lam;
        } else if (have_op && !fresh) {
            have_op = 0;
        } else {
            lam = lam == 0.0 ? 1e-6 : 10.0 * lam;
            if (lam > 1e6)
                break;
        }
    }
    *iters = it;
    *res = sqrt(n2);
    return 0;
}

/* ------------------------------------------------------------------------ FK */
static void set_actuated(const pmc_model *m, double *q, const double *qa)
{
    for (int a = 0; a < m->nactuated; ++a) {
        int j = m->actuated_joint[a], i = m->idx_q[j];
        if (m->kind[j] == PMC_JOINT_REVOLUTE_UNB) {
            q[i] = cos(qa[a]);
            q[i + 1] = sin(qa[a]);
        } else {
            q[i] = qa[a];
        }
    }
}

static void get_actuated(const pmc_model *m, const double *q, double *qa)
{
    for (int a = 0; a < m->nactuated; ++a) {
        int j = m->actuated_joint[a], i = m->idx_q[j];
        qa[a] = m->kind[j] == PMC_JOINT_REVOLUTE_UNB ? atan2(q[i + 1], q[i]) : q[i];
    }
}

static void setup_rows(ws *w, const pmc_task *task, int fk)
{
    const pmc_model *m = w->m;
    w->task = task;
    w->ntask = task_nrows(task);
    w->gram_kept = 0; /* other rows or columns: another A */
    w->nsel = 0;
    for (int r = 0; r < m->nsolver_rows; ++r)
        w->sel[w->nsel++] = m->solver_rows[r];
    for (int r = 0; r < w->ntask; ++r)
        w->sel[w->nsel++] = m->nrows + r;
    if (fk) {
        w->nfree = m->npassive;
        for (int k = 0; k < m->npassive; ++k)
            w->freev[k] = m->passive_v[k];
    } else {
        w->nfree = m->nv;
        for (int k = 0; k < m->nv; ++k)
            w->freev[k] = k;
    }
    /* the block plan where it was found for this system (pmc_check sized it) */
    const pmc_blocks *b = fk ? m->fk_blocks : m->ik_blocks;
    w->blk = b && (fk || (b->task_joint == task->joint && b->task_kind == task->kind)) ? b
                                                                                      : NULL;
}

/* FK along the straight actuated path from the guess's values to qa, tracked (chains
 * without an assembly sign at the guess; pm_pin.chain.solve's _track): each step predicts
 * q + v with v_a = dqa, v_p = -G_p^+ G_a dqa (G at the last point, on the solver rows),
 * and corrects with Newton on the passive coordinates from that operator (to
 * PMC_TRACK_TOL in PMC_TRACK_ITER steps on the way, tol in max(max_iter,
 * PMC_TRACK_ITER) at the end); a step is accepted if the corrector converges and moves
 * q by at most PMC_TRACK_CORRECTION times the predicted move (plus 10 tol), else halved
 * (doubled after a success). q holds the guess on entry. */
static int fk_track(ws *w, const double *qa, const pmc_options *opt, double *q,
                    pmc_report *rep)
{
    const pmc_model *m = w->m;
    int nq = m->nq, nv = m->nv, na = m->nactuated, iters = 0;
    double t = 0.0, h = 1.0, res = 0.0;
    get_actuated(m, q, w->qa0);
    for (;;) {
        if (h > 1.0 - t)
            h = 1.0 - t;
        double tn = t + h >= 1.0 ? 1.0 : t + h;
        int last = tn == 1.0;
        for (int a = 0; a < na; ++a)
            w->qav[a] = last ? qa[a] : w->qa0[a] + (qa[a] - w->qa0[a]) * tn;
        /* the operator of the passive block at q (least norm where wide) */
        eval(w, q, w->c, 1);
        factor(w);
        get_actuated(m, q, w->qad);
        for (int a = 0; a < na; ++a)
            w->qad[a] = w->qav[a] - w->qad[a];
        for (int i = 0; i < m->nrows; ++i) { /* G_a dqa, every closure row */
            double s = 0.0;
            for (int a = 0; a < na; ++a)
                s += w->G[(size_t)i * nv + m->idx_v[m->actuated_joint[a]]] * w->qad[a];
            w->ctry[i] = s;
        }
        if (!op_step(w, w->ctry, w->dq)) { /* dq = -G_p^+ G_a dqa */
            rep->track_t = t;
            rep->track_why = PMC_TRACK_RANK;
            return rep->status = PMC_TRACK_SINGULAR;
        }
        memset(w->v, 0, (size_t)nv * sizeof(double));
        for (int a = 0; a < na; ++a)
            w->v[m->idx_v[m->actuated_joint[a]]] = w->qad[a];
        for (int j = 0; j < w->nfree; ++j)
            w->v[w->freev[j]] = w->dq[j];
        double moved = 0.0;
        for (int k = 0; k < nv; ++k)
            moved += w->v[k] * w->v[k];
        moved = sqrt(moved);
        pmc_integrate(m, q, w->v, w->qs); /* the prediction */
        set_actuated(m, w->qs, w->qav);
        memcpy(w->q, w->qs, (size_t)nq * sizeof(double));
        double tol_k = last ? opt->tol : PMC_TRACK_TOL;
        int cap = last ? (opt->max_iter > PMC_TRACK_ITER ? opt->max_iter : PMC_TRACK_ITER)
                       : PMC_TRACK_ITER;
        int ok = newton(w, w->q, tol_k, cap, 1, 0, 0, &iters, &res);
        if (ok) {
            pmc_difference(m, w->qs, w->q, w->v);
            double d = 0.0;
            for (int k = 0; k < nv; ++k)
                d += w->v[k] * w->v[k];
            ok = sqrt(d) <= PMC_TRACK_CORRECTION * moved + 10.0 * opt->tol;
        }
        if (ok) {
            memcpy(q, w->q, (size_t)nq * sizeof(double));
            t = tn;
            if (last) {
                rep->iterations = iters;
                rep->residual = res;
                return rep->status = PMC_OK;
            }
            h *= 2.0;
            continue;
        }
        h *= 0.5;
        if (h < PMC_TRACK_MIN_STEP) {
            rep->track_t = t;
            rep->track_why = PMC_TRACK_STEPS;
            return rep->status = PMC_TRACK_SINGULAR;
        }
    }
}

static int fk_one(ws *w, const double *qa, const double *guess, const pmc_options *opt,
                  double *q, pmc_report *rep)
{
    const pmc_model *m = w->m;
    int nq = m->nq, iters = 0, ref = 0;
    double res = INFINITY;
    rep->iterations = 0;
    rep->residual = NAN;
    rep->mode = rep->mode_guess = rep->track_why = 0;
    rep->track_t = 0.0;
    if (!all_finite(qa, m->nactuated) || !all_finite(guess, nq)) {
        memcpy(q, guess, (size_t)nq * sizeof(double));
        return rep->status = PMC_BAD_INPUT;
    }
    setup_rows(w, NULL, 1);
    memcpy(w->q0, guess, (size_t)nq * sizeof(double));
    /* an assembly mode exists where the passive system is square and regular at the
     * guess: kept through Newton and the continuation; elsewhere (idle DOF), with
     * keep_mode, the guess's branch is tracked to the target */
    int keep = opt->keep_mode && w->nsel == w->nfree;
    if (keep)
        ref = mode_at(w, w->q0, 1);
    memcpy(q, w->q0, (size_t)nq * sizeof(double));
    if (opt->keep_mode && (!keep || ref == 0))
        return fk_track(w, qa, opt, q, rep);
    rep->mode_guess = ref;
    set_actuated(m, q, qa);
    int status = PMC_NO_CONVERGENCE, have_c = 0, it0 = 0;
    if (keep) {
        /* The operator and c, G of the guess are known (mode_at): the first step is taken
         * from the predicted c(q) = c(q0) + G_a(q0) (qa - qa(q0)) with the guess's operator
         * (a chord step). It is kept if the evaluated |c| after it is below
         * PMC_CHORD^(1/2) times the predicted one; else Newton starts from q as usual. */
        double n2p = 0.0, tol2 = opt->tol * opt->tol;
        get_actuated(m, w->q0, w->qa0);
        for (int i = 0; i < m->nrows; ++i) {
            double ci = w->ctry[i];
            for (int a = 0; a < m->nactuated; ++a)
                ci += w->G[(size_t)i * m->nv + m->idx_v[m->actuated_joint[a]]] *
                      (qa[a] - w->qa0[a]);
            w->c[i] = ci;
            n2p += ci * ci;
        }
        if (n2p > tol2 && op_step(w, w->c, w->dq)) {
            double s2 = 0.0;
            for (int j = 0; j < w->nfree; ++j)
                s2 += w->dq[j] * w->dq[j];
            if (s2 <= PMC_MAX_STEP * PMC_MAX_STEP) {
                memset(w->v, 0, (size_t)m->nv * sizeof(double));
                for (int j = 0; j < w->nfree; ++j)
                    w->v[w->freev[j]] = w->dq[j];
                pmc_integrate(m, q, w->v, w->qtry);
                double n2t = eval(w, w->qtry, w->ctry, 0);
                if (n2t < PMC_CHORD * n2p) {
                    memcpy(q, w->qtry, (size_t)nq * sizeof(double));
                    memcpy(w->c, w->ctry, (size_t)m->nrows * sizeof(double));
                    have_c = it0 = 1;
                }
            }
        }
    }
    /* with the operator of the guess (a chord operator: kept while it contracts) */
    if (newton(w, q, opt->tol, opt->max_iter, keep ? 1 : 0, have_c, it0, &iters, &res)) {
        int got = keep ? mode_at_solution(w, q, ref) : 0;
        if (!keep || got == ref) {
            rep->iterations = iters;
            rep->residual = res;
            rep->mode = got;
            return rep->status = PMC_OK;
        }
        status = PMC_MODE_CHANGE;
        rep->mode = got;
        iters = 0; /* a mode change is reported with no iterations, as chain/solve.py does */
    }
    /* the direct attempt failed: keep what it reports, approach the target in steps */
    int first_iters = iters;
    double first_res = res;
    memcpy(w->qs, q, (size_t)nq * sizeof(double));
    get_actuated(m, w->q0, w->qa0);
    static const int steps[4] = {2, 4, 8, 16};
    for (int s = 0; s < 4; ++s) {
        int ns = steps[s], ok = 1;
        memcpy(q, w->q0, (size_t)nq * sizeof(double));
        for (int k = 1; k <= ns && ok; ++k) {
            for (int a = 0; a < m->nactuated; ++a)
                w->qav[a] = w->qa0[a] + (qa[a] - w->qa0[a]) * ((double)k / ns);
            set_actuated(m, q, w->qav);
            double tk = k == ns ? opt->tol : PMC_STEP_TOL;
            if (!newton(w, q, tk, opt->max_iter, 0, 0, 0, &iters, &res))
                ok = 0;
            else if (keep && mode_at(w, q, 0) != ref)
                ok = 0;
        }
        if (ok) {
            rep->iterations = iters;
            rep->residual = res;
            rep->mode = ref;
            return rep->status = PMC_OK;
        }
    }
    memcpy(q, w->qs, (size_t)nq * sizeof(double));
    rep->iterations = first_iters;
    rep->residual = first_res;
    return rep->status = status;
}

PMC_API int pmc_fk(const pmc_model *m, const double *qa, const double *guess,
                   const pmc_options *opt, double *work, int *iwork, double *q,
                   pmc_report *rep)
{
    ws w;
    if (pmc_check(m) != PMC_MODEL_OK)
        return rep->status = PMC_BAD_MODEL;
    carve(&w, m, work, iwork);
    return fk_one(&w, qa, guess, opt, q, rep);
}

PMC_API int pmc_fk_batch(const pmc_model *m, int n, const double *qa, const double *guess,
                         int guess_stride, int path, const pmc_options *opt, double *work,
                         int *iwork, double *q, pmc_report *reps)
{
    ws w;
    int failed = 0, nq = m->nq;
    if (pmc_check(m) != PMC_MODEL_OK) {
        for (int k = 0; k < n; ++k)
            reps[k].status = PMC_BAD_MODEL;
        return n;
    }
    carve(&w, m, work, iwork);
    const double *last = NULL; /* the last solution found, for a path */
    for (int k = 0; k < n; ++k) {
        const double *g = path && last ? last : guess + (size_t)k * guess_stride;
        if (fk_one(&w, qa + (size_t)k * m->nactuated, g, opt, q + (size_t)k * nq, reps + k))
            ++failed;
        else
            last = q + (size_t)k * nq;
    }
    return failed;
}

/* ------------------------------------------------------------------------ IK */
static int ik_one(ws *w, const pmc_task *task, const double *guess, const pmc_options *opt,
                  double *q, pmc_report *rep)
{
    const pmc_model *m = w->m;
    int nq = m->nq, iters = 0, ref = 0;
    double res = INFINITY;
    rep->iterations = 0;
    rep->residual = NAN;
    rep->mode = rep->mode_guess = rep->track_why = 0;
    rep->track_t = 0.0;
    if (!all_finite(guess, nq) || !all_finite(task->position, 3) ||
        !all_finite(task->rotation, 9) || !all_finite(task->frame, 12) ||
        ((task->kind & PMC_TASK_ROTATION) && !is_rotation(task->rotation, opt->rotation_tol))) {
        memcpy(q, guess, (size_t)nq * sizeof(double));
        return rep->status = PMC_BAD_INPUT;
    }
    if (task->joint < 0 || task->joint >= m->njoints || task_nrows(task) == 0)
        return rep->status = PMC_BAD_INPUT;
    if (opt->guess_mode < -1 || opt->guess_mode > 1) {
        memcpy(q, guess, (size_t)nq * sizeof(double));
        return rep->status = PMC_BAD_INPUT;
    }
    setup_rows(w, task, 0);
    memcpy(w->q0, guess, (size_t)nq * sizeof(double));
    int keep = opt->keep_mode && w->nsel == w->nfree, known = keep && opt->guess_mode != 0;
    memcpy(q, w->q0, (size_t)nq * sizeof(double));
    if (known) { /* the caller's mode at the guess: a guess that solves the task is the
                  * solution in that mode, with no Jacobian; else the system at the guess
                  * as mode_at makes it (its placements are of q0 already) */
        ref = opt->guess_mode;
        double n2 = eval(w, q, w->ctry, 0);
        if (n2 <= opt->tol * opt->tol) {
            rep->mode_guess = rep->mode = ref;
            rep->residual = sqrt(n2);
            return rep->status = PMC_OK;
        }
        eval_fwd(w, q, w->ctry, 1, 0);
        factor(w);
    } else if (keep) {
        ref = mode_at(w, w->q0, 1);
    }
    rep->mode_guess = ref;
    int status = PMC_NO_CONVERGENCE;
    if (keep) /* c(q0) came with the mode */
        memcpy(w->c, w->ctry, (size_t)(m->nrows + w->ntask) * sizeof(double));
    if (newton(w, q, opt->tol, opt->max_iter, keep ? 2 : 0, keep, 0, &iters, &res)) {
        int got = keep ? mode_at_solution(w, q, ref) : 0;
        if (!keep || got == ref) {
            rep->iterations = iters;
            rep->residual = res;
            rep->mode = got;
            return rep->status = PMC_OK;
        }
        status = PMC_MODE_CHANGE;
        rep->mode = got;
        iters = 0;
    }
    int first_iters = iters;
    double first_res = res;
    memcpy(w->qs, q, (size_t)nq * sizeof(double));
    /* the frame's pose at the guess; the path to the target: a line and a geodesic */
    double oMf0[12], R0tR[9], wr[3];
    pmc_forward(m, w->q0, w->oMi);
    pmc_frame_placement(w->oMi, task->joint, task->frame, oMf0);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            R0tR[3 * i + j] = oMf0[i] * task->rotation[j] + oMf0[3 + i] * task->rotation[3 + j] +
                              oMf0[6 + i] * task->rotation[6 + j];
    pmc_log3(R0tR, wr);
    pmc_task tk = *task;
    static const int steps[4] = {2, 4, 8, 16};
    for (int s = 0; s < 4; ++s) {
        int ns = steps[s], ok = 1;
        memcpy(q, w->q0, (size_t)nq * sizeof(double));
        for (int k = 1; k <= ns && ok; ++k) {
            double f = (double)k / ns, wk[3] = {f * wr[0], f * wr[1], f * wr[2]}, E[9];
            for (int i = 0; i < 3; ++i)
                tk.position[i] = oMf0[9 + i] + f * (task->position[i] - oMf0[9 + i]);
            pmc_exp3(wk, E);
            for (int i = 0; i < 3; ++i)
                for (int j = 0; j < 3; ++j)
                    tk.rotation[3 * i + j] = oMf0[3 * i] * E[j] + oMf0[3 * i + 1] * E[3 + j] +
                                             oMf0[3 * i + 2] * E[6 + j];
            w->task = &tk;
            double tol_k = k == ns ? opt->tol : PMC_STEP_TOL;
            int conv = newton(w, q, tol_k, opt->max_iter, 0, 0, 0, &iters, &res);
            w->task = task; /* the mode is that of the final task's system */
            if (!conv)
                ok = 0;
            else if (keep && mode_at(w, q, 0) != ref)
                ok = 0;
        }
        if (ok) {
            rep->iterations = iters;
            rep->residual = res;
            rep->mode = ref;
            return rep->status = PMC_OK;
        }
    }
    memcpy(q, w->qs, (size_t)nq * sizeof(double));
    rep->iterations = first_iters;
    rep->residual = first_res;
    return rep->status = status;
}

PMC_API int pmc_ik(const pmc_model *m, const pmc_task *task, const double *guess,
                   const pmc_options *opt, double *work, int *iwork, double *q,
                   pmc_report *rep)
{
    ws w;
    if (pmc_check(m) != PMC_MODEL_OK)
        return rep->status = PMC_BAD_MODEL;
    carve(&w, m, work, iwork);
    return ik_one(&w, task, guess, opt, q, rep);
}

PMC_API int pmc_ik_batch(const pmc_model *m, int n, const pmc_task *tasks, const double *guess,
                         int guess_stride, int path, const pmc_options *opt, double *work,
                         int *iwork, double *q, pmc_report *reps)
{
    ws w;
    int failed = 0, nq = m->nq;
    if (pmc_check(m) != PMC_MODEL_OK) {
        for (int k = 0; k < n; ++k)
            reps[k].status = PMC_BAD_MODEL;
        return n;
    }
    carve(&w, m, work, iwork);
    const double *last = NULL;
    for (int k = 0; k < n; ++k) {
        const double *g = path && last ? last : guess + (size_t)k * guess_stride;
        if (ik_one(&w, tasks + k, g, opt, q + (size_t)k * nq, reps + k))
            ++failed;
        else
            last = q + (size_t)k * nq;
    }
    return failed;
}

/* ------------------------------------------------------------------ IK of a grid */
/* The index of the converged point of rows r0 .. i nearest (i, j) in squared grid
 * distance (the first found, rows then columns ascending), or -1 where none is. */
static int nearest_solved(const pmc_report *reps, int ncol, int r0, int i, int j)
{
    int best = -1;
    long dist = -1;
    for (int ii = r0; ii <= i; ++ii)
        for (int jj = 0; jj < ncol; ++jj) {
            int k = ii * ncol + jj;
            long d = (long)(ii - i) * (ii - i) + (long)(jj - j) * (jj - j);
            if (reps[k].status == PMC_OK && (best < 0 || d < dist)) {
                best = k;
                dist = d;
            }
        }
    return best;
}

PMC_API int pmc_ik_grid(const pmc_model *m, int nrow, int ncol, const pmc_task *tasks,
                        const double *home, const pmc_options *opt, double *work, int *iwork,
                        double *q, pmc_report *reps)
{
    ws w;
    int n = nrow * ncol, failed = 0, nq = m->nq;
    for (int k = 0; k < n; ++k) { /* not visited yet: not a guess */
        memset(reps + k, 0, sizeof(pmc_report));
        reps[k].status = PMC_NO_CONVERGENCE;
        reps[k].residual = NAN;
    }
    if (pmc_check(m) != PMC_MODEL_OK) {
        for (int k = 0; k < n; ++k)
            reps[k].status = PMC_BAD_MODEL;
        return n;
    }
    carve(&w, m, work, iwork);
    for (int i = 0; i < nrow; ++i) {
        int prev = -1; /* the previous point of this row, where it converged */
        for (int t = 0; t < ncol; ++t) {
            int j = i % 2 == 0 ? t : ncol - 1 - t, k = i * ncol + j, from = prev;
            if (from < 0 && i > 0 && reps[k - ncol].status == PMC_OK)
                from = k - ncol;
            if (from < 0)
                from = nearest_solved(reps, ncol, i > 3 ? i - 3 : 0, i, j);
            const double *g = from < 0 ? home : q + (size_t)from * nq;
            const pmc_task *task = tasks + k;
            double *qk = q + (size_t)k * nq;
            pmc_report *rep = reps + k;
            int iters = 0;
            double res = NAN;
            memcpy(qk, g, (size_t)nq * sizeof(double));
            prev = -1;
            if (!all_finite(g, nq) || !all_finite(task->position, 3) ||
                !all_finite(task->rotation, 9) || !all_finite(task->frame, 12) ||
                task->joint < 0 || task->joint >= m->njoints || task_nrows(task) == 0) {
                rep->status = PMC_BAD_INPUT;
                ++failed;
                continue;
            }
            setup_rows(&w, task, 0);
            int conv = newton(&w, qk, opt->tol, opt->max_iter, 0, 0, 0, &iters, &res);
            rep->iterations = iters;
            rep->residual = res;
            rep->status = conv ? PMC_OK : PMC_NO_CONVERGENCE;
            if (conv)
                prev = k;
            else
                ++failed;
        }
    }
    return failed;
}
