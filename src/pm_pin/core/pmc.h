/*
 * pmc: closed-chain kinematics of a Pinocchio-style kinematic tree plus loop closures.
 *
 * Plain C99, no allocation: the caller owns the model's arrays (a pmc_model points into
 * them) and a scratch workspace (pmc_work_doubles() and pmc_work_ints() give its sizes).
 * Nothing here keeps state between calls: every result is a function of the arguments.
 * A workspace must not be shared by two threads at once.
 *
 * Conventions (those of Pinocchio):
 *   - joint 0 is the universe; joint i > 0 has parent[i] < i, and
 *     oMi[i] = oMi[parent[i]] * placement[i] * M_i(q);
 *   - a placement / SE3 is 12 doubles: the rotation, row-major (9), then the translation (3);
 *   - a twist or Jacobian row block is linear [m/s] (3) then angular [rad/s] (3);
 *   - quaternions in q are (x, y, z, w).
 * Units: SI (m, rad).
 */
#ifndef PMC_H
#define PMC_H

#include <stddef.h>

#if defined(_WIN32)
#define PMC_API __declspec(dllexport)
#else
#define PMC_API __attribute__((visibility("default")))
#endif

/* Joint kinds. nq / nv per kind in brackets. */
enum pmc_joint_kind {
    PMC_JOINT_UNIVERSE = 0,     /* joint 0 only                                  [0/0] */
    PMC_JOINT_REVOLUTE = 1,     /* about axis (unit)                             [1/1] */
    PMC_JOINT_REVOLUTE_UNB = 2, /* about axis, q = (cos, sin)                    [2/1] */
    PMC_JOINT_PRISMATIC = 3,    /* along axis (unit)                             [1/1] */
    PMC_JOINT_SPHERICAL = 4,    /* quaternion (x, y, z, w)                       [4/3] */
    PMC_JOINT_SPHERICAL_ZYX = 5,/* R = Rz(q0) Ry(q1) Rx(q2)                      [3/3] */
    PMC_JOINT_FREEFLYER = 6,    /* translation (3) then quaternion (4)           [7/6] */
    PMC_JOINT_TRANSLATION = 7,  /* translation (3)                               [3/3] */
    PMC_JOINT_UNIVERSAL = 8     /* R = R(axis, q0) R(axis2, q1)                  [2/2] */
};

/* Closure kinds (rows). */
enum pmc_closure_kind {
    PMC_CLOSURE_POINT = 3, /* p_a - p_b, world frame [m]                                */
    PMC_CLOSURE_FRAME = 6  /* log6(oMa^-1 oMb): linear [m] then angular [rad]           */
};

/* Task kinds of the IK. */
enum pmc_task_kind {
    PMC_TASK_POSITION = 1, /* p_f - p*, world frame [m]                   (3 rows)  */
    PMC_TASK_ROTATION = 2, /* log3(R*^T R_f) [rad]                        (3 rows)  */
    PMC_TASK_POSE = 3      /* position rows, then rotation rows           (6 rows)  */
};

/* Frame references of pmc_frame_jacobian. */
enum pmc_reference { PMC_WORLD = 0, PMC_LOCAL = 1, PMC_LOCAL_WORLD_ALIGNED = 2 };

/* Status codes of the solvers. */
enum pmc_status {
    PMC_OK = 0,
    PMC_NO_CONVERGENCE = 1, /* iteration cap or damping exhausted                    */
    PMC_MODE_CHANGE = 2,    /* converged, but only into another working mode         */
    PMC_BAD_INPUT = 3,      /* a target or guess not finite, a rotation that is not  */
    PMC_BAD_MODEL = 4,      /* pmc_check refused the model                           */
    PMC_TRACK_SINGULAR = 5  /* FK without an assembly sign: the tracked actuated path */
                            /* meets a singularity (pmc_report: track_t, track_why)   */
};

/* Why a tracked FK path was refused (pmc_report.track_why). */
enum pmc_track_why {
    PMC_TRACK_RANK = 1,  /* the velocity map cannot be solved (not finite)            */
    PMC_TRACK_STEPS = 2  /* the steps shrink below PMC_TRACK_MIN_STEP of the path     */
};

/* Model-check codes (pmc_check). */
enum pmc_model_error {
    PMC_MODEL_OK = 0,
    PMC_MODEL_BAD_SIZE = 1,   /* a count out of range                              */
    PMC_MODEL_BAD_PARENT = 2, /* parent[i] >= i                                    */
    PMC_MODEL_BAD_KIND = 3,   /* unknown joint kind                                */
    PMC_MODEL_BAD_INDEX = 4,  /* idx_q / idx_v not contiguous per kind             */
    PMC_MODEL_BAD_CLOSURE = 5,/* closure kind or joint out of range                */
    PMC_MODEL_BAD_ROWS = 6,   /* solver rows out of range                          */
    PMC_MODEL_BAD_ACTUATED = 7,/* actuated joint not one-DOF, or indices off       */
    PMC_MODEL_BAD_BLOCKS = 8  /* a block plan that is not one (pmc_blocks_check)   */
};

/* A block-triangular ordering of a solver's square system A (rows: the solver rows then
 * the task rows; columns: the free velocities, as the solver orders them), found once
 * from the chain's structure (pm_pin.core.blocks): A[row[i]][col[j]] is structurally zero
 * where j lies in a later block than i, so det A = sign * prod det(diagonal blocks) and a
 * step solves block by block. The solvers check it at each factorisation (an entry off
 * the block-lower part that is not zero: the dense path runs). */
typedef struct pmc_blocks {
    int task_joint;         /* IK: the task's joint it was found for; FK: -1           */
    int task_kind;          /* IK: its enum pmc_task_kind; FK: 0                       */
    int n;                  /* size of the square system                               */
    int nblocks;
    int sign;               /* sign of the two permutations: +1 or -1                  */
    const int *row;         /* [n] row of A at position i                              */
    const int *col;         /* [n] column of A at position j                           */
    const int *start;       /* [nblocks + 1]: block k is positions start[k]..start[k+1]-1 */
} pmc_blocks;

/* The model: a tree, its closures and its actuated joints (arrays owned by the caller). */
typedef struct pmc_model {
    int njoints;            /* joints, universe included                          */
    int nq, nv;             /* configuration / velocity sizes                      */
    const int *parent;      /* [njoints], parent[0] = -1                           */
    const int *kind;        /* [njoints], enum pmc_joint_kind                      */
    const int *idx_q;       /* [njoints]                                           */
    const int *idx_v;       /* [njoints]                                           */
    const double *placement;/* [njoints * 12], joint placement in the parent       */
    const double *axis;     /* [njoints * 6]: axis (3), second axis (3, universal) */
    int nclosures;
    const int *closure_kind;     /* [nclosures], enum pmc_closure_kind             */
    const int *closure_joint;    /* [nclosures * 2]: joints of frames a and b      */
    const double *closure_frame; /* [nclosures * 24]: placements of a and b        */
    int nrows;              /* closure rows: the sum of closure_kind                */
    int nsolver_rows;       /* rows the Newton steps use (independent rows)         */
    const int *solver_rows; /* [nsolver_rows], increasing, < nrows                  */
    int nactuated;
    const int *actuated_joint;  /* [nactuated]: joint ids, one DOF each            */
    int npassive;
    const int *passive_v;   /* [npassive]: velocity indices not actuated, increasing */
    const pmc_blocks *ik_blocks; /* NULL, or the IK system's block plan (for its task) */
    const pmc_blocks *fk_blocks; /* NULL, or the FK (passive) system's block plan       */
} pmc_model;

/* A task of the IK: frame f (on `joint`, at `frame` in it) at a target. */
typedef struct pmc_task {
    int kind;               /* enum pmc_task_kind                                  */
    int joint;
    double frame[12];       /* placement of f in its joint                         */
    double position[3];     /* target position [m] (world)                         */
    double rotation[9];     /* target rotation, row-major                          */
} pmc_task;

/* Solver settings, and what a solve reports. */
typedef struct pmc_options {
    double tol;             /* |[c; e]| at convergence (Euclidean, every row)      */
    int max_iter;           /* Newton steps per solve                              */
    int keep_mode;          /* refuse a solution in another working mode           */
    double rotation_tol;    /* IK: refuse (PMC_BAD_INPUT) a target rotation with   */
                            /* |R^T R - I| > this on an entry, or det R <= 0;      */
                            /* <= 0: not checked                                    */
    int guess_mode;         /* IK with keep_mode: 0, or the working mode (+1 / -1)   */
                            /* the caller knows the guess to have (the rep->mode of  */
                            /* the solve it came from), taken instead of computed:   */
                            /* a guess that already solves the task then costs no    */
                            /* Jacobian. The same q and report as with 0 when true.  */
} pmc_options;

typedef struct pmc_report {
    int status;             /* enum pmc_status                                      */
    int iterations;         /* steps of the last solve (0 for PMC_MODE_CHANGE)      */
    double residual;        /* |[c; e]| at the returned q (or the last iterate)     */
    int mode;               /* sign of the working-mode determinant at q (0: none)  */
    int mode_guess;         /* that sign at the guess (0: none, or not square)      */
    int track_why;          /* PMC_TRACK_SINGULAR: enum pmc_track_why               */
    double track_t;         /* PMC_TRACK_SINGULAR: fraction of the path tracked     */
} pmc_report;

PMC_API int pmc_abi_version(void);
PMC_API size_t pmc_sizeof_model(void);
PMC_API int pmc_check(const pmc_model *m);
PMC_API size_t pmc_work_doubles(const pmc_model *m);
PMC_API size_t pmc_work_ints(const pmc_model *m);

/* Tree kinematics. oMi: [njoints * 12]. Jw: world-frame joint Jacobian, 6 x nv, row-major:
 * column k is the twist at the world origin (linear, angular) of a unit velocity k. */
PMC_API void pmc_forward(const pmc_model *m, const double *q, double *oMi);
PMC_API void pmc_joint_jacobians(const pmc_model *m, const double *q, const double *oMi,
                                 double *Jw);
/* oMf of a frame at `frame` on `joint` (12 doubles). */
PMC_API void pmc_frame_placement(const double *oMi, int joint, const double *frame,
                                 double *oMf);
/* Frame Jacobian (6 x nv, row-major) in a reference (enum pmc_reference). */
PMC_API void pmc_frame_jacobian(const pmc_model *m, const double *oMi, const double *Jw,
                                int joint, const double *frame, int reference, double *J);

/* Closure residual c (nrows) and its Jacobian G = dc/dq (nrows x nv, row-major; NULL:
 * none); work: pmc_work_doubles(m) doubles. */
PMC_API void pmc_residual(const pmc_model *m, const double *q, double *work, double *c,
                          double *G);
/* q (+) v, Pinocchio's integrate (nq out). */
PMC_API void pmc_integrate(const pmc_model *m, const double *q, const double *v, double *out);
/* q1 (-) q0, Pinocchio's difference (nv out): the v with q0 (+) v = q1. */
PMC_API void pmc_difference(const pmc_model *m, const double *q0, const double *q1, double *v);

/* Closed-loop FK: actuated values qa -> q (nq) from a guess, in the guess's assembly mode.
 * Where the chain has no assembly sign at the guess (the passive system is not square,
 * or singular there: idle DOF) and keep_mode is set, the mode is the guess's branch
 * continued: the straight actuated path from the guess's values to qa is tracked
 * (predictor v_p = -G_p^+ G_a dqa, Newton corrector) and refused (PMC_TRACK_SINGULAR,
 * q = the last point tracked) where it meets a singularity. */
PMC_API int pmc_fk(const pmc_model *m, const double *qa, const double *guess,
                   const pmc_options *opt, double *work, int *iwork, double *q,
                   pmc_report *rep);
/* Closed-loop IK: a frame's target -> q (nq) from a guess, in the guess's working mode. */
PMC_API int pmc_ik(const pmc_model *m, const pmc_task *task, const double *guess,
                   const pmc_options *opt, double *work, int *iwork, double *q,
                   pmc_report *rep);
/* Batches of n. guess_stride: 0 (one guess for all) or nq (one each); path != 0: each
 * sample after the first converged one starts from the last solution found. reps: [n].
 * Returns the number of samples that did not converge. */
PMC_API int pmc_fk_batch(const pmc_model *m, int n, const double *qa, const double *guess,
                         int guess_stride, int path, const pmc_options *opt, double *work,
                         int *iwork, double *q, pmc_report *reps);
/* tasks: [n]; each task's kind, joint and frame as in pmc_ik. */
PMC_API int pmc_ik_batch(const pmc_model *m, int n, const pmc_task *tasks, const double *guess,
                         int guess_stride, int path, const pmc_options *opt, double *work,
                         int *iwork, double *q, pmc_report *reps);

/* IK of a grid of nrow x ncol targets (tasks[i * ncol + j]) by Newton alone (no
 * continuation, no working-mode check; opt's tol and max_iter), walked row by row,
 * boustrophedon (even rows by increasing j): each point from the previous point of its row
 * where that converged, else from the point of row i - 1 where that did, else from the
 * nearest converged point of rows i - 3 .. i (squared grid distance, the first found by
 * rows then columns), else from home (nq). reps[k].status: PMC_OK, PMC_NO_CONVERGENCE
 * or PMC_BAD_INPUT (not finite). Returns the number of points not converged. */
PMC_API int pmc_ik_grid(const pmc_model *m, int nrow, int ncol, const pmc_task *tasks,
                        const double *home, const pmc_options *opt, double *work, int *iwork,
                        double *q, pmc_report *reps);

/* The systems of n configurations q (n x nq) in one call: G (n x nrows x nv; NULL: not
 * returned) and A = [G[rows]; J[twist]] (n x (nsel + ntwist) x nv), J the Jacobian (6 x nv)
 * of the frame at `frame` on `joint` in PMC_LOCAL_WORLD_ALIGNED (pmc_frame_jacobian).
 * A q not finite gives NaN rows. work: pmc_work_doubles(m). Returns the number of q not
 * finite, or -1 for a bad model, joint, row or twist index (nothing written). */
PMC_API int pmc_system_batch(const pmc_model *m, int n, const double *q, int joint,
                             const double *frame, int nsel, const int *rows, int ntwist,
                             const int *twist, double *work, double *A, double *G);
/* Beside the condition numbers of n square systems A (n x k x k): sign det A (s1[n]), the
 * block P = A[prow][:, pcol] (n x np x np) and sign det P (s2[n]), and X = (A^-1 E)[xrow]
 * (n x nx x ne), E the identity's columns ecol (ne). Signs by LU with partial pivoting,
 * 0 where a pivot is exactly zero (X is then NaN). work: k * k + k doubles, iwork: 2 k.
 * Returns the number of A exactly singular. */
PMC_API int pmc_square_measures(int n, int k, const double *A, int np, const int *prow,
                                const int *pcol, int nx, const int *xrow, int ne,
                                const int *ecol, double *work, int *iwork, int *s1,
                                double *P, int *s2, double *X);

/* The block-triangular step (pmc_blocks.c). pmc_blocks_factor: F (n x n) = the system A
 * permuted, each diagonal block LU-factored with partial pivoting inside it; *sign: the
 * sign of det A. A's entry (i, j) is G[rows[i] * ldg + cols[j]] (rows / cols NULL: i / j;
 * the solver passes its Jacobian, solver rows and free velocities). Returns 0, or 1 (F
 * unusable: run the dense LU) when an entry above the diagonal blocks is not zero, an
 * entry is not finite, or a pivot is not above rtol * max|A_ij|. cidx: n ints of scratch.
 * pmc_blocks_solve: x (n, in A's column order) with A x = b (n, in A's row order); tmp:
 * n doubles. */
PMC_API int pmc_blocks_factor(const pmc_blocks *b, const double *G, int ldg, const int *rows,
                              const int *cols, double *F, int *piv, int *sign, double rtol,
                              int *cidx);
PMC_API void pmc_blocks_solve(const pmc_blocks *b, const double *F, const int *piv,
                              const double *rhs, double *x, double *tmp);
/* The singular values of n matrices (n x r x c, row-major), descending, min(r, c) each,
 * by one-sided Jacobi (relative accuracy; see pmc_grid.c). work: r * c doubles. Returns
 * the number of matrices whose sweeps did not converge. */
PMC_API int pmc_singular_values(int n, int r, int c, const double *A, double *work,
                                double *sv);

#endif /* PMC_H */
