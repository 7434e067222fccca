/* Small dense linear algebra for pmc (row-major, no allocation). Internal to pmc. */
#ifndef PMC_LINALG_H
#define PMC_LINALG_H

/* LU with partial pivoting of the n x n matrix A, in place. Returns 0, or 1 when a pivot
 * is not above rtol * max|A_ij| or not finite (singular). *sign: the sign of det A (its
 * sign as computed even when singular, 0 when a pivot is exactly zero). Each elimination
 * runs over the nonzero entries of the pivot row only (listed in cols: n ints of
 * scratch), which gives the dense result bit for bit. stop: return at the first pivot
 * found singular (the factors and sign are then unfinished). */
int pmc_lu_factor(int n, double *A, int *piv, int *sign, double rtol, int *cols, int stop);
/* Solve A x = b with the factors of pmc_lu_factor; b is overwritten by x. */
void pmc_lu_solve(int n, const double *LU, const int *piv, double *b);
/* Pivoted Cholesky of the symmetric positive semi-definite n x n S, in place, on its
 * lower triangle only (the equivalent of a column-pivoted QR of A for S = A^T A): returns
 * the numerical rank r, with pivots not above rtol * max S_ii dropped; perm: the pivot
 * order; col: n doubles of scratch. */
int pmc_pchol_factor(int n, double *S, int *perm, double rtol, double *col);
/* Solve S x = b on the first `rank` pivots (the other unknowns 0): b is overwritten by
 * x; tmp: rank doubles. */
void pmc_pchol_solve(int n, int rank, const double *L, const int *perm, double *b, double *tmp);

#endif
