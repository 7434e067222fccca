/* Small dense linear algebra for pmc: LU with partial pivoting, and a least-norm
 * least-squares solve through a one-sided (Hestenes) Jacobi SVD. C99, no allocation. */
#include "pmc_linalg.h"

#include <math.h>
#include <stddef.h>

int pmc_lu_factor(int n, double *A, int *piv, int *sign, double rtol)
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
        if (!(best > rtol * amax))
            singular = 1;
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
        for (int i = k + 1; i < n; ++i) {
            double f = A[i * n + k] / d;
            A[i * n + k] = f;
            if (f != 0.0)
                for (int j = k + 1; j < n; ++j)
                    A[i * n + j] -= f * A[k * n + j];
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

/* One-sided Jacobi SVD of B (r x s, r >= s), given as its s columns of length r stored
 * contiguously in U (column j at U + j*r). On return the columns of U are U_j sigma_j and
 * V (s x s, row-major) holds the right singular vectors in its columns. */
static void jacobi_svd(int r, int s, double *U, double *V)
{
    for (int i = 0; i < s; ++i)
        for (int j = 0; j < s; ++j)
            V[i * s + j] = (i == j) ? 1.0 : 0.0;
    for (int sweep = 0; sweep < 60; ++sweep) {
        int rotated = 0;
        for (int p = 0; p < s - 1; ++p) {
            for (int k = p + 1; k < s; ++k) {
                double *up = U + (size_t)p * r, *uk = U + (size_t)k * r;
                double a = 0.0, b = 0.0, g = 0.0;
                for (int i = 0; i < r; ++i) {
                    a += up[i] * up[i];
                    b += uk[i] * uk[i];
                    g += up[i] * uk[i];
                }
                if (g == 0.0 || fabs(g) <= 1e-15 * sqrt(a * b))
                    continue;
                rotated = 1;
                double zeta = (b - a) / (2.0 * g);
                double t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double c = 1.0 / sqrt(1.0 + t * t), sn = c * t;
                for (int i = 0; i < r; ++i) {
                    double x = up[i], y = uk[i];
                    up[i] = c * x - sn * y;
                    uk[i] = sn * x + c * y;
                }
                for (int i = 0; i < s; ++i) {
                    double x = V[i * s + p], y = V[i * s + k];
                    V[i * s + p] = c * x - sn * y;
                    V[i * s + k] = sn * x + c * y;
                }
            }
        }
        if (!rotated)
            break;
    }
}

void pmc_pinv(int m, int n, const double *A, double rtol, double *P, double *work)
{
    int tall = m >= n;
    int r = tall ? m : n, s = tall ? n : m; /* B = A (tall) or A^T (wide), r x s */
    double *U = work, *V = U + (size_t)r * s, *sig = V + (size_t)s * s;
    for (int j = 0; j < s; ++j)
        for (int i = 0; i < r; ++i)
            U[(size_t)j * r + i] = tall ? A[i * n + j] : A[j * n + i];
    jacobi_svd(r, s, U, V);
    double smax = 0.0;
    for (int j = 0; j < s; ++j) {
        double a = 0.0;
        for (int i = 0; i < r; ++i)
            a += U[(size_t)j * r + i] * U[(size_t)j * r + i];
        sig[j] = sqrt(a);
        if (sig[j] > smax)
            smax = sig[j];
    }
    /* the columns of U are u_j s_j: B^+ = sum_j v_j (u_j s_j)^T / s_j^2 (s x r) */
    for (int j = 0; j < s; ++j)
        sig[j] = (sig[j] > rtol * smax && sig[j] > 0.0) ? 1.0 / (sig[j] * sig[j]) : 0.0;
    if (tall) { /* P = A^+ = B^+, n x m: P[a][i] = sum_j V[a][j] U_j[i] / s_j^2 */
        for (int a = 0; a < n; ++a)
            for (int i = 0; i < m; ++i) {
                double t = 0.0;
                for (int j = 0; j < s; ++j)
                    t += V[a * s + j] * U[(size_t)j * r + i] * sig[j];
                P[a * m + i] = t;
            }
    } else { /* P = A^+ = (B^+)^T, n x m: P[a][i] = sum_j U_j[a] V[i][j] / s_j^2 */
        for (int a = 0; a < n; ++a)
            for (int i = 0; i < m; ++i) {
                double t = 0.0;
                for (int j = 0; j < s; ++j)
                    t += U[(size_t)j * r + a] * V[i * s + j] * sig[j];
                P[a * m + i] = t;
            }
    }
}
