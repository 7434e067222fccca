/* pmc: tree kinematics, joint and frame Jacobians, closure residuals and their Jacobians.
 * C99, no allocation, no state. Conventions in pmc.h. */
#include "pmc.h"
#include "pmc_internal.h"

#include <math.h>
#include <string.h>

#define PMC_PI 3.14159265358979323846

int pmc_abi_version(void) { return 4; }

size_t pmc_sizeof_model(void) { return sizeof(pmc_model); }

size_t pmc_work_doubles(const pmc_model *m) { return pmc_layout_of(m).doubles; }

size_t pmc_work_ints(const pmc_model *m) { return pmc_layout_of(m).ints; }

int pmc_kind_nq(int kind)
{
    switch (kind) {
    case PMC_JOINT_REVOLUTE:
    case PMC_JOINT_PRISMATIC:
        return 1;
    case PMC_JOINT_REVOLUTE_UNB:
    case PMC_JOINT_UNIVERSAL:
        return 2;
    case PMC_JOINT_SPHERICAL:
        return 4;
    case PMC_JOINT_SPHERICAL_ZYX:
    case PMC_JOINT_TRANSLATION:
        return 3;
    case PMC_JOINT_FREEFLYER:
        return 7;
    default:
        return 0;
    }
}

int pmc_kind_nv(int kind)
{
    switch (kind) {
    case PMC_JOINT_REVOLUTE:
    case PMC_JOINT_REVOLUTE_UNB:
    case PMC_JOINT_PRISMATIC:
        return 1;
    case PMC_JOINT_UNIVERSAL:
        return 2;
    case PMC_JOINT_SPHERICAL:
    case PMC_JOINT_SPHERICAL_ZYX:
    case PMC_JOINT_TRANSLATION:
        return 3;
    case PMC_JOINT_FREEFLYER:
        return 6;
    default:
        return 0;
    }
}

int pmc_check(const pmc_model *m)
{
    if (m->njoints < 1 || m->nq < 0 || m->nv < 0 || m->nclosures < 0 || m->nactuated < 0 ||
        m->npassive < 0 || m->nsolver_rows < 0 || m->nactuated + m->npassive != m->nv)
        return PMC_MODEL_BAD_SIZE;
    int q = 0, v = 0;
    for (int i = 1; i < m->njoints; ++i) {
        if (m->parent[i] < 0 || m->parent[i] >= i)
            return PMC_MODEL_BAD_PARENT;
        int k = m->kind[i];
        if (pmc_kind_nv(k) == 0)
            return PMC_MODEL_BAD_KIND;
        if (m->idx_q[i] != q || m->idx_v[i] != v)
            return PMC_MODEL_BAD_INDEX;
        q += pmc_kind_nq(k);
        v += pmc_kind_nv(k);
    }
    if (q != m->nq || v != m->nv)
        return PMC_MODEL_BAD_INDEX;
    int rows = 0;
    for (int c = 0; c < m->nclosures; ++c) {
        int k = m->closure_kind[c];
        if (k != PMC_CLOSURE_POINT && k != PMC_CLOSURE_FRAME)
            return PMC_MODEL_BAD_CLOSURE;
        for (int s = 0; s < 2; ++s) {
            int j = m->closure_joint[2 * c + s];
            if (j < 0 || j >= m->njoints)
                return PMC_MODEL_BAD_CLOSURE;
        }
        rows += k;
    }
    if (rows != m->nrows)
        return PMC_MODEL_BAD_ROWS;
    for (int r = 0; r < m->nsolver_rows; ++r)
        if (m->solver_rows[r] < 0 || m->solver_rows[r] >= m->nrows ||
            (r > 0 && m->solver_rows[r] <= m->solver_rows[r - 1]))
            return PMC_MODEL_BAD_ROWS;
    for (int a = 0; a < m->nactuated; ++a) {
        int j = m->actuated_joint[a];
        if (j < 1 || j >= m->njoints || pmc_kind_nv(m->kind[j]) != 1 ||
            m->kind[j] == PMC_JOINT_UNIVERSAL)
            return PMC_MODEL_BAD_ACTUATED;
    }
    for (int p = 0; p < m->npassive; ++p)
        if (m->passive_v[p] < 0 || m->passive_v[p] >= m->nv ||
            (p > 0 && m->passive_v[p] <= m->passive_v[p - 1]))
            return PMC_MODEL_BAD_ACTUATED;
    if (pmc_blocks_check(m, m->ik_blocks, 0) || pmc_blocks_check(m, m->fk_blocks, 1))
        return PMC_MODEL_BAD_BLOCKS;
    return PMC_MODEL_OK;
}

/* ------------------------------------------------------------------ SE3 and SO3 */
void pmc_se3_mul(const double *A, const double *B, double *C)
{
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j)
            C[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
        C[9 + i] = A[9 + i] + A[3 * i] * B[9] + A[3 * i + 1] * B[10] + A[3 * i + 2] * B[11];
    }
}

void pmc_se3_inv_mul(const double *A, const double *B, double *C)
{
    double d[3] = {B[9] - A[9], B[10] - A[10], B[11] - A[11]};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j)
            C[3 * i + j] = A[i] * B[j] + A[3 + i] * B[3 + j] + A[6 + i] * B[6 + j];
        C[9 + i] = A[i] * d[0] + A[3 + i] * d[1] + A[6 + i] * d[2];
    }
}

/* R = c I + s [a]x + (1 - c) a a^T (Pinocchio's toRotationMatrix) */
static void axis_rotation(const double *a, double c, double s, double *R)
{
    double t = 1.0 - c;
    R[0] = c + t * a[0] * a[0];
    R[1] = t * a[0] * a[1] - s * a[2];
    R[2] = t * a[0] * a[2] + s * a[1];
    R[3] = t * a[1] * a[0] + s * a[2];
    R[4] = c + t * a[1] * a[1];
    R[5] = t * a[1] * a[2] - s * a[0];
    R[6] = t * a[2] * a[0] - s * a[1];
    R[7] = t * a[2] * a[1] + s * a[0];
    R[8] = c + t * a[2] * a[2];
}

/* rotation of the quaternion (x, y, z, w), Eigen's formula (no normalisation) */
static void quat_rotation(const double *qt, double *R)
{
    double x = qt[0], y = qt[1], z = qt[2], w = qt[3];
    double tx = 2 * x, ty = 2 * y, tz = 2 * z;
    double twx = tx * w, twy = ty * w, twz = tz * w;
    double txx = tx * x, txy = ty * x, txz = tz * x;
    double tyy = ty * y, tyz = tz * y, tzz = tz * z;
    R[0] = 1 - (tyy + tzz);
    R[1] = txy - twz;
    R[2] = txz + twy;
    R[3] = txy + twz;
    R[4] = 1 - (txx + tzz);
    R[5] = tyz - twx;
    R[6] = txz - twy;
    R[7] = tyz + twx;
    R[8] = 1 - (txx + tyy);
}

static void mat3_mul(const double *A, const double *B, double *C)
{
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            C[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
}

static void cross(const double *a, const double *b, double *c)
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* theta / (2 sin theta), and the coefficients of [w]x^2 below, near zero by series */
void pmc_log3(const double *R, double *w)
{
    double ax[3] = {R[7] - R[5], R[2] - R[6], R[3] - R[1]}; /* 2 sin(theta) n */
    double c = 0.5 * (R[0] + R[4] + R[8] - 1.0);
    double s = 0.5 * sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
    double th = atan2(s, c);
    if (c > -0.99) {
        double f = th < 1e-4 ? 0.5 * (1.0 + th * th / 6.0) : 0.5 * th / s;
        for (int i = 0; i < 3; ++i)
            w[i] = f * ax[i];
        return;
    }
    /* near pi: the axis from the symmetric part, nn^T (1 - c) = (R + R^T)/2 - c I */
    double B[9];
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            B[3 * i + j] = 0.5 * (R[3 * i + j] + R[3 * j + i]) - (i == j ? c : 0.0);
    int k = 0;
    if (B[4] > B[3 * k + k])
        k = 1;
    if (B[8] > B[3 * k + k])
        k = 2;
    double n[3], nk = sqrt(B[3 * k + k] * (1.0 - c));
    for (int i = 0; i < 3; ++i)
        n[i] = B[3 * i + k] / nk;
    double nn = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double sg = (n[0] * ax[0] + n[1] * ax[1] + n[2] * ax[2]) < 0.0 ? -1.0 : 1.0;
    for (int i = 0; i < 3; ++i)
        w[i] = sg * th * n[i] / nn;
}

/* (1 - (theta/2) cot(theta/2)) / theta^2 */
static double coef_inv_v(double th)
{
    double t2 = th * th;
    if (th < 1e-2)
        return 1.0 / 12.0 + t2 * (1.0 / 720.0 + t2 / 30240.0);
    return (1.0 - 0.5 * th * sin(th) / (1.0 - cos(th))) / t2;
}

static void hat(const double *w, double *W)
{
    W[0] = 0;
    W[1] = -w[2];
    W[2] = w[1];
    W[3] = w[2];
    W[4] = 0;
    W[5] = -w[0];
    W[6] = -w[1];
    W[7] = w[0];
    W[8] = 0;
}

void pmc_jlog3(const double *w, double *J)
{
    double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double b = coef_inv_v(th), W[9], W2[9];
    hat(w, W);
    mat3_mul(W, W, W2);
    for (int i = 0; i < 9; ++i)
        J[i] = 0.5 * W[i] + b * W2[i];
    J[0] += 1.0;
    J[4] += 1.0;
    J[8] += 1.0;
}

void pmc_exp3(const double *w, double *R)
{
    double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    if (th < 1e-300) {
        axis_rotation(w, 1.0, 0.0, R); /* identity: a = 0 */
        return;
    }
    double a[3] = {w[0] / th, w[1] / th, w[2] / th};
    axis_rotation(a, cos(th), sin(th), R);
}

void pmc_log6(const double *M, double *xi)
{
    double *w = xi + 3, W[9], W2[9];
    pmc_log3(M, w);
    double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double a = coef_inv_v(th);
    hat(w, W);
    mat3_mul(W, W, W2);
    for (int i = 0; i < 3; ++i) {
        double v = M[9 + i];
        for (int j = 0; j < 3; ++j)
            v += (-0.5 * W[3 * i + j] + a * W2[3 * i + j]) * M[9 + j];
        xi[i] = v;
    }
}

/* J = Jr^-1 of SE3 at xi = log6(M): [[A, -A Q A], [0, A]], A = Jr^-1(w), Q the coupling
 * block of the right Jacobian (Barfoot's Q evaluated at (-rho, -phi)). */
void pmc_jlog6(const double *M, const double *xi, double *J)
{
    (void)M;
    const double *rho = xi, *w = xi + 3;
    double th2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2], th = sqrt(th2);
    double a1, a2, a3;
    if (th < 2e-2) {
        a1 = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0;
        a2 = 1.0 / 24.0 - th2 / 720.0 + th2 * th2 / 40320.0;
        a3 = 1.0 / 120.0 - th2 / 2520.0 + th2 * th2 / 120960.0;
    } else {
        double s = sin(th), c = cos(th);
        a1 = (th - s) / (th2 * th);
        a2 = (th2 + 2.0 * c - 2.0) / (2.0 * th2 * th2);
        a3 = (2.0 * th - 3.0 * s + th * c) / (2.0 * th2 * th2 * th);
    }
    double P[9], Rh[9], PR[9], RP[9], PRP[9], PPR[9], RPP[9], PRPP[9], PPRP[9], Q[9];
    hat(w, P);
    hat(rho, Rh);
    mat3_mul(P, Rh, PR);
    mat3_mul(Rh, P, RP);
    mat3_mul(PR, P, PRP);
    mat3_mul(P, PR, PPR);
    mat3_mul(RP, P, RPP);
    mat3_mul(PRP, P, PRPP);
    mat3_mul(P, PRP, PPRP);
    for (int i = 0; i < 9; ++i)
        Q[i] = -0.5 * Rh[i] + a1 * (PR[i] + RP[i] - PRP[i]) -
               a2 * (PPR[i] + RPP[i] - 3.0 * PRP[i]) + a3 * (PRPP[i] + PPRP[i]);
    double A[9], AQ[9], AQA[9];
    pmc_jlog3(w, A);
    mat3_mul(A, Q, AQ);
    mat3_mul(AQ, A, AQA);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            J[6 * i + j] = A[3 * i + j];
            J[6 * i + 3 + j] = -AQA[3 * i + j];
            J[6 * (i + 3) + j] = 0.0;
            J[6 * (i + 3) + 3 + j] = A[3 * i + j];
        }
}

/* ------------------------------------------------------------------- joints */
/* M = M_i(q): the joint's own motion */
static void joint_motion(int kind, const double *axis, const double *q, double *M)
{
    memset(M, 0, 12 * sizeof(double));
    M[0] = M[4] = M[8] = 1.0;
    switch (kind) {
    case PMC_JOINT_REVOLUTE:
        axis_rotation(axis, cos(q[0]), sin(q[0]), M);
        break;
    case PMC_JOINT_REVOLUTE_UNB:
        axis_rotation(axis, q[0], q[1], M);
        break;
    case PMC_JOINT_PRISMATIC:
        for (int i = 0; i < 3; ++i)
            M[9 + i] = axis[i] * q[0];
        break;
    case PMC_JOINT_SPHERICAL:
        quat_rotation(q, M);
        break;
    case PMC_JOINT_SPHERICAL_ZYX: {
        static const double ez[3] = {0, 0, 1}, ey[3] = {0, 1, 0}, ex[3] = {1, 0, 0};
        double Rz[9], Ry[9], Rx[9], T[9];
        axis_rotation(ez, cos(q[0]), sin(q[0]), Rz);
        axis_rotation(ey, cos(q[1]), sin(q[1]), Ry);
        axis_rotation(ex, cos(q[2]), sin(q[2]), Rx);
        mat3_mul(Rz, Ry, T);
        mat3_mul(T, Rx, M);
        break;
    }
    case PMC_JOINT_FREEFLYER:
        quat_rotation(q + 3, M);
        M[9] = q[0];
        M[10] = q[1];
        M[11] = q[2];
        break;
    case PMC_JOINT_TRANSLATION:
        M[9] = q[0];
        M[10] = q[1];
        M[11] = q[2];
        break;
    case PMC_JOINT_UNIVERSAL: {
        double R1[9], R2[9];
        axis_rotation(axis, cos(q[0]), sin(q[0]), R1);
        axis_rotation(axis + 3, cos(q[1]), sin(q[1]), R2);
        mat3_mul(R1, R2, M);
        break;
    }
    default:
        break;
    }
}

/* Motion subspace in the joint frame: column k (linear S[k*6..+2], angular S[k*6+3..+5]). */
static void joint_subspace(int kind, const double *axis, const double *q, double *S)
{
    int nv = pmc_kind_nv(kind);
    memset(S, 0, (size_t)nv * 6 * sizeof(double));
    switch (kind) {
    case PMC_JOINT_REVOLUTE:
    case PMC_JOINT_REVOLUTE_UNB:
        S[3] = axis[0];
        S[4] = axis[1];
        S[5] = axis[2];
        break;
    case PMC_JOINT_PRISMATIC:
        S[0] = axis[0];
        S[1] = axis[1];
        S[2] = axis[2];
        break;
    case PMC_JOINT_SPHERICAL:
        for (int k = 0; k < 3; ++k)
            S[6 * k + 3 + k] = 1.0;
        break;
    case PMC_JOINT_SPHERICAL_ZYX: {
        double c1 = cos(q[1]), s1 = sin(q[1]), c2 = cos(q[2]), s2 = sin(q[2]);
        S[3] = -s1;
        S[4] = c1 * s2;
        S[5] = c1 * c2;
        S[6 + 4] = c2;
        S[6 + 5] = -s2;
        S[12 + 3] = 1.0;
        break;
    }
    case PMC_JOINT_FREEFLYER:
        for (int k = 0; k < 6; ++k)
            S[6 * k + k] = 1.0;
        break;
    case PMC_JOINT_TRANSLATION:
        for (int k = 0; k < 3; ++k)
            S[6 * k + k] = 1.0;
        break;
    case PMC_JOINT_UNIVERSAL: {
        double R2[9];
        const double *a1 = axis, *a2 = axis + 3;
        axis_rotation(a2, cos(q[1]), sin(q[1]), R2);
        for (int i = 0; i < 3; ++i) {
            S[3 + i] = R2[i] * a1[0] + R2[3 + i] * a1[1] + R2[6 + i] * a1[2];
            S[6 + 3 + i] = a2[i];
        }
        break;
    }
    default:
        break;
    }
}

void pmc_forward(const pmc_model *m, const double *q, double *oMi)
{
    memset(oMi, 0, 12 * sizeof(double));
    oMi[0] = oMi[4] = oMi[8] = 1.0;
    for (int i = 1; i < m->njoints; ++i) {
        double Mj[12], T[12];
        joint_motion(m->kind[i], m->axis + 6 * i, q + m->idx_q[i], Mj);
        pmc_se3_mul(oMi + 12 * m->parent[i], m->placement + 12 * i, T);
        pmc_se3_mul(T, Mj, oMi + 12 * i);
    }
}

void pmc_joint_jacobians(const pmc_model *m, const double *q, const double *oMi, double *Jw)
{
    int nv = m->nv;
    for (int i = 1; i < m->njoints; ++i) {
        double S[36];
        int kind = m->kind[i], n = pmc_kind_nv(kind);
        const double *R = oMi + 12 * i, *p = R + 9;
        joint_subspace(kind, m->axis + 6 * i, q + m->idx_q[i], S);
        for (int k = 0; k < n; ++k) {
            const double *sl = S + 6 * k, *sa = sl + 3;
            double w[3], v[3], pw[3];
            for (int r = 0; r < 3; ++r) {
                w[r] = R[3 * r] * sa[0] + R[3 * r + 1] * sa[1] + R[3 * r + 2] * sa[2];
                v[r] = R[3 * r] * sl[0] + R[3 * r + 1] * sl[1] + R[3 * r + 2] * sl[2];
            }
            cross(p, w, pw);
            int col = m->idx_v[i] + k;
            for (int r = 0; r < 3; ++r) {
                Jw[r * nv + col] = v[r] + pw[r];
                Jw[(r + 3) * nv + col] = w[r];
            }
        }
    }
}

void pmc_frame_placement(const double *oMi, int joint, const double *frame, double *oMf)
{
    pmc_se3_mul(oMi + 12 * joint, frame, oMf);
}

/* Columns of the joints from `joint` up to the root: add sign * (world column) to D. */
static void add_support(const pmc_model *m, const double *Jw, int joint, double sign,
                        double *D)
{
    int nv = m->nv;
    for (int j = joint; j > 0; j = m->parent[j]) {
        int c0 = m->idx_v[j], c1 = c0 + pmc_kind_nv(m->kind[j]);
        for (int r = 0; r < 6; ++r)
            for (int c = c0; c < c1; ++c)
                D[r * nv + c] += sign * Jw[r * nv + c];
    }
}

void pmc_frame_jacobian(const pmc_model *m, const double *oMi, const double *Jw, int joint,
                        const double *frame, int reference, double *J)
{
    int nv = m->nv;
    double oMf[12];
    pmc_frame_placement(oMi, joint, frame, oMf);
    memset(J, 0, (size_t)6 * nv * sizeof(double));
    add_support(m, Jw, joint, 1.0, J);
    if (reference == PMC_WORLD)
        return;
    const double *R = oMf, *p = oMf + 9;
    for (int c = 0; c < nv; ++c) {
        double v[3] = {J[c], J[nv + c], J[2 * nv + c]};
        double w[3] = {J[3 * nv + c], J[4 * nv + c], J[5 * nv + c]};
        double wp[3];
        cross(w, p, wp);
        for (int r = 0; r < 3; ++r)
            v[r] += wp[r];
        if (reference == PMC_LOCAL) {
            for (int r = 0; r < 3; ++r) {
                J[r * nv + c] = R[r] * v[0] + R[3 + r] * v[1] + R[6 + r] * v[2];
                J[(r + 3) * nv + c] = R[r] * w[0] + R[3 + r] * w[1] + R[6 + r] * w[2];
            }
        } else {
            for (int r = 0; r < 3; ++r)
                J[r * nv + c] = v[r];
        }
    }
}

/* ------------------------------------------------------------------ closures */
void pmc_closure_rows(const pmc_model *m, const double *oMi, const double *Jw, double *c,
                      double *G, double *D)
{
    int nv = m->nv, row = 0;
    for (int k = 0; k < m->nclosures; ++k) {
        int ja = m->closure_joint[2 * k], jb = m->closure_joint[2 * k + 1];
        double oMa[12], oMb[12];
        pmc_frame_placement(oMi, ja, m->closure_frame + 24 * k, oMa);
        pmc_frame_placement(oMi, jb, m->closure_frame + 24 * k + 12, oMb);
        if (m->closure_kind[k] == PMC_CLOSURE_POINT) {
            for (int r = 0; r < 3; ++r)
                c[row + r] = oMa[9 + r] - oMb[9 + r];
            if (G) {
                /* (v + w x p_a) on a's support minus (v + w x p_b) on b's */
                double *g = G + (size_t)row * nv;
                memset(g, 0, (size_t)3 * nv * sizeof(double));
                for (int s = 0; s < 2; ++s) {
                    int j = s ? jb : ja;
                    double sign = s ? -1.0 : 1.0;
                    const double *p = (s ? oMb : oMa) + 9;
                    for (int jj = j; jj > 0; jj = m->parent[jj]) {
                        int c0 = m->idx_v[jj], c1 = c0 + pmc_kind_nv(m->kind[jj]);
                        for (int cc = c0; cc < c1; ++cc) {
                            double w[3] = {Jw[3 * nv + cc], Jw[4 * nv + cc], Jw[5 * nv + cc]};
                            double wp[3];
                            cross(w, p, wp);
                            for (int r = 0; r < 3; ++r)
                                g[r * nv + cc] += sign * (Jw[r * nv + cc] + wp[r]);
                        }
                    }
                }
            }
            row += 3;
        } else {
            double aMb[12], xi[6];
            pmc_se3_inv_mul(oMa, oMb, aMb);
            pmc_log6(aMb, xi);
            for (int r = 0; r < 6; ++r)
                c[row + r] = xi[r];
            if (G) {
                double Jl[36];
                pmc_jlog6(aMb, xi, Jl);
                memset(D, 0, (size_t)6 * nv * sizeof(double));
                add_support(m, Jw, jb, 1.0, D);
                add_support(m, Jw, ja, -1.0, D);
                const double *R = oMb, *p = oMb + 9;
                double *g = G + (size_t)row * nv;
                for (int cc = 0; cc < nv; ++cc) {
                    double w[3] = {D[3 * nv + cc], D[4 * nv + cc], D[5 * nv + cc]};
                    if (w[0] == 0.0 && w[1] == 0.0 && w[2] == 0.0 && D[cc] == 0.0 &&
                        D[nv + cc] == 0.0 && D[2 * nv + cc] == 0.0) {
                        for (int r = 0; r < 6; ++r)
                            g[r * nv + cc] = 0.0;
                        continue;
                    }
                    double v[3] = {D[cc], D[nv + cc], D[2 * nv + cc]}, wp[3], t[6];
                    cross(w, p, wp);
                    for (int r = 0; r < 3; ++r)
                        v[r] += wp[r];
                    for (int r = 0; r < 3; ++r) {
                        t[r] = R[r] * v[0] + R[3 + r] * v[1] + R[6 + r] * v[2];
                        t[3 + r] = R[r] * w[0] + R[3 + r] * w[1] + R[6 + r] * w[2];
                    }
                    for (int r = 0; r < 6; ++r) {
                        double s = 0.0;
                        for (int u = 0; u < 6; ++u)
                            s += Jl[6 * r + u] * t[u];
                        g[r * nv + cc] = s;
                    }
                }
            }
            row += 6;
        }
    }
}

int pmc_task_rows(const pmc_model *m, const pmc_task *t, const double *oMi, const double *Jw,
                  double *e, double *J)
{
    int nv = m->nv, row = 0;
    double oMf[12];
    pmc_frame_placement(oMi, t->joint, t->frame, oMf);
    if (t->kind & PMC_TASK_POSITION) {
        for (int r = 0; r < 3; ++r)
            e[r] = oMf[9 + r] - t->position[r];
        row = 3;
    }
    double Rerr[9], w[3];
    if (t->kind & PMC_TASK_ROTATION) {
        const double *Rt = t->rotation;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j)
                Rerr[3 * i + j] =
                    Rt[i] * oMf[j] + Rt[3 + i] * oMf[3 + j] + Rt[6 + i] * oMf[6 + j];
        pmc_log3(Rerr, w);
        for (int r = 0; r < 3; ++r)
            e[row + r] = w[r];
    }
    int rows = row + ((t->kind & PMC_TASK_ROTATION) ? 3 : 0);
    if (!J)
        return rows;
    memset(J, 0, (size_t)rows * nv * sizeof(double));
    double Jl[9];
    if (t->kind & PMC_TASK_ROTATION)
        pmc_jlog3(w, Jl);
    const double *R = oMf, *p = oMf + 9;
    for (int jj = t->joint; jj > 0; jj = m->parent[jj]) {
        int c0 = m->idx_v[jj], c1 = c0 + pmc_kind_nv(m->kind[jj]);
        for (int cc = c0; cc < c1; ++cc) {
            double wc[3] = {Jw[3 * nv + cc], Jw[4 * nv + cc], Jw[5 * nv + cc]};
            if (t->kind & PMC_TASK_POSITION) {
                double wp[3];
                cross(wc, p, wp);
                for (int r = 0; r < 3; ++r)
                    J[r * nv + cc] = Jw[r * nv + cc] + wp[r];
            }
            if (t->kind & PMC_TASK_ROTATION) {
                double wl[3];
                for (int r = 0; r < 3; ++r)
                    wl[r] = R[r] * wc[0] + R[3 + r] * wc[1] + R[6 + r] * wc[2];
                for (int r = 0; r < 3; ++r)
                    J[(row + r) * nv + cc] = Jl[3 * r] * wl[0] + Jl[3 * r + 1] * wl[1] +
                                             Jl[3 * r + 2] * wl[2];
            }
        }
    }
    return rows;
}

void pmc_residual(const pmc_model *m, const double *q, double *work, double *c, double *G)
{
    double *oMi = work, *Jw = oMi + 12 * (size_t)m->njoints, *D = Jw + 6 * (size_t)m->nv;
    pmc_forward(m, q, oMi);
    if (G)
        pmc_joint_jacobians(m, q, oMi, Jw);
    pmc_closure_rows(m, oMi, Jw, c, G, D);
}

/* ------------------------------------------------------------------ integrate */
static void quat_mul(const double *a, const double *b, double *c) /* (x, y, z, w) */
{
    c[0] = a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1];
    c[1] = a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0];
    c[2] = a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3];
    c[3] = a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2];
}

static void quat_exp(const double *w, double *qt)
{
    double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double f = th < 1e-4 ? 0.5 - th * th / 48.0 : sin(0.5 * th) / th;
    qt[0] = f * w[0];
    qt[1] = f * w[1];
    qt[2] = f * w[2];
    qt[3] = cos(0.5 * th);
}

static void quat_step(const double *q, const double *w, double *out)
{
    double e[4], r[4];
    quat_exp(w, e);
    quat_mul(q, e, r);
    double n = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    for (int i = 0; i < 4; ++i)
        out[i] = r[i] / n;
}

void pmc_integrate(const pmc_model *m, const double *q, const double *v, double *out)
{
    if (out != q)
        memcpy(out, q, (size_t)m->nq * sizeof(double));
    for (int i = 1; i < m->njoints; ++i) {
        int kind = m->kind[i], n = pmc_kind_nv(kind);
        const double *vi = v + m->idx_v[i];
        int moved = 0;
        for (int k = 0; k < n; ++k)
            moved |= vi[k] != 0.0;
        if (!moved)
            continue; /* a joint that does not move keeps its q exactly */
        double *qi = out + m->idx_q[i];
        switch (kind) {
        case PMC_JOINT_REVOLUTE_UNB: {
            double c = cos(vi[0]), s = sin(vi[0]);
            double a = qi[0] * c - qi[1] * s, b = qi[1] * c + qi[0] * s;
            double nn = sqrt(a * a + b * b);
            qi[0] = a / nn;
            qi[1] = b / nn;
            break;
        }
        case PMC_JOINT_SPHERICAL:
            quat_step(qi, vi, qi);
            break;
        case PMC_JOINT_FREEFLYER: {
            /* M exp6(v): p += R V(w) v_lin, quaternion times exp(w) */
            const double *vl = vi, *w = vi + 3;
            double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), a, b;
            if (th < 1e-4) {
                a = 0.5 - th * th / 24.0;
                b = 1.0 / 6.0 - th * th / 120.0;
            } else {
                a = (1.0 - cos(th)) / (th * th);
                b = (th - sin(th)) / (th * th * th);
            }
            double W[9], W2[9], t[3], R[9];
            hat(w, W);
            mat3_mul(W, W, W2);
            for (int r = 0; r < 3; ++r)
                t[r] = vl[r] + a * (W[3 * r] * vl[0] + W[3 * r + 1] * vl[1] + W[3 * r + 2] * vl[2]) +
                       b * (W2[3 * r] * vl[0] + W2[3 * r + 1] * vl[1] + W2[3 * r + 2] * vl[2]);
            quat_rotation(qi + 3, R);
            for (int r = 0; r < 3; ++r)
                qi[r] += R[3 * r] * t[0] + R[3 * r + 1] * t[1] + R[3 * r + 2] * t[2];
            quat_step(qi + 3, w, qi + 3);
            break;
        }
        default:
            for (int k = 0; k < n; ++k)
                qi[k] += vi[k];
            break;
        }
    }
}

/* ----------------------------------------------------------------- difference */
void pmc_difference(const pmc_model *m, const double *q0, const double *q1, double *v)
{
    for (int i = 1; i < m->njoints; ++i) {
        int kind = m->kind[i], n = pmc_kind_nv(kind);
        const double *a = q0 + m->idx_q[i], *b = q1 + m->idx_q[i];
        double *vi = v + m->idx_v[i];
        switch (kind) {
        case PMC_JOINT_REVOLUTE_UNB: /* the angle from (cos, sin) a to b */
            vi[0] = atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]);
            break;
        case PMC_JOINT_SPHERICAL: { /* log3(R_a^T R_b) */
            double Ra[9], Rb[9], R[9];
            quat_rotation(a, Ra);
            quat_rotation(b, Rb);
            for (int r = 0; r < 3; ++r)
                for (int c = 0; c < 3; ++c)
                    R[3 * r + c] = Ra[r] * Rb[c] + Ra[3 + r] * Rb[3 + c] + Ra[6 + r] * Rb[6 + c];
            pmc_log3(R, vi);
            break;
        }
        case PMC_JOINT_FREEFLYER: { /* log6(M_a^-1 M_b) */
            double Ma[12], Mb[12], M[12];
            quat_rotation(a + 3, Ma);
            quat_rotation(b + 3, Mb);
            for (int k = 0; k < 3; ++k) {
                Ma[9 + k] = a[k];
                Mb[9 + k] = b[k];
            }
            pmc_se3_inv_mul(Ma, Mb, M);
            pmc_log6(M, vi);
            break;
        }
        default:
            for (int k = 0; k < n; ++k)
                vi[k] = b[k] - a[k];
            break;
        }
    }
}
