/* Small dense linear algebra for pmc (row-major, no allocation). Internal to pmc. */
#ifndef PMC_LINALG_H
#define PMC_LINALG_H

/* LU with partial pivoting of the n x n matrix A, in place. Returns 0, or 1 when a pivot
 * is zero or not finite (singular). *sign: the sign of det A (0 when singular). */
int pmc_lu_factor(int n, double *A, int *piv, int *sign);
/* Solve A x = b with the factors of pmc_lu_factor; b is overwritten by x. */
void pmc_lu_solve(int n, const double *LU, const int *piv, double *b);
/* Least-norm least-squares x = A^+ b of the m x n matrix A, by a one-sided Jacobi SVD;
 * singular values below rtol * (largest) are dropped. work: m*n + k*k + 2*k doubles,
 * k = min(m, n). */
void pmc_pinv_solve(int m, int n, const double *A, const double *b, double rtol, double *x,
                    double *work);

#endif
