/* Small dense linear algebra for pmc: LU with partial pivoting, and a rank-revealing
 * (pivoted) Cholesky of Gram matrices for rank-deficient least squares. C99, no
 * allocation. */
#include "pmc_linalg.h"

#include <math.h>
#include <stddef.h>

int pmc_lu_factor(int n, double *A, int *piv, int *sign, double rtol, int *cols, int stop)
{
    int s = 1, singular = 0;
    double amax = 0.0;
    for (int i = 0; i < n * n; ++i)
        if (fabs(A[i]) > amax)
            amax = fabs(A[i]);
    if (!isfinite(amax)) {
        *sign = 0;
        return 1;
    }
    for (int k = 0; k < n; ++k) {
        int p = k;
        double best = fabs(A[k * n + k]);
        for (int i = k + 1; i < n; ++i) {
            double v = fabs(A[i * n + k]);
            if (v > best) {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if (!(best > 0.0)) {
            *sign = 0;
            return 1;
        }
        if (!(best > rtol * amax)) {
            singular = 1;
            if (stop) {
                *sign = 0;
                return 1;
            }
        }
        if (p != k) {
            s = -s;
            for (int j = 0; j < n; ++j) {
                double t = A[k * n + j];
                A[k * n + j] = A[p * n + j];
                A[p * n + j] = t;
            }
        }
        double d = A[k * n + k];
        if (d < 0.0)
            s = -s;
        const double *rk = A + (size_t)k * n;
        int nc = 0;
        for (int j = k + 1; j < n; ++j)
            if (rk[j] != 0.0)
                cols[nc++] = j;
        if (nc == n - k - 1) { /* no zero in the pivot row: cols is k + 1 .. n - 1 */
            for (int i = k + 1; i < n; ++i) {
                double *ri = A + (size_t)i * n, f = ri[k] / d;
                ri[k] = f;
                if (f != 0.0)
                    for (int j = k + 1; j < n; ++j)
                        ri[j] -= f * rk[j];
            }
            continue;
        }
        for (int i = k + 1; i < n; ++i) {
            double *ri = A + (size_t)i * n, f = ri[k] / d;
            ri[k] = f;
            if (f != 0.0)
                for (int c = 0; c < nc; ++c)
                    ri[cols[c]] -= f * rk[cols[c]];
        }
    }
    *sign = s;
    return singular;
}

void pmc_lu_solve(int n, const double *LU, const int *piv, double *b)
{
    for (int k = 0; k < n; ++k) {
        int p = piv[k];
        if (p != k) {
            double t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
    }
    for (int i = 1; i < n; ++i) {
        double s = b[i];
        for (int j = 0; j < i; ++j)
            s -= LU[i * n + j] * b[j];
        b[i] = s;
    }
    for (int i = n - 1; i >= 0; --i) {
        double s = b[i];
        for (int j = i + 1; j < n; ++j)
            s -= LU[i * n + j] * b[j];
        b[i] = s / LU[i * n + i];
    }
}

int pmc_pchol_factor(int n, double *S, int *perm, double rtol, double *col)
{
    double dmax = 0.0;
    for (int i = 0; i < n; ++i) {
        perm[i] = i;
        if (S[i * n + i] > dmax)
            dmax = S[i * n + i];
    }
    if (!isfinite(dmax))
        return 0;
    double cut = rtol * dmax, t;
    for (int k = 0; k < n; ++k) {
        int p = k;
        for (int i = k + 1; i < n; ++i)
            if (S[i * n + i] > S[p * n + p])
                p = i;
        if (!(S[p * n + p] > cut))
            return k;
        if (p != k) { /* k < p; entries (i, j), i >= j */
            for (int j = 0; j < k; ++j) {
                t = S[k * n + j];
                S[k * n + j] = S[p * n + j];
                S[p * n + j] = t;
            }
            t = S[k * n + k];
            S[k * n + k] = S[p * n + p];
            S[p * n + p] = t;
            for (int i = k + 1; i < p; ++i) {
                t = S[i * n + k];
                S[i * n + k] = S[p * n + i];
                S[p * n + i] = t;
            }
            for (int i = p + 1; i < n; ++i) {
                t = S[i * n + k];
                S[i * n + k] = S[i * n + p];
                S[i * n + p] = t;
            }
            int ti = perm[k];
            perm[k] = perm[p];
            perm[p] = ti;
        }
        double d = sqrt(S[k * n + k]);
        S[k * n + k] = d;
        for (int i = k + 1; i < n; ++i)
            col[i] = S[i * n + k] /= d;
        for (int i = k + 1; i < n; ++i) { /* row by row: the same single update per entry */
            double *si = S + (size_t)i * n, f = col[i];
            for (int j = k + 1; j <= i; ++j)
                si[j] -= f * col[j];
        }
    }
    return n;
}

void pmc_pchol_solve(int n, int rank, const double *L, const int *perm, double *b, double *tmp)
{
    for (int i = 0; i < rank; ++i) {
        double s = b[perm[i]];
        for (int j = 0; j < i; ++j)
            s -= L[i * n + j] * tmp[j];
        tmp[i] = s / L[i * n + i];
    }
    for (int i = rank - 1; i >= 0; --i) {
        double s = tmp[i];
        for (int j = i + 1; j < rank; ++j)
            s -= L[j * n + i] * tmp[j];
        tmp[i] = s / L[i * n + i];
    }
    for (int i = 0; i < n; ++i)
        b[i] = 0.0;
    for (int i = 0; i < rank; ++i)
        b[perm[i]] = tmp[i];
}
