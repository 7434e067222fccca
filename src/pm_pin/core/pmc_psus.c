/*
 * pmc_psus: the 3-PSU/S mechanism's closed-form kinematics (see pmc_psus.h).
 *
 * The readable reference of every function here is pm_pin.psus.kinematics (numpy); the
 * tests compare the two to 1e-12 and both against independent oracles (the geometric
 * definition of the IK, the IK round trip of the FK, finite differences of the motion).
 */
#ifndef PMC_PSUS_NO_MATH_H
#include <math.h>
#endif
#include "pmc_psus.h"

#define PMC_PSUS_PI 3.14159265358979323846
#define PMC_PSUS_DEG (PMC_PSUS_PI / 180.0)

/* the parts of the file a LinuxCNC component may leave out are static helpers too */
#if defined(__GNUC__)
#define PMC_PSUS_UNUSED __attribute__((unused))
#else
#define PMC_PSUS_UNUSED
#endif

static int psus_finite(double x) { return x - x == 0.0; }

static double psus_dot(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void psus_cross(const double *a, const double *b, double *out)
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* r = R a (R row-major) */
static void psus_rot(const double *R, const double *a, double *r)
{
    r[0] = R[0] * a[0] + R[1] * a[1] + R[2] * a[2];
    r[1] = R[3] * a[0] + R[4] * a[1] + R[5] * a[2];
    r[2] = R[6] * a[0] + R[7] * a[1] + R[8] * a[2];
}

/* max |R^T R - I| <= tol and det R > 0 (false for NaN): pm_pin.validate's check */
static int psus_is_rotation(const double *R, double tol)
{
    const double a0 = R[0], b0 = R[1], c0 = R[2];
    const double a1 = R[3], b1 = R[4], c1 = R[5];
    const double a2 = R[6], b2 = R[7], c2 = R[8];
    const double e[6] = {a0 * a0 + a1 * a1 + a2 * a2 - 1.0, b0 * b0 + b1 * b1 + b2 * b2 - 1.0,
                         c0 * c0 + c1 * c1 + c2 * c2 - 1.0, a0 * b0 + a1 * b1 + a2 * b2,
                         a0 * c0 + a1 * c1 + a2 * c2,       b0 * c0 + b1 * c1 + b2 * c2};
    int k;
    for (k = 0; k < 6; k++)
        if (!(-tol <= e[k] && e[k] <= tol))
            return 0;
    return a0 * (b1 * c2 - b2 * c1) - b0 * (a1 * c2 - a2 * c1) + c0 * (a1 * b2 - a2 * b1) > 0.0;
}

/* The two largest eigenvalues of G = K K^T (K: rows), from its characteristic cubic. */
static void psus_gram_top(const double *K, double *lam1, double *lam2)
{
    const double *a = K, *b = K + 3, *c = K + 6;
    const double g00 = psus_dot(a, a), g11 = psus_dot(b, b), g22 = psus_dot(c, c);
    const double g01 = psus_dot(a, b), g02 = psus_dot(a, c), g12 = psus_dot(b, c);
    const double m = (g00 + g11 + g22) / 3.0;
    const double b00 = g00 - m, b11 = g11 - m, b22 = g22 - m;
    const double p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (g01 * g01 + g02 * g02 + g12 * g12);
    const double p = sqrt(p2 / 6.0);
    const double detb = b00 * (b11 * b22 - g12 * g12) - g01 * (g01 * b22 - g12 * g02)
                        + g02 * (g01 * g12 - b11 * g02);
    double p3 = p * p * p, ratio, phi, l1, l3, l2;
    if (p3 < 1e-300)
        p3 = 1e-300;
    ratio = detb / (2.0 * p3);
    ratio = ratio > 1.0 ? 1.0 : (ratio < -1.0 ? -1.0 : ratio);
    phi = acos(ratio) / 3.0;
    l1 = m + 2.0 * p * cos(phi);
    l3 = m + 2.0 * p * cos(phi + 2.0 * PMC_PSUS_PI / 3.0);
    l2 = 3.0 * m - l1 - l3;
    *lam1 = l1;
    *lam2 = l2 > 0.0 ? l2 : 0.0;
}

/* 2-norm condition number of K with determinant det: lambda_1 sqrt(lambda_2) / |det| */
static PMC_PSUS_UNUSED double psus_cond3(const double *K, double det)
{
    double l1, l2, out;
    psus_gram_top(K, &l1, &l2);
    if (det == 0.0)
        return INFINITY;
    out = l1 * sqrt(l2) / fabs(det);
    return out > 1.0 ? out : 1.0;
}

/* sha256 of pmc_psus.h and pmc_psus.c, given by setup.py: the bindings check the build
   against the sources beside them */
#ifndef PMC_PSUS_SOURCE_HASH
#define PMC_PSUS_SOURCE_HASH ""
#endif
PMC_PSUS_API const char *pmc_psus_source_hash(void) { return PMC_PSUS_SOURCE_HASH; }

PMC_PSUS_API int pmc_psus_sizes(int *sizes, int n)
{
    const int all[4] = {(int)sizeof(pmc_psus), (int)sizeof(pmc_psus_newton_out),
                        (int)sizeof(pmc_psus_config), (int)sizeof(pmc_psus_dyn)};
    int k;
    for (k = 0; k < n && k < 4; k++)
        sizes[k] = all[k];
    return 4;
}

/* ------------------------------------------------------------------ inverse kinematics */
PMC_PSUS_API int pmc_psus_ik(const pmc_psus *g, const double R[9], double s[3], int *leg)
{
    double out[3];
    int i;
    for (i = 0; i < 3; i++) {
        double p[3], t, disc, si;
        psus_rot(R, g->a[i], p);
        p[0] += g->c[i][0];
        p[1] += g->c[i][1];
        p[2] += g->c[i][2];
        t = psus_dot(g->u[i], p); /* |B_i E_i|, eq. 5 */
        disc = g->L[i] * g->L[i] - psus_dot(p, p) + t * t;
        *leg = i;
        if (!(disc >= 0.0))
            return psus_finite(disc) ? PMC_PSUS_IK_ROD_TOO_SHORT : PMC_PSUS_IK_NOT_FINITE;
        si = t + g->branch[i] * sqrt(disc); /* eq. 6 */
        if (si < -g->ik_slack)
            return PMC_PSUS_IK_BEFORE_RAIL_START;
        if (si > g->rail[i] + g->ik_slack)
            return PMC_PSUS_IK_BEYOND_RAIL_END;
        out[i] = si;
    }
    s[0] = out[0];
    s[1] = out[1];
    s[2] = out[2];
    *leg = -1;
    return PMC_PSUS_OK;
}

/* -------------------------------------------------------------------- Newton on SO(3) */
PMC_PSUS_API int pmc_psus_newton(const pmc_psus *g, const double s[3], const double R0[9],
                                 const double *first, double tol, int max_iter,
                                 pmc_psus_newton_out *out)
{
    double w[3][3], k[3], R[9], fmax = INFINITY;
    int i, it, stepped = 0, code = PMC_PSUS_FK_NO_CONVERGENCE;
    out->iterations = 0;
    out->residual = INFINITY;
    out->same = 1;
    for (i = 0; i < 3; i++) {
        if (!(-g->travel_slack <= s[i] && s[i] <= g->rail[i] + g->travel_slack))
            return PMC_PSUS_FK_JOINT_OUT_OF_RANGE; /* also for NaN */
        w[i][0] = s[i] * g->u[i][0] - g->c[i][0];
        w[i][1] = s[i] * g->u[i][1] - g->c[i][1];
        w[i][2] = s[i] * g->u[i][2] - g->c[i][2];
        k[i] = 0.5 * (psus_dot(g->a[i], g->a[i]) + psus_dot(w[i], w[i]) - g->L[i] * g->L[i]);
    }
    for (i = 0; i < 9; i++)
        R[i] = R0[i];
    for (it = 0; it <= max_iter; it++) {
        double x[3][3], K[9], m0[3], m1[3], m2[3], det, d[3], th2, sa, sb, E[9], T[9];
        int j;
        for (i = 0; i < 3; i++) {
            psus_rot(R, g->a[i], x[i]);
            psus_cross(w[i], x[i], K + 3 * i); /* K row i = w_i x r_i */
        }
        psus_cross(K + 3, K + 6, m0); /* adjugate columns: cross products of K's rows */
        det = psus_dot(K, m0);
        {
            double gv[3], lu[3];
            int done = 0;
            for (i = 0; i < 3; i++)
                lu[i] = (x[i][0] - w[i][0]) * g->u[i][0] + (x[i][1] - w[i][1]) * g->u[i][1]
                        + (x[i][2] - w[i][2]) * g->u[i][2];
            if (it == 0) {
                out->det0 = det;
                for (i = 0; i < 3; i++)
                    out->lu0[i] = lu[i];
            }
            if (it == 0 && first != NULL) { /* a predicted first step: at the guess, its mode */
                if (det == 0.0 || !psus_finite(det)) {
                    code = PMC_PSUS_FK_SINGULAR;
                    break;
                }
                d[0] = first[0];
                d[1] = first[1];
                d[2] = first[2];
            } else {
                fmax = 0.0;
                for (i = 0; i < 3; i++) {
                    double f;
                    gv[i] = k[i] - psus_dot(w[i], x[i]); /* L_i f_i */
                    f = fabs(gv[i]) / g->L[i];
                    if (!(f <= fmax))
                        fmax = f; /* NaN wins */
                }
                done = fmax <= tol;
                if (done) {
                    int same = 1;
                    for (i = 0; i < 3; i++)
                        if ((lu[i] > 0.0) != (out->lu0[i] > 0.0))
                            same = 0;
                    if (out->det0 != 0.0 && (out->det0 > 0.0) != (det > 0.0))
                        same = 0;
                    out->same = same;
                    out->det = det;
                    out->f2 = 0.0;
                    for (j = 0; j < 9; j++) {
                        out->K[j] = K[j];
                        out->f2 += K[j] * K[j];
                    }
                    for (i = 0; i < 3; i++)
                        out->lu[i] = lu[i];
                    if (stepped) {
                        /* R a rotation to rounding: the steps' rounding shrinks or skews its
                           columns by ~1e-17 a call, which a servo loop (each guess the last
                           pose) would add up to a refused guess within a day; past 1e-14, one
                           first-order polar step R (3 I - R^T R) / 2 on R's first two columns */
                        const double e00 = R[0] * R[0] + R[3] * R[3] + R[6] * R[6] - 1.0;
                        const double e11 = R[1] * R[1] + R[4] * R[4] + R[7] * R[7] - 1.0;
                        const double e01 = R[0] * R[1] + R[3] * R[4] + R[6] * R[7];
                        if (!(fabs(e00) <= 1e-14 && fabs(e11) <= 1e-14 && fabs(e01) <= 1e-14)) {
                            const double h0 = 1.0 - 0.5 * e00, h1 = 1.0 - 0.5 * e11, q = 0.5 * e01;
                            for (j = 0; j < 9; j += 3) {
                                const double c0 = R[j], c1 = R[j + 1];
                                R[j] = h0 * c0 - q * c1;
                                R[j + 1] = h1 * c1 - q * c0;
                            }
                        }
                        R[2] = R[3] * R[7] - R[6] * R[4]; /* R[:, 2] = R[:, 0] x R[:, 1] */
                        R[5] = R[6] * R[1] - R[0] * R[7];
                        R[8] = R[0] * R[4] - R[3] * R[1];
                    }
                    for (j = 0; j < 9; j++)
                        out->R[j] = R[j];
                    out->iterations = it;
                    out->residual = fmax;
                    return PMC_PSUS_OK;
                }
                if (it == max_iter)
                    break;
                if (det == 0.0 || !psus_finite(det)) {
                    code = PMC_PSUS_FK_SINGULAR;
                    break;
                }
                psus_cross(K + 6, K, m1);
                psus_cross(K, K + 3, m2);
                for (j = 0; j < 3; j++) /* solve K d = -g */
                    d[j] = -(m0[j] * gv[0] + m1[j] * gv[1] + m2[j] * gv[2]) / det;
            }
        }
        th2 = psus_dot(d, d);
        if (th2 > 1.0) { /* damp steps larger than 1 rad */
            const double scale = 1.0 / sqrt(th2);
            d[0] *= scale;
            d[1] *= scale;
            d[2] *= scale;
            th2 = 1.0;
        }
        if (th2 < 3e-5) { /* the series of sin(th) / th and (1 - cos th) / th^2 */
            sa = 1.0 - th2 * (1.0 / 6.0 - th2 * (1.0 / 120.0));
            sb = 0.5 - th2 * (1.0 / 24.0 - th2 * (1.0 / 720.0));
        } else {
            const double th = sqrt(th2);
            sa = sin(th) / th;
            sb = (1.0 - cos(th)) / th2;
        }
        /* E = exp([d]x) = I + sa [d]x + sb [d]x^2; R <- E R */
        E[0] = 1.0 - sb * (d[1] * d[1] + d[2] * d[2]);
        E[4] = 1.0 - sb * (d[0] * d[0] + d[2] * d[2]);
        E[8] = 1.0 - sb * (d[0] * d[0] + d[1] * d[1]);
        E[1] = sb * d[0] * d[1] - sa * d[2];
        E[3] = sb * d[0] * d[1] + sa * d[2];
        E[2] = sb * d[0] * d[2] + sa * d[1];
        E[6] = sb * d[0] * d[2] - sa * d[1];
        E[5] = sb * d[1] * d[2] - sa * d[0];
        E[7] = sb * d[1] * d[2] + sa * d[0];
        for (i = 0; i < 3; i++)
            for (j = 0; j < 3; j++)
                T[3 * i + j] = E[3 * i] * R[j] + E[3 * i + 1] * R[3 + j] + E[3 * i + 2] * R[6 + j];
        for (j = 0; j < 9; j++)
            R[j] = T[j];
        stepped = 1;
        first = NULL; /* from here on Newton's steps */
    }
    out->iterations = it > max_iter ? max_iter : it;
    out->residual = psus_finite(fmax) ? fmax : INFINITY;
    return code;
}

/* ------------------------------------------------------------- continuation, certified */
PMC_PSUS_API void pmc_psus_config_at(const pmc_psus *g, const double s[3], const double R[9],
                                     pmc_psus_config *c)
{
    double l1, l2, s1, s12;
    int i;
    for (i = 0; i < 9; i++)
        c->R[i] = R[i];
    for (i = 0; i < 3; i++) {
        double x[3], w[3];
        c->s[i] = s[i];
        psus_rot(R, g->a[i], x);
        w[0] = s[i] * g->u[i][0] - g->c[i][0]; /* C_i - O1 */
        w[1] = s[i] * g->u[i][1] - g->c[i][1];
        w[2] = s[i] * g->u[i][2] - g->c[i][2];
        psus_cross(w, x, c->K + 3 * i);
        c->lu[i] = (x[0] - w[0]) * g->u[i][0] + (x[1] - w[1]) * g->u[i][1]
                   + (x[2] - w[2]) * g->u[i][2];
        c->wn[i] = sqrt(psus_dot(w, w));
    }
    psus_cross(c->K + 3, c->K + 6, c->adj);
    psus_cross(c->K + 6, c->K, c->adj + 3);
    psus_cross(c->K, c->K + 3, c->adj + 6);
    c->det = psus_dot(c->K, c->adj);
    psus_gram_top(c->K, &l1, &l2);
    s1 = sqrt(l1);
    s12 = s1 * sqrt(l2);
    c->sig1 = s1 * (1.0 + 1e-9);
    c->sig3 = (s12 > 0.0 ? fabs(c->det) / s12 : 0.0) * (1.0 - 1e-9);
}

PMC_PSUS_API int pmc_psus_own_config(const pmc_psus *g, const double s[3], const double G[9],
                                     pmc_psus_config *c, int *leg, int *why)
{
    double s0[3];
    int i;
    *leg = -1;
    *why = 0;
    for (i = 0; i < 3; i++) {
        double p[3], t, disc, root;
        psus_rot(G, g->a[i], p);
        p[0] += g->c[i][0]; /* A_i - B_i */
        p[1] += g->c[i][1];
        p[2] += g->c[i][2];
        t = psus_dot(g->u[i], p);
        disc = g->L[i] * g->L[i] - psus_dot(p, p) + t * t;
        if (!(disc >= 0.0)) {
            *leg = i;
            *why = 1;
            return PMC_PSUS_GUESS_UNREACHABLE;
        }
        root = s[i] > t ? t + sqrt(disc) : t - sqrt(disc); /* the root on the side of s_i */
        if (!(-g->travel_slack <= root && root <= g->rail[i] + g->travel_slack)) {
            *leg = i;
            *why = 2;
            return PMC_PSUS_GUESS_UNREACHABLE;
        }
        s0[i] = root;
    }
    pmc_psus_config_at(g, s0, G, c);
    return PMC_PSUS_OK;
}

/* K^-1 v from the adjugate */
static void psus_solve(const pmc_psus_config *c, const double *v, double *out)
{
    const double *m = c->adj;
    int k;
    for (k = 0; k < 3; k++)
        out[k] = (m[k] * v[0] + m[3 + k] * v[1] + m[6 + k] * v[2]) / c->det;
}

/* The certificate from a configuration (R_0, s_0) whose K has singular values <= sig1 and
 * >= sig3 and l_i . u_i = lu, to travels s_0 + d, for a pose theta from R_0 that closes the
 * legs there; e1 >= sqrt(sum_i |a_i|^2 |w_i|^2), eta >= |K^-1 (lu d)| + |K^-1 d^2 / 2|.
 *
 * In the chart R = exp([v]x) R_0 the closures' derivative is K(R, s(lam)) J_l(v), K's row
 * i moves by at most |a_i| (|d_i| + |w_i| |v|): on the ball |v| <= rho the simplified
 * Newton map v -> v - K_0^-1 Phi contracts with q = (e0 + e1 rho) / sig3 + rho / 2 and
 * moves the centre by at most eta; where q < 1 and eta <= (1 - q) rho every point of the
 * path has exactly one pose in the ball, moving continuously from v = 0, with det K
 * nonzero; the zero stays within r = eta / (1 - q), so l_i . u_i moves by at most
 * |a_i| r + |d_i| and kappa_II stays below (sig1 + E) / (sig3 - E), E = e0 + e1 r. */
static int psus_certified(const pmc_psus *g, const double *d, const double *lu, double sig1,
                          double sig3, double e1, double eta, double theta, double limit)
{
    double an[3], e0, q0, q1, rho, room, r;
    int i;
    for (i = 0; i < 3; i++)
        an[i] = sqrt(psus_dot(g->a[i], g->a[i])) * (1.0 + 1e-12);
    e0 = sqrt((an[0] * d[0]) * (an[0] * d[0]) + (an[1] * d[1]) * (an[1] * d[1])
              + (an[2] * d[2]) * (an[2] * d[2]))
         * (1.0 + 1e-9);
    if (!(sig3 > 0.0))
        return PMC_PSUS_CERT_UNIQUE;
    q0 = e0 / sig3;
    q1 = e1 / sig3 + 0.5;
    if (!(q0 < 1.0))
        return PMC_PSUS_CERT_UNIQUE;
    eta = eta * (1.0 + 1e-9) + 1e-15;
    rho = (1.0 - q0) / (2.0 * q1);
    if (theta > rho)
        rho = theta;
    room = 1.0 - q0 - q1 * rho;
    if (!(rho <= 1.0 && eta <= room * rho))
        return PMC_PSUS_CERT_UNIQUE;
    r = eta / room;
    if (theta > r)
        r = theta;
    for (i = 0; i < 3; i++)
        if (!(an[i] * r + fabs(d[i]) < fabs(lu[i])))
            return PMC_PSUS_CERT_BRANCH;
    if (limit < INFINITY) {
        const double e = e0 + e1 * r;
        if (!(sig3 > e && sig1 + e <= limit * (sig3 - e)))
            return PMC_PSUS_CERT_KAPPA;
    }
    return PMC_PSUS_CERT_OK;
}

PMC_PSUS_API int pmc_psus_certify(const pmc_psus *g, const pmc_psus_config *c,
                                  const double s[3], double theta, double limit)
{
    double d[3], v[3], v1[3], v2[3], e1 = 0.0;
    int i;
    for (i = 0; i < 3; i++)
        d[i] = s[i] - c->s[i];
    if (!(c->sig3 > 0.0))
        return PMC_PSUS_CERT_UNIQUE;
    for (i = 0; i < 3; i++) {
        const double aw = sqrt(psus_dot(g->a[i], g->a[i])) * (1.0 + 1e-12) * c->wn[i];
        e1 += aw * aw;
    }
    e1 = sqrt(e1) * (1.0 + 1e-9); /* how fast K turns with R */
    for (i = 0; i < 3; i++)
        v[i] = c->lu[i] * d[i];
    psus_solve(c, v, v1);
    for (i = 0; i < 3; i++)
        v[i] = 0.5 * d[i] * d[i];
    psus_solve(c, v, v2);
    return psus_certified(g, d, c->lu, c->sig1, c->sig3, e1,
                          sqrt(psus_dot(v1, v1)) + sqrt(psus_dot(v2, v2)), theta, limit);
}

PMC_PSUS_API double pmc_psus_angle(const double A[9], const double B[9])
{
    double d2 = 0.0, x;
    int k;
    for (k = 0; k < 9; k++)
        d2 += (A[k] - B[k]) * (A[k] - B[k]);
    x = sqrt(d2) / (2.0 * sqrt(2.0));
    return 2.0 * asin(x < 1.0 ? x : 1.0);
}

PMC_PSUS_API int pmc_psus_fk(const pmc_psus *g, const double s[3], const double G[9],
                             double tol, int max_iter, double limit, int keep_mode,
                             pmc_psus_newton_out *out, int *leg, int *why)
{
    pmc_psus_config c0;
    int code, own;
    *leg = -1;
    *why = 0;
    if (!psus_is_rotation(G, g->rot_tol))
        return PMC_PSUS_GUESS_NOT_ROTATION;
    code = pmc_psus_newton(g, s, G, NULL, tol, max_iter, out);
    if (!keep_mode || code == PMC_PSUS_FK_JOINT_OUT_OF_RANGE)
        return code;
    own = pmc_psus_own_config(g, s, G, &c0, leg, why);
    if (own != PMC_PSUS_OK)
        return own;
    if (code != PMC_PSUS_OK)
        return PMC_PSUS_FK_UNCERTIFIED;
    if (pmc_psus_certify(g, &c0, s, pmc_psus_angle(G, out->R), limit) != PMC_PSUS_CERT_OK)
        return PMC_PSUS_FK_UNCERTIFIED;
    return PMC_PSUS_OK;
}

/* ------------------------------------------------------------------------- LinuxCNC */
PMC_PSUS_API void pmc_psus_rotation_xyz(double a, double b, double c, double R[9])
{
    const double ca = cos(a), sa = sin(a), cb = cos(b), sb = sin(b), cc = cos(c), sc = sin(c);
    R[0] = cb * cc;
    R[1] = -cb * sc;
    R[2] = sb;
    R[3] = sa * sb * cc + ca * sc;
    R[4] = ca * cc - sa * sb * sc;
    R[5] = -sa * cb;
    R[6] = sa * sc - ca * sb * cc;
    R[7] = ca * sb * sc + sa * cc;
    R[8] = ca * cb;
}

PMC_PSUS_API int pmc_psus_ik_deg(const pmc_psus *g, const double abc[3], double q[3], int *leg)
{
    double R[9], s[3];
    int code;
    if (!psus_finite(abc[0]) || !psus_finite(abc[1]) || !psus_finite(abc[2])) {
        *leg = -1;
        return PMC_PSUS_IK_NOT_FINITE;
    }
    pmc_psus_rotation_xyz(abc[0] * PMC_PSUS_DEG, abc[1] * PMC_PSUS_DEG, abc[2] * PMC_PSUS_DEG, R);
    code = pmc_psus_ik(g, R, s, leg);
    if (code == PMC_PSUS_OK) {
        q[0] = s[0] - g->zero[0];
        q[1] = s[1] - g->zero[1];
        q[2] = s[2] - g->zero[2];
    }
    return code;
}

PMC_PSUS_API int pmc_psus_fk_working_mode(const pmc_psus *g, const double s[3], double R[9],
                                          int *iterations)
{
    pmc_psus_newton_out out;
    int i, code = pmc_psus_newton(g, s, R, NULL, g->fk_tol, g->fk_max_iter, &out);
    *iterations = out.iterations;
    if (code != PMC_PSUS_OK)
        return code;
    for (i = 0; i < 3; i++)
        if (g->branch[i] < 0.0 ? !(out.lu[i] > 0.0) : !(out.lu[i] < 0.0))
            return PMC_PSUS_FK_OTHER_MODE;
    if ((out.det >= 0.0 ? 1 : -1) != g->home_det_sign)
        return PMC_PSUS_FK_OTHER_MODE;
    for (i = 0; i < 9; i++)
        R[i] = out.R[i];
    return PMC_PSUS_OK;
}

/* x shifted by whole turns to lie within 180 deg of ref [deg] */
static double psus_unwrap_deg(double x, double ref)
{
    return x + 360.0 * floor((ref - x) / 360.0 + 0.5);
}

PMC_PSUS_API int pmc_psus_fk_deg(const pmc_psus *g, const double q[3], double abc[3],
                                 int *iterations)
{
    double R[9], gs[3], s[3], ang[3], cb;
    int code, n = 0, used_home;
    s[0] = q[0] + g->zero[0];
    s[1] = q[1] + g->zero[1];
    s[2] = q[2] + g->zero[2];
    gs[0] = psus_finite(abc[0]) ? abc[0] : 0.0;
    gs[1] = psus_finite(abc[1]) ? abc[1] : 0.0;
    gs[2] = psus_finite(abc[2]) ? abc[2] : 0.0;
    used_home = gs[0] == 0.0 && gs[1] == 0.0 && gs[2] == 0.0;
    pmc_psus_rotation_xyz(gs[0] * PMC_PSUS_DEG, gs[1] * PMC_PSUS_DEG, gs[2] * PMC_PSUS_DEG, R);
    code = pmc_psus_fk_working_mode(g, s, R, iterations);
    if (code != PMC_PSUS_OK && code != PMC_PSUS_FK_JOINT_OUT_OF_RANGE && !used_home) {
        pmc_psus_rotation_xyz(0.0, 0.0, 0.0, R); /* once more from home */
        code = pmc_psus_fk_working_mode(g, s, R, &n);
        *iterations += n;
    }
    if (code != PMC_PSUS_OK)
        return code;
    /* R = Rx(a) Ry(b) Rz(c): R02 = sin b, R12 = -sin a cos b, R01 = -cos b sin c */
    ang[1] = asin(R[2] > 1.0 ? 1.0 : (R[2] < -1.0 ? -1.0 : R[2]));
    cb = sqrt(R[0] * R[0] + R[1] * R[1]);
    if (cb < 1e-12) { /* gimbal lock: a = 0 */
        ang[0] = 0.0;
        ang[2] = atan2(R[3], R[4]);
    } else {
        ang[0] = atan2(-R[5], R[8]);
        ang[2] = atan2(-R[1], R[0]);
    }
    abc[0] = psus_unwrap_deg(ang[0] / PMC_PSUS_DEG, gs[0]);
    abc[1] = psus_unwrap_deg(ang[1] / PMC_PSUS_DEG, gs[1]);
    abc[2] = psus_unwrap_deg(ang[2] / PMC_PSUS_DEG, gs[2]);
    return PMC_PSUS_OK;
}

#ifndef PMC_PSUS_SERVO_ONLY
/* -------------------------------------------------------------------------- batches */
PMC_PSUS_API void pmc_psus_fk_batch(const pmc_psus *g, ptrdiff_t n, const double *s,
                                    const double *G, double tol, int max_iter, double limit,
                                    int keep_mode, double *R, int *code)
{
    pmc_psus_newton_out out;
    ptrdiff_t p;
    int leg, why, k;
    for (p = 0; p < n; p++) {
        code[p] = pmc_psus_fk(g, s + 3 * p, G + 9 * p, tol, max_iter, limit, keep_mode, &out,
                              &leg, &why);
        for (k = 0; k < 9; k++)
            R[9 * p + k] = code[p] == PMC_PSUS_OK ? out.R[k] : G[9 * p + k];
    }
}

#define PSUS_LANES 16

/* an AVX2 clone of the batch IK where the compiler and the loader can pick one at run
   time (GCC's ifunc on x86-64 Linux); the same operations, each on one pose's numbers */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) \
    && !defined(PMC_PSUS_STATIC)
#define PSUS_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define PSUS_CLONES
#endif

/* Per leg i: t_i - t0_i = sum_k T[i][k] x_k and w_i = sum_k W[i][k] x_k over the entries
 * x_k of R (row-major), t0_i = u_i . c_i, d0_i = L_i^2 - |a_i|^2 - |c_i|^2, and
 * disc_i = t_i^2 + w_i + d0_i: both affine in R, so a batch is a few sums of products. */
PSUS_CLONES
PMC_PSUS_API ptrdiff_t pmc_psus_ik_batch(const pmc_psus *g, const double b[3], ptrdiff_t start,
                                         ptrdiff_t stop, const double *R, int check,
                                         double *s, unsigned char *ok, int *code)
{
    double T[3][9], W[3][9], T0[3], D0[3], HI[3];
    const double LO = -g->ik_slack, EPS = g->rot_tol / 8.0;
    double x[9][PSUS_LANES], t[PSUS_LANES], w[PSUS_LANES], sv[3][PSUS_LANES];
    double dev[PSUS_LANES], pre[PSUS_LANES], bad[PSUS_LANES], nbad;
    int cols[9], ncols = 0;
    ptrdiff_t p0, p;
    int i, j, l, m;

    for (i = 0; i < 3; i++) {
        for (j = 0; j < 9; j++) {
            T[i][j] = g->u[i][j / 3] * g->a[i][j % 3];
            W[i][j] = -2.0 * g->c[i][j / 3] * g->a[i][j % 3];
        }
        T0[i] = psus_dot(g->u[i], g->c[i]);
        D0[i] = g->L[i] * g->L[i] - psus_dot(g->a[i], g->a[i]) - psus_dot(g->c[i], g->c[i]);
        HI[i] = g->rail[i] + g->ik_slack;
    }
    /* the entries of R with a coefficient (with the design's anchors in the platform
       plane, R[:, 2] has none): a finite sum does not change without them */
    for (j = 0; j < 9; j++)
        if (T[0][j] != 0.0 || T[1][j] != 0.0 || T[2][j] != 0.0 || W[0][j] != 0.0
            || W[1][j] != 0.0 || W[2][j] != 0.0)
            cols[ncols++] = j;
    if (ncols == 0)
        cols[ncols++] = 0;

    for (p0 = start; p0 < stop; p0 += PSUS_LANES) {
        m = stop - p0 < PSUS_LANES ? (int)(stop - p0) : PSUS_LANES;
        for (l = 0; l < PSUS_LANES; l++) { /* a short last block repeats its first pose */
            const double *q = R + 9 * (p0 + (l < m ? l : 0));
            for (j = 0; j < 9; j++)
                x[j][l] = q[j];
        }
        for (l = 0; l < PSUS_LANES; l++) {
            /* with check: columns a, b, c with |a|^2 - 1, |b|^2 - 1, a . b and the entries
               of c - a x b summing to at most EPS vouch for max |R^T R - I| <= 8 EPS and
               det R > 0 (NaN and infinity fail); without: every entry finite (the entries
               without a coefficient too, which the sums below leave out) */
            if (check)
                dev[l] = fabs(x[0][l] * x[0][l] + x[3][l] * x[3][l] + x[6][l] * x[6][l] - 1.0)
                         + fabs(x[1][l] * x[1][l] + x[4][l] * x[4][l] + x[7][l] * x[7][l] - 1.0)
                         + fabs(x[0][l] * x[1][l] + x[3][l] * x[4][l] + x[6][l] * x[7][l])
                         + fabs(x[3][l] * x[7][l] - x[6][l] * x[4][l] - x[2][l])
                         + fabs(x[6][l] * x[1][l] - x[0][l] * x[7][l] - x[5][l])
                         + fabs(x[0][l] * x[4][l] - x[3][l] * x[1][l] - x[8][l]);
            else
                dev[l] = (x[0][l] - x[0][l]) + (x[1][l] - x[1][l]) + (x[2][l] - x[2][l])
                         + (x[3][l] - x[3][l]) + (x[4][l] - x[4][l]) + (x[5][l] - x[5][l])
                         + (x[6][l] - x[6][l]) + (x[7][l] - x[7][l]) + (x[8][l] - x[8][l]);
            pre[l] = dev[l] <= EPS ? 0.0 : 1.0;
            bad[l] = pre[l];
        }
        for (i = 0; i < 3; i++) {
            const double *x0 = x[cols[0]], a0 = T[i][cols[0]], b0 = W[i][cols[0]];
            for (l = 0; l < PSUS_LANES; l++) {
                t[l] = a0 * x0[l];
                w[l] = b0 * x0[l];
            }
            for (j = 1; j < ncols; j++) {
                const double *xc = x[cols[j]], a = T[i][cols[j]], bw = W[i][cols[j]];
                for (l = 0; l < PSUS_LANES; l++) {
                    t[l] = t[l] + a * xc[l];
                    w[l] = w[l] + bw * xc[l];
                }
            }
            for (l = 0; l < PSUS_LANES; l++) {
                const double ti = t[l] + T0[i];
                const double disc = (ti * ti + w[l]) + D0[i];
                const double si = ti + b[i] * sqrt(disc);
                sv[i][l] = si;
                bad[l] += (disc >= 0.0 ? 0.0 : 1.0) + (si >= LO ? 0.0 : 1.0)
                          + (si <= HI[i] ? 0.0 : 1.0);
            }
        }
        nbad = 0.0;
        for (l = 0; l < PSUS_LANES; l++)
            nbad += bad[l];
        for (l = 0; l < m; l++) {
            p = p0 + l;
            if (nbad != 0.0 && bad[l] != 0.0) {
                if (pre[l] != 0.0) {
                    *code = check ? PMC_PSUS_BATCH_CHECK : PMC_PSUS_BATCH_NOT_FINITE;
                    return p;
                }
                if (ok == NULL) {
                    *code = PMC_PSUS_BATCH_UNREACHABLE;
                    return p;
                }
                s[3 * p] = s[3 * p + 1] = s[3 * p + 2] = NAN;
                ok[p] = 0;
                continue;
            }
            s[3 * p] = sv[0][l];
            s[3 * p + 1] = sv[1][l];
            s[3 * p + 2] = sv[2][l];
            if (ok)
                ok[p] = 1;
        }
    }
    *code = PMC_PSUS_BATCH_DONE;
    return stop;
}

/* ------------------------------------------------ the inverse dynamics' kinematics */
static double psus_clip1(double x) { return x < -1.0 ? -1.0 : (x > 1.0 ? 1.0 : x); }

PMC_PSUS_API int pmc_psus_motion(const pmc_psus_dyn *d, const double *in, double *qva,
                                 double *out)
{
    const pmc_psus *g = &d->g;
    const int nv = d->nv;
    const double *R = in, *w = in + 9, *wd = in + 12;
    double lg[3][11], K[9], adj[9], det, fro2, inv_det;
    double al, be, ga, ca, sa, cb, sb, e3x, e3y, e3z, icb;
    double i00, i01, i02, i11, i12, i21, i22, thd0, thd1, thd2;
    double c1y, c1z, wxy0, wxy1, wxy2, c2x, c2y, c2z, bx, by, bz;
    int i, k;
    if (!psus_is_rotation(R, g->rot_tol))
        return PMC_PSUS_MOTION_NOT_ROTATION;
    if (!psus_finite(w[0] + w[1] + w[2]) || !psus_finite(wd[0] + wd[1] + wd[2]))
        return PMC_PSUS_MOTION_NOT_FINITE;
    /* the legs: r = R a_i, ell = C_i - A_i, l . u, K row r x ell, s_i */
    for (i = 0; i < 3; i++) {
        const double *u = g->u[i];
        double r[3], p[3], t, disc, s, e[3], lu;
        psus_rot(R, g->a[i], r);
        p[0] = r[0] + g->c[i][0]; /* A_i - B_i */
        p[1] = r[1] + g->c[i][1];
        p[2] = r[2] + g->c[i][2];
        t = psus_dot(p, u);
        disc = t * t - psus_dot(p, p) + g->L[i] * g->L[i];
        s = t + g->branch[i] * sqrt(disc > 0.0 ? disc : 0.0);
        e[0] = s * u[0] - p[0];
        e[1] = s * u[1] - p[1];
        e[2] = s * u[2] - p[2];
        lu = psus_dot(e, u);
        /* reach, rail, kappa_I = L / |l . u| */
        if (!(disc >= 0.0 && 0.0 <= s && s <= g->rail[i] && fabs(lu) * d->kmax >= g->L[i]))
            return PMC_PSUS_MOTION_LEG;
        for (k = 0; k < 3; k++) {
            lg[i][k] = r[k];
            lg[i][3 + k] = e[k];
        }
        lg[i][6] = lu;
        lg[i][10] = s;
        psus_cross(r, e, K + 3 * i);
    }
    psus_cross(K + 3, K + 6, adj);
    psus_cross(K + 6, K, adj + 3);
    psus_cross(K, K + 3, adj + 6);
    det = psus_dot(K, adj);
    if (det == 0.0 || !psus_finite(det))
        return PMC_PSUS_MOTION_DET;
    fro2 = 0.0;
    for (k = 0; k < 9; k++)
        fro2 += K[k] * K[k];
    /* kappa_II = cond(K) <= |K|_F^3 / |det K|: the bound decides most poses */
    if (fro2 * sqrt(fro2) > d->kmax * fabs(det) && psus_cond3(K, det) > d->kmax)
        return PMC_PSUS_MOTION_KAPPA;
    if (hypot(R[0], R[1]) < 1e-9)
        return PMC_PSUS_MOTION_GIMBAL;
    /* J^-1 = K^-1 diag(lu): the columns W_k = J^-1 e_k */
    inv_det = 1.0 / det;
    for (i = 0; i < 3; i++)
        for (k = 0; k < 3; k++)
            out[10 + 3 * i + k] = adj[3 * i + k] * inv_det * lg[i][6];
    /* platform angles (R = Rx Ry Rz) and omega = E th', E = [e_x, Rx e_y, Rx Ry e_z] */
    al = atan2(-R[5], R[8]);
    be = asin(psus_clip1(R[2]));
    ga = atan2(-R[1], R[0]);
    ca = cos(al);
    sa = sin(al);
    cb = cos(be);
    sb = sin(be);
    e3x = sb;
    e3y = -sa * cb;
    e3z = ca * cb;
    if (cb == 0.0)
        return PMC_PSUS_MOTION_ZERO_DIVISION;
    icb = 1.0 / cb; /* det E = cos(beta) */
    i00 = (ca * e3z - sa * e3y) * icb;
    i01 = sa * e3x * icb;
    i02 = -ca * e3x * icb;
    i11 = e3z * icb;
    i12 = -e3y * icb;
    i21 = -sa * icb;
    i22 = ca * icb;
    thd0 = i00 * w[0] + i01 * w[1] + i02 * w[2];
    thd1 = i11 * w[1] + i12 * w[2];
    thd2 = i21 * w[1] + i22 * w[2];
    /* E' th' = th1' (w_x x e2) + th2' (w_xy x e3), w_x = th0' e_x, w_xy = w_x + th1' e2 */
    c1y = -thd0 * sa;
    c1z = thd0 * ca;
    wxy0 = thd0;
    wxy1 = thd1 * ca;
    wxy2 = thd1 * sa;
    c2x = wxy1 * e3z - wxy2 * e3y;
    c2y = wxy2 * e3x - wxy0 * e3z;
    c2z = wxy0 * e3y - wxy1 * e3x;
    bx = wd[0] - thd2 * c2x;
    by = wd[1] - thd1 * c1y - thd2 * c2y;
    bz = wd[2] - thd1 * c1z - thd2 * c2z;
    for (k = 0; k < 3 * nv; k++)
        qva[k] = 0.0;
    qva[d->jp[0]] = al;
    qva[d->jp[1]] = be;
    qva[d->jp[2]] = ga;
    qva[nv + d->jp[0]] = thd0;
    qva[nv + d->jp[1]] = thd1;
    qva[nv + d->jp[2]] = thd2;
    qva[2 * nv + d->jp[0]] = i00 * bx + i01 * by + i02 * bz;
    qva[2 * nv + d->jp[1]] = i11 * by + i12 * bz;
    qva[2 * nv + d->jp[2]] = i21 * by + i22 * bz;
    for (i = 0; i < 3; i++) {
        const double *r = lg[i], *e = lg[i] + 3, lu = lg[i][6], *kr = K + 3 * i, *u = g->u[i];
        const double *qa = d->QL[i][0], *qb = d->QL[i][1], *qc = d->QL[i][2];
        double *uf = out + 19 + 9 * i;
        double sd, wr[3], ed[3], ar[3], sdd, edd[3], we[3], wed[3], de[3], wwe[3];
        double M[9], d0, y, z, xv[3], dd0, yd, zd, ddd0, ddd1, ddd2;
        double u2, cu2, icu2, u2d, u2dd, rho2, irho2, num;
        sd = psus_dot(kr, w) / lu;
        /* w x r, ell' = sd u - w x r, acc_r = wd x r + w x (w x r) */
        psus_cross(w, r, wr);
        for (k = 0; k < 3; k++)
            ed[k] = sd * u[k] - wr[k];
        ar[0] = wd[1] * r[2] - wd[2] * r[1] + w[1] * wr[2] - w[2] * wr[1];
        ar[1] = wd[2] * r[0] - wd[0] * r[2] + w[2] * wr[0] - w[0] * wr[2];
        ar[2] = wd[0] * r[1] - wd[1] * r[0] + w[0] * wr[1] - w[1] * wr[0];
        /* sddot from d2/dt2 |ell|^2 = 0: ell . (s'' u - acc_r) + |ell'|^2 = 0 */
        sdd = (psus_dot(e, ar) - psus_dot(ed, ed)) / lu;
        for (k = 0; k < 3; k++)
            edd[k] = sdd * u[k] - ar[k];
        out[7 + i] = sd;
        qva[d->js[i]] = lg[i][10] - d->offset[i];
        qva[nv + d->js[i]] = sd;
        qva[2 * nv + d->js[i]] = sdd;
        /* w x ell, w x ell', wd x ell, w x (w x ell) */
        psus_cross(w, e, we);
        psus_cross(w, ed, wed);
        psus_cross(wd, e, de);
        psus_cross(w, we, wwe);
        /* the rod direction d = Q_i^T R^T ell / L = Rx(u1) Ry(u2) e_z, M = Q_i^T R^T / L */
        for (k = 0; k < 3; k++) {
            M[k] = qa[0] * R[3 * k] + qa[1] * R[3 * k + 1] + qa[2] * R[3 * k + 2];
            M[3 + k] = qb[0] * R[3 * k] + qb[1] * R[3 * k + 1] + qb[2] * R[3 * k + 2];
            M[6 + k] = qc[0] * R[3 * k] + qc[1] * R[3 * k + 1] + qc[2] * R[3 * k + 2];
        }
        d0 = psus_dot(M, e);
        y = psus_dot(M + 3, e);
        z = psus_dot(M + 6, e);
        for (k = 0; k < 3; k++)
            xv[k] = ed[k] - we[k];
        dd0 = psus_dot(M, xv);
        yd = psus_dot(M + 3, xv);
        zd = psus_dot(M + 6, xv);
        for (k = 0; k < 3; k++)
            xv[k] = edd[k] - de[k] - 2.0 * wed[k] + wwe[k];
        ddd0 = psus_dot(M, xv);
        ddd1 = psus_dot(M + 3, xv);
        ddd2 = psus_dot(M + 6, xv);
        u2 = asin(psus_clip1(d0));
        cu2 = cos(u2);
        rho2 = y * y + z * z;
        if (cu2 == 0.0 || rho2 == 0.0)
            return PMC_PSUS_MOTION_ZERO_DIVISION;
        icu2 = 1.0 / cu2;
        u2d = dd0 * icu2;
        u2dd = (ddd0 + sin(u2) * u2d * u2d) * icu2;
        irho2 = 1.0 / rho2;
        num = z * yd - y * zd;
        qva[d->ju1[i]] = atan2(-y, z);
        qva[nv + d->ju1[i]] = -num * irho2;
        qva[2 * nv + d->ju1[i]] =
            (y * ddd2 - z * ddd1) * irho2 + num * 2.0 * (y * yd + z * zd) * irho2 * irho2;
        qva[d->ju2[i]] = u2;
        qva[nv + d->ju2[i]] = u2d;
        qva[2 * nv + d->ju2[i]] = u2dd;
        /* U-joint rows of V in factored form: n of u1, n of u2, g = r + ell */
        for (k = 0; k < 3; k++) {
            uf[k] = (y * M[6 + k] - z * M[3 + k]) * irho2;
            uf[3 + k] = M[k] * icu2;
            uf[6 + k] = r[k] + e[k];
        }
    }
    out[0] = i00;
    out[1] = i01;
    out[2] = i02;
    out[3] = i11;
    out[4] = i12;
    out[5] = i21;
    out[6] = i22;
    for (k = 0; k < 3 * nv; k++)
        if (!psus_finite(qva[k]))
            return PMC_PSUS_MOTION_NOT_FINITE_RESULT;
    for (k = 0; k < 46; k++)
        if (!psus_finite(out[k]))
            return PMC_PSUS_MOTION_NOT_FINITE_RESULT;
    return PMC_PSUS_OK;
}

/* f_k = tau_k + W_k . (E^-T tau_p + P) + N_k . u_k, P = sum_i N_i x g_i,
 * N_i = t1 n1 + t2 n2 (t: the U-joint torques of leg i) */
PMC_PSUS_API void pmc_psus_project(const pmc_psus_dyn *d, const double *tau, double *out)
{
    const double tp0 = tau[d->jp[0]], tp1 = tau[d->jp[1]], tp2 = tau[d->jp[2]];
    double P[3], cu[3];
    int i;
    P[0] = out[0] * tp0;
    P[1] = out[1] * tp0 + out[3] * tp1 + out[5] * tp2;
    P[2] = out[2] * tp0 + out[4] * tp1 + out[6] * tp2;
    for (i = 0; i < 3; i++) {
        const double *uf = out + 19 + 9 * i;
        const double t1 = tau[d->ju1[i]], t2 = tau[d->ju2[i]];
        const double N[3] = {t1 * uf[0] + t2 * uf[3], t1 * uf[1] + t2 * uf[4],
                             t1 * uf[2] + t2 * uf[5]};
        double h[3];
        psus_cross(N, uf + 6, h);
        P[0] += h[0];
        P[1] += h[1];
        P[2] += h[2];
        cu[i] = psus_dot(N, d->g.u[i]);
    }
    for (i = 0; i < 3; i++)
        out[46 + i] = tau[d->js[i]] + psus_dot(out + 10 + 3 * i, P) + cu[i];
}
#endif
