/*
 * pmc_psus: the closed-form kinematics of the 3-PSU/S mechanism of Li, Yu and Liu.
 *
 * Plain C99, no allocation, no state between calls: the geometry is a struct the caller
 * fills (pm_pin.core.psus from Python; a generated constants header for LinuxCNC, see
 * pm_pin.core.psus.write_constants_header), so one build serves every parameter set.
 *
 * Notation (world frame): r_i = R a_i the platform anchor seen from the centre O1,
 * c_i = O1 - B_i, u_i the unit direction of rail i from B_i, s_i the slider travel
 * along it, w_i = C_i - O1 = s_i u_i - c_i, l_i = A_i - C_i = r_i - w_i the rod,
 * |l_i| = L_i, K the matrix of rows w_i x r_i (D ds = K omega, D = diag(l_i . u_i)).
 * Units: whatever the struct is in ([m] from Python, [mm] in LinuxCNC), angles [rad]
 * (the *_deg functions: [deg]); rotations are 9 doubles, row-major.
 *
 * Define PMC_PSUS_STATIC before including to make every function static (a LinuxCNC
 * component compiles this file into itself), PMC_PSUS_SERVO_ONLY to leave out the batch
 * inverse kinematics and the inverse dynamics' kinematics, PMC_PSUS_NO_MATH_H where the
 * caller has included its own math header (rtapi_math.h).
 */
#ifndef PMC_PSUS_H
#define PMC_PSUS_H

#include <stddef.h>

#if defined(PMC_PSUS_STATIC) && defined(__GNUC__)
#define PMC_PSUS_API static __attribute__((unused))
#elif defined(PMC_PSUS_STATIC)
#define PMC_PSUS_API static
#elif defined(_WIN32)
#define PMC_PSUS_API __declspec(dllexport)
#else
#define PMC_PSUS_API __attribute__((visibility("default")))
#endif

/* Codes (negative, as LinuxCNC expects; 0 is success). */
#define PMC_PSUS_OK 0
#define PMC_PSUS_IK_NOT_FINITE (-1)
#define PMC_PSUS_IK_ROD_TOO_SHORT (-2)
#define PMC_PSUS_IK_BEFORE_RAIL_START (-3)
#define PMC_PSUS_IK_BEYOND_RAIL_END (-4)
#define PMC_PSUS_FK_JOINT_OUT_OF_RANGE (-11) /* a travel off its rail, or not finite     */
#define PMC_PSUS_FK_SINGULAR (-12)           /* det K = 0 on the way                      */
#define PMC_PSUS_FK_NO_CONVERGENCE (-13)     /* the iteration cap                         */
#define PMC_PSUS_FK_OTHER_MODE (-14)         /* converged outside the working mode        */
#define PMC_PSUS_GUESS_NOT_ROTATION (-21)    /* max |G^T G - I| > rot_tol or det G <= 0   */
#define PMC_PSUS_GUESS_UNREACHABLE (-22)     /* the guess has no travels of its own       */
#define PMC_PSUS_FK_UNCERTIFIED (-23)        /* Newton's pose is not proved the           */
                                             /* continuation's end: the caller tracks     */

/* Causes of a failed continuation certificate (pmc_psus_certify). */
#define PMC_PSUS_CERT_OK 0
#define PMC_PSUS_CERT_UNIQUE 1 /* no contraction ball: uniqueness not proved             */
#define PMC_PSUS_CERT_BRANCH 2 /* a leg could reach its type I singularity in the ball   */
#define PMC_PSUS_CERT_KAPPA 3  /* kappa_II could pass the limit in the ball              */

/* Batch inverse kinematics: where a pass stopped (pmc_psus_ik_batch). */
#define PMC_PSUS_BATCH_DONE 0
#define PMC_PSUS_BATCH_CHECK 1       /* the rotation pre-check cannot vouch for the pose */
#define PMC_PSUS_BATCH_NOT_FINITE 2  /* an entry is NaN or infinite (without the check)  */
#define PMC_PSUS_BATCH_UNREACHABLE 3 /* an invalid pose, without a mask                  */

/* The inverse dynamics' kinematics (pmc_psus_motion): why the caller must decide. */
#define PMC_PSUS_MOTION_NOT_ROTATION 1
#define PMC_PSUS_MOTION_NOT_FINITE 2
#define PMC_PSUS_MOTION_LEG 3          /* unreachable, off a rail, or kappa_I too large   */
#define PMC_PSUS_MOTION_DET 4          /* det K zero or not finite                        */
#define PMC_PSUS_MOTION_KAPPA 5        /* kappa_II = cond(K) above kmax                   */
#define PMC_PSUS_MOTION_GIMBAL 6       /* beta = +-90 deg, the X-Y-Z angles' gimbal lock  */
#define PMC_PSUS_MOTION_ZERO_DIVISION 7
#define PMC_PSUS_MOTION_NOT_FINITE_RESULT 8

/* The geometry of one parameter set (as built: per leg anchors, rails and rods). */
typedef struct pmc_psus {
    double a[3][3];      /* platform anchors a_i in the platform frame [m]             */
    double c[3][3];      /* c_i = O1 - B_i [m]                                          */
    double u[3][3];      /* unit rail directions u_i                                    */
    double L[3];         /* rod lengths L_i [m]                                         */
    double rail[3];      /* rail lengths |B_i D_i| [m]                                  */
    double branch[3];    /* IK branch of the working mode per leg, -1 or +1             */
    double zero[3];      /* slider zero offsets z_i [m]: joint q_i = s_i - z_i (deg API) */
    double ik_slack;     /* slack at the rail ends of the IK [m]                        */
    double travel_slack; /* slack at the rail ends of the travels FK accepts [m]       */
    double rot_tol;      /* rotation check: max |R^T R - I| <= rot_tol, det R > 0      */
    double fk_tol;       /* the deg FK's rod-length residual tolerance [m]             */
    int fk_max_iter;     /* the deg FK's Newton iteration cap                          */
    int home_det_sign;   /* sign of det K at home in the working mode                  */
} pmc_psus;

/* One Newton solve (pmc_psus_newton): the pose and what the continuation needs. */
typedef struct pmc_psus_newton_out {
    double R[9];      /* the pose (written on success only)                             */
    double K[9];      /* K at the pose, rows w_i x r_i [m^2]                            */
    double det;       /* det K at the pose [m^6]                                        */
    double lu[3];     /* l_i . u_i at the pose [m] (> 0: branch -1)                     */
    double f2;        /* |K|_F^2 at the pose [m^4]                                      */
    double det0;      /* det K at the guess                                             */
    double lu0[3];    /* l_i . u_i at the guess                                         */
    double residual;  /* the last iterate's max |f_i| [m]                               */
    int iterations;   /* Newton updates applied                                         */
    int same;         /* pose and guess share det K's sign (or det0 = 0) and branches   */
} pmc_psus_newton_out;

/* A configuration (pose and travels, closing or not) as the certificate needs it. */
typedef struct pmc_psus_config {
    double s[3];   /* travels [m]                                                     */
    double R[9];   /* pose                                                            */
    double K[9];   /* rows w_i x r_i [m^2]                                            */
    double adj[9]; /* columns of det K * K^-1: adj[3 j + k] = (K_(j+1) x K_(j+2))_k  */
    double det;    /* det K [m^6]                                                     */
    double lu[3];  /* l_i . u_i [m]                                                   */
    double wn[3];  /* |w_i| [m]                                                       */
    double sig1;   /* largest singular value of K, a hair up [m^2]                    */
    double sig3;   /* smallest, a hair down (0 where det K = 0) [m^2]                 */
} pmc_psus_config;

/* The one-motion inverse dynamics' kinematics: geometry plus the model's layout. */
typedef struct pmc_psus_dyn {
    pmc_psus g;
    double QL[3][3][3]; /* per leg, column c of Q_i / L_i (Q_i: U-joint frame at home) */
    double offset[3];   /* travel at each slider joint's zero [m]                      */
    double kmax;        /* condition numbers above this are refused                    */
    int nv;             /* coordinates of the Pinocchio model                          */
    int js[3], jp[3], ju1[3], ju2[3]; /* slider, platform, U-joint coordinates          */
} pmc_psus_dyn;

/* The sources' hash the build was given (PMC_PSUS_SOURCE_HASH, "" if none). */
PMC_PSUS_API const char *pmc_psus_source_hash(void);

/* Sizes, for the bindings to check their struct layouts against. */
PMC_PSUS_API int pmc_psus_sizes(int *sizes, int n);

/* Inverse kinematics of one pose: travels s [m] on the geometry's branches. Returns 0 or
 * an IK code with *leg (0..2) the first leg that cannot reach (s written on success). */
PMC_PSUS_API int pmc_psus_ik(const pmc_psus *g, const double R[9], double s[3], int *leg);

/* Newton's method on SO(3) from R0 for the closures f_i = (k_i - w_i . R a_i) / L_i,
 * k_i = (|a_i|^2 + |w_i|^2 - L_i^2) / 2: K d = -L f, R <- exp([d]x) R, steps over 1 rad
 * damped, converged when max |f_i| <= tol. first (or NULL): the first step [rad] to take
 * instead of Newton's (the tangent's prediction of a continuation). The pose is made a
 * rotation again (to 1e-14) before it is returned. 0, or FK_JOINT_OUT_OF_RANGE,
 * FK_SINGULAR, FK_NO_CONVERGENCE. */
PMC_PSUS_API int pmc_psus_newton(const pmc_psus *g, const double s[3], const double R0[9],
                                 const double *first, double tol, int max_iter,
                                 pmc_psus_newton_out *out);

/* The configuration (R, s), closing or not. */
PMC_PSUS_API void pmc_psus_config_at(const pmc_psus *g, const double s[3], const double R[9],
                                     pmc_psus_config *c);

/* The guess G with its own travels: per leg the IK root of G on the side of s_i. 0, or
 * GUESS_UNREACHABLE with *leg the leg and *why 1 (rod cannot meet its rail) or 2 (that
 * root lies off the rail). */
PMC_PSUS_API int pmc_psus_own_config(const pmc_psus *g, const double s[3], const double G[9],
                                     pmc_psus_config *c, int *leg, int *why);

/* Whether the pose theta [rad] from c->R that closes the legs at s is provably the end of
 * the continuation from c along the straight travel path, det K's sign and the branches
 * kept, kappa_II = cond(K) <= limit (no limit: limit = inf) all along: a CERT_* code. */
PMC_PSUS_API int pmc_psus_certify(const pmc_psus *g, const pmc_psus_config *c,
                                  const double s[3], double theta, double limit);

/* The angle [rad] between rotations A and B, from |A - B|_F = 2 sqrt(2) sin(angle / 2). */
PMC_PSUS_API double pmc_psus_angle(const double A[9], const double B[9]);

/* Forward kinematics by continuation, the fast path: Newton from the guess G, which is
 * checked to be a rotation; with keep_mode the pose is returned only where the
 * certificate proves it the continuation's end from G's own configuration (else
 * FK_UNCERTIFIED or GUESS_UNREACHABLE, and *leg, *why as pmc_psus_own_config). 0, or a
 * code; out holds the Newton result in every case but GUESS_NOT_ROTATION. */
PMC_PSUS_API int pmc_psus_fk(const pmc_psus *g, const double s[3], const double G[9],
                             double tol, int max_iter, double limit, int keep_mode,
                             pmc_psus_newton_out *out, int *leg, int *why);

/* LinuxCNC's kinematics: angles abc [deg] (R = Rx(A) Ry(B) Rz(C)) to joints q [mm]
 * (q_i = s_i - z_i), and joints to angles by Newton from the guess in abc (then once from
 * home), accepted only in the working mode (the branches, det K of the home sign); abc is
 * left untouched on failure and unwrapped to within 180 deg of the guess on success. */
PMC_PSUS_API int pmc_psus_ik_deg(const pmc_psus *g, const double abc[3], double q[3], int *leg);
PMC_PSUS_API int pmc_psus_fk_deg(const pmc_psus *g, const double q[3], double abc[3],
                                 int *iterations);

/* R = Rx(a) Ry(b) Rz(c), angles [rad]. */
PMC_PSUS_API void pmc_psus_rotation_xyz(double a, double b, double c, double R[9]);
/* Newton from R (the guess in, the pose out on success only) with the geometry's fk_tol
 * and fk_max_iter, accepted only in the working mode: pmc_psus_fk_deg without the retry. */
PMC_PSUS_API int pmc_psus_fk_working_mode(const pmc_psus *g, const double s[3], double R[9],
                                          int *iterations);

#ifndef PMC_PSUS_SERVO_ONLY
/* Forward kinematics of n poses (pmc_psus_fk each): s (n, 3), G (n, 9) in, R (n, 9) and
 * code (n,) out (R is Newton's pose, or the guess where Newton failed). */
PMC_PSUS_API void pmc_psus_fk_batch(const pmc_psus *g, ptrdiff_t n, const double *s,
                                    const double *G, double tol, int max_iter, double limit,
                                    int keep_mode, double *R, int *code);

/* Batch inverse kinematics of poses start..stop-1 of R (n, 9) with branches b, in one
 * pass: with check a rotation pre-check per pose (a sufficient test of the check of
 * pmc_psus_ik's callers: columns a, b, c with |a|^2 - 1, |b|^2 - 1, a . b and c - a x b
 * summing to at most rot_tol / 8), then the discriminant, the square root and the rail
 * range (ik_slack). Valid poses get s (and ok 1); with a mask (ok != NULL) an invalid one
 * gets NaN and ok 0. Returns the pose the pass stopped at (stop when done) with *code a
 * BATCH_* value; the output of the poses before it is written. */
PMC_PSUS_API ptrdiff_t pmc_psus_ik_batch(const pmc_psus *g, const double b[3], ptrdiff_t start,
                                         ptrdiff_t stop, const double *R, int check,
                                         double *s, unsigned char *ok, int *code);

/* The kinematics of one motion for the inverse dynamics: in = R (9), omega (3), omega_dot
 * (3); qva = q, v, a (3 nv) for rnea; out (49): E^-1 entries 00 01 02 11 12 21 22, sdot
 * (3), W_k = J^-1 e_k (3 x 3), per leg the U-joint factors (n of u1, n of u2, g = r + l),
 * then room for pmc_psus_project's forces. 0, or a MOTION_* code. */
PMC_PSUS_API int pmc_psus_motion(const pmc_psus_dyn *d, const double *in, double *qva,
                                 double *out);

/* f = V^T tau for the motion pmc_psus_motion last wrote into out: the slider forces [N]
 * in out[46..48]. */
PMC_PSUS_API void pmc_psus_project(const pmc_psus_dyn *d, const double *tau, double *out);
#endif

#endif
