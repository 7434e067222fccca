/* pmc: block-triangular factorisation of a solver's square system (pmc.h's pmc_blocks).
 *
 * A chain whose IK task fixes the tool's pose decouples: a hexapod's legs, given the
 * platform, are independent. Permuted by the plan pm_pin.core.blocks finds once from the
 * tree (which joints move which frames), the square system A of a Newton step is block
 * lower-triangular, so det A is the plan's permutation sign times the product of the
 * diagonal blocks' determinants, and a step is a forward substitution over blocks: a few
 * small LUs instead of one of the whole system. The factorisation checks the plan on the
 * numbers it is given (every entry above the diagonal blocks exactly zero); where that
 * fails, or a block is singular, it says so and the solver runs its dense LU instead, so
 * a wrong plan costs time, never a wrong step or a wrong working mode. C99, no
 * allocation. */
#include "pmc.h"
#include "pmc_internal.h"

#include <math.h>
#include <stddef.h>

/* p (n ints) is a permutation of 0..n-1: a bit per value on the stack up to
 * PMC_BLOCKS_BITS values (linear), pairwise beyond (quadratic, no allocation) */
#define PMC_BLOCKS_BITS 2048
static int blk_is_permutation(const int *p, int n)
{
    for (int i = 0; i < n; ++i)
        if (p[i] < 0 || p[i] >= n)
            return 0;
    if (n <= PMC_BLOCKS_BITS) {
        unsigned long long seen[PMC_BLOCKS_BITS / 64] = {0};
        for (int i = 0; i < n; ++i) {
            unsigned long long bit = 1ULL << (p[i] % 64);
            if (seen[p[i] / 64] & bit)
                return 0;
            seen[p[i] / 64] |= bit;
        }
        return 1;
    }
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < i; ++j)
            if (p[j] == p[i])
                return 0;
    return 1;
}

int pmc_blocks_check(const pmc_model *m, const pmc_blocks *b, int fk)
{
    if (b == NULL)
        return PMC_MODEL_OK;
    int n;
    if (fk) {
        if (b->task_joint != -1 || b->task_kind != 0)
            return PMC_MODEL_BAD_BLOCKS;
        n = m->npassive;
    } else {
        if (b->task_joint < 0 || b->task_joint >= m->njoints || b->task_kind < 1 ||
            b->task_kind > 3)
            return PMC_MODEL_BAD_BLOCKS;
        n = m->nv;
    }
    int ntask = fk ? 0 : 3 * ((b->task_kind & 1) + ((b->task_kind >> 1) & 1));
    if (b->n != n || m->nsolver_rows + ntask != n || b->nblocks < 1 || b->nblocks > n ||
        (b->sign != 1 && b->sign != -1) || b->start[0] != 0 || b->start[b->nblocks] != n)
        return PMC_MODEL_BAD_BLOCKS;
    for (int k = 0; k < b->nblocks; ++k)
        if (b->start[k + 1] <= b->start[k])
            return PMC_MODEL_BAD_BLOCKS;
    if (!blk_is_permutation(b->row, n) || !blk_is_permutation(b->col, n))
        return PMC_MODEL_BAD_BLOCKS;
    return PMC_MODEL_OK;
}

PMC_API int pmc_blocks_factor(const pmc_blocks *b, const double *G, int ldg, const int *rows,
                              const int *cols, double *F, int *piv, int *sign, double rtol,
                              int *cidx)
{
    int n = b->n, s = b->sign;
    double amax = 0.0, nan = 0.0; /* nan: the sum of v - v, not 0 where a v is not finite */
    *sign = 0;
    for (int j = 0; j < n; ++j) /* G's column of each position */
        cidx[j] = cols ? cols[b->col[j]] : b->col[j];
    for (int k = 0; k < b->nblocks; ++k) {
        int e = b->start[k + 1];
        for (int i = b->start[k]; i < e; ++i) {
            const double *g = G + (size_t)(rows ? rows[b->row[i]] : b->row[i]) * ldg;
            double *f = F + (size_t)i * n;
            int upper = 0; /* an entry above the diagonal blocks that is not zero */
            for (int j = 0; j < e; ++j) {
                double v = g[cidx[j]];
                f[j] = v;
                nan += v - v;
                amax = fabs(v) > amax ? fabs(v) : amax;
            }
            for (int j = e; j < n; ++j)
                upper |= g[cidx[j]] != 0.0;
            if (upper)
                return 1; /* not block lower-triangular here: the plan does not hold */
        }
    }
    if (nan != 0.0 || !isfinite(amax))
        return 1;
    double cut = rtol * amax;
    for (int k = 0; k < b->nblocks; ++k) {
        int s0 = b->start[k], e = b->start[k + 1];
        for (int c = s0; c < e; ++c) {
            int p = c;
            double best = fabs(F[(size_t)c * n + c]);
            for (int i = c + 1; i < e; ++i) {
                double v = fabs(F[(size_t)i * n + c]);
                if (v > best) {
                    best = v;
                    p = i;
                }
            }
            piv[c] = p;
            if (!(best > cut))
                return 1;
            if (p != c) { /* whole rows up to the block's end: its coupling travels along */
                s = -s;
                double *rc = F + (size_t)c * n, *rp = F + (size_t)p * n;
                for (int j = 0; j < e; ++j) {
                    double t = rc[j];
                    rc[j] = rp[j];
                    rp[j] = t;
                }
            }
            const double *rc = F + (size_t)c * n;
            double d = rc[c];
            if (d < 0.0)
                s = -s;
            for (int i = c + 1; i < e; ++i) {
                double *ri = F + (size_t)i * n, f = ri[c] / d;
                ri[c] = f;
                if (f != 0.0)
                    for (int j = c + 1; j < e; ++j)
                        ri[j] -= f * rc[j];
            }
        }
    }
    *sign = s;
    return 0;
}

PMC_API void pmc_blocks_solve(const pmc_blocks *b, const double *F, const int *piv,
                              const double *rhs, double *x, double *tmp)
{
    int n = b->n;
    for (int i = 0; i < n; ++i)
        tmp[i] = rhs[b->row[i]];
    for (int k = 0; k < b->nblocks; ++k) {
        int s0 = b->start[k], e = b->start[k + 1];
        for (int c = s0; c < e; ++c) {
            int p = piv[c];
            if (p != c) {
                double t = tmp[c];
                tmp[c] = tmp[p];
                tmp[p] = t;
            }
        }
        for (int i = s0; i < e; ++i) { /* the earlier blocks' unknowns, then L */
            const double *fi = F + (size_t)i * n;
            double v = tmp[i];
            for (int j = 0; j < i; ++j)
                v -= fi[j] * tmp[j];
            tmp[i] = v;
        }
        for (int i = e - 1; i >= s0; --i) {
            const double *fi = F + (size_t)i * n;
            double v = tmp[i];
            for (int j = i + 1; j < e; ++j)
                v -= fi[j] * tmp[j];
            tmp[i] = v / fi[i];
        }
    }
    for (int j = 0; j < n; ++j)
        x[b->col[j]] = tmp[j];
}
