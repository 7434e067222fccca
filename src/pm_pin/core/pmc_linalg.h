/* Small dense linear algebra for pmc (row-major, no allocation). Internal to pmc. */
#ifndef PMC_LINALG_H
#define PMC_LINALG_H

/* LU with partial pivoting of the n x n matrix A, in place. Returns 0, or 1 when a pivot
 * is not above rtol * max|A_ij| or not finite (singular). *sign: the sign of det A (its
 * sign as computed even when singular, 0 when a pivot is exactly zero). */
int pmc_lu_factor(int n, double *A, int *piv, int *sign, double rtol);
/* Solve A x = b with the factors of pmc_lu_factor; b is overwritten by x. */
void pmc_lu_solve(int n, const double *LU, const int *piv, double *b);
/* The pseudo-inverse P (n x m, row-major) of the m x n matrix A, by a one-sided Jacobi
 * SVD; singular values not above rtol * (largest) are dropped (x = P b is the least-norm
 * least-squares solution of A x = b). work: m*n + k*k + k doubles, k = min(m, n). */
void pmc_pinv(int m, int n, const double *A, double rtol, double *P, double *work);

#endif
