"""The one-motion inverse dynamics' kinematics in C, loaded with ctypes.

:meth:`pm_pin.psus.dynamics.Dynamics.inverse_dynamics` of one motion (R, omega,
omega_dot) spends most of its time in the motion kernel of
:mod:`pm_pin.psus.dynamics` run on plain Python floats (about 4,600 bytecodes a
call). :func:`compiled_motion` prints the same formulas as C, the mechanism's numbers
compiled in (``%.17g``, SI units as in the Python kernel), builds it with
:mod:`pm_pin.psus.cbuild` (cached by a hash of the source) and loads it. Every
expression is written in the Python kernel's order of operations and the C is built
without ``-ffast-math`` or fused multiply-adds, so the two agree to the last bits (the
tests ask 1e-12).

The C does what ``_legs_stage``, the checks of ``_state_one`` and ``_motion_stage``
do, writes q, v, a straight into the buffer ``pin.rnea`` reads, and a second entry
point projects rnea's torques onto the sliders (f = V^T tau). Where the Python
kernel would decide otherwise (R not a rotation, a non-finite input, unreachable, off
a rail, kappa above the threshold, det K = 0, the angles' gimbal lock, a division by
zero or a non-finite result) it returns a nonzero code and the caller runs the Python
kernel, which refuses, or raises, with its own words. Without a compiler
:func:`compiled_motion` returns None and the Python kernel runs.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pm_pin.psus.cbuild import build_library, find_compiler
from pm_pin.psus.ckernel import _c, _c_vec
from pm_pin.validate import ROTATION_TOL

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MotionConstants:
    """The numbers the one-motion kernel has compiled in: the plain-float constants of
    :meth:`pm_pin.psus.dynamics.Dynamics._prepare_scalar` (given by the Dynamics, so that
    this module does not import it).

    Attributes (per leg i, three entries; world frame, [m]):
        nv: Coordinates of the Pinocchio model (q, v, a each have nv entries).
        kmax: The condition-number threshold above which a pose is refused [1].
        center: The platform centre O [m].
        rod_lengths, rail_lengths: L_i and |B_i D_i| [m].
        branches: The IK branch, -1.0 or +1.0.
        travel_offsets: Travel at the slider joint's zero [m] (q = s - offset).
        anchors: a_i in the platform frame [m]; rail_starts: B_i [m]; rail_units: u_i.
        rod_maps: Per leg the columns of Q_i / L_i [1/m] (Q_i: the U-joint frame at home).
        idx_slider, idx_platform, idx_u1, idx_u2: The coordinates' indices in the model.
    """

    nv: int
    kmax: float
    center: list[float]
    rod_lengths: list[float]
    rail_lengths: list[float]
    branches: list[float]
    travel_offsets: list[float]
    anchors: list[list[float]]
    rail_starts: list[list[float]]
    rail_units: list[list[float]]
    rod_maps: list[list[tuple[float, float, float]]]
    idx_slider: list[int]
    idx_platform: list[int]
    idx_u1: list[int]
    idx_u2: list[int]


#: The codes of :meth:`CompiledMotion.motion`: 0, or why the Python kernel decides.
MOTION_CODES: dict[str, int] = {
    "OK": 0,
    "NOT_ROTATION": 1,  # R not a rotation to ROTATION_TOL, or a NaN in it
    "NOT_FINITE": 2,  # omega or omega_dot not finite
    "LEG": 3,  # a leg unreachable, off its rail, or kappa_I = L / |l.u| too large
    "DET": 4,  # det K zero or not finite
    "KAPPA": 5,  # kappa_II = cond(K) above the threshold
    "GIMBAL": 6,  # beta = +-90 deg, the X-Y-Z angles' gimbal lock
    "ZERO_DIVISION": 7,  # a division the Python kernel would refuse (ZeroDivisionError)
    "NOT_FINITE_RESULT": 8,  # an output the Python kernel might not give (inf, NaN)
    "INPUT_TYPE": 9,  # omega or omega_dot not a float (3,) array or the scalar 0
}

#: The layout of the output buffer: E^-1 (7), sdot (3), W_k (3 x 3), per leg the
#: U-joint factors (3 x 9), the slider forces of the last projection (3).
_EINV, _SDOT, _COLS, _UFAC, _F, _NOUT = 0, 7, 10, 19, 46, 49
_INPUT_TYPE = MOTION_CODES["INPUT_TYPE"]
_F64 = np.dtype(np.float64)


def _is_zero(x: object) -> bool:
    """The scalar 0 (an int or float, not a bool): omega or omega_dot at rest."""
    return isinstance(x, int | float) and not isinstance(x, bool) and x == 0


_C_SOURCE = r"""
/* pm_pin: the one-motion kinematics of the inverse dynamics (Dynamics._state_one
 * and _motion_stage), the mechanism's numbers compiled in. Generated: do not edit.
 * SI units ([m], [rad], [s]). Every expression in the Python kernel's order. */
#include <math.h>

#define PMD_NV @NV@
#define PMD_KMAX @KMAX@
#define PMD_ROT_TOL @ROT_TOL@
#define PMD_PI @PI@

static const double pmd_O[3] = @O@;
static const double pmd_L[3] = @L@;
static const double pmd_rail[3] = @RAIL@;
static const double pmd_branch[3] = @BRANCH@;
static const double pmd_offset[3] = @OFFSET@;
static const double pmd_a[3][3] = {@A@};
static const double pmd_B[3][3] = {@B@};
static const double pmd_u[3][3] = {@U@};
/* per leg, Q_i column c / L_i (the rows of the rod direction's map) */
static const double pmd_QL[3][3][3] = {@QL@};
static const int pmd_js[3] = @JS@;
static const int pmd_jp[3] = @JP@;
static const int pmd_ju1[3] = @JU1@;
static const int pmd_ju2[3] = @JU2@;

static int pmd_finite(double x) { return x - x == 0.0; }
static double pmd_clip1(double x) { return x < -1.0 ? -1.0 : (x > 1.0 ? 1.0 : x); }

/* 2-norm condition number of K (rows k) with determinant det: conditioning.cond3,
 * including Python's min/max on NaN (the first argument kept unless the second wins) */
static double pmd_cond3(const double k[3][3], double det)
{
    const double a0 = k[0][0], a1 = k[0][1], a2 = k[0][2];
    const double b0 = k[1][0], b1 = k[1][1], b2 = k[1][2];
    const double c0 = k[2][0], c1 = k[2][1], c2 = k[2][2];
    const double g00 = a0 * a0 + a1 * a1 + a2 * a2, g11 = b0 * b0 + b1 * b1 + b2 * b2;
    const double g22 = c0 * c0 + c1 * c1 + c2 * c2;
    const double g01 = a0 * b0 + a1 * b1 + a2 * b2, g02 = a0 * c0 + a1 * c1 + a2 * c2;
    const double g12 = b0 * c0 + b1 * c1 + b2 * c2;
    const double m = (g00 + g11 + g22) / 3.0;
    const double b00 = g00 - m, b11 = g11 - m, b22 = g22 - m;
    const double p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (g01 * g01 + g02 * g02 + g12 * g12);
    const double p = sqrt(p2 / 6.0);
    const double detb = b00 * (b11 * b22 - g12 * g12) - g01 * (g01 * b22 - g12 * g02)
                        + g02 * (g01 * g12 - b11 * g02);
    double p3 = p * p * p, ratio, phi, lam1, lam2, lam3, absdet, out;
    if (1e-300 > p3)
        p3 = 1e-300;
    ratio = detb / (2.0 * p3);
    ratio = ratio < 1.0 ? ratio : 1.0;
    ratio = ratio > -1.0 ? ratio : -1.0;
    phi = acos(ratio) / 3.0;
    lam1 = m + 2.0 * p * cos(phi);
    lam3 = m + 2.0 * p * cos(phi + 2.0 * PMD_PI / 3.0);
    lam2 = 3.0 * m - lam1 - lam3;
    if (0.0 > lam2)
        lam2 = 0.0;
    absdet = fabs(det);
    if (absdet == 0.0)
        return INFINITY;
    out = lam1 * sqrt(lam2) / absdet;
    return 1.0 > out ? 1.0 : out;
}

/* in: R (9, row-major), omega (3), omega_dot (3). qva: q, v, a (3 x PMD_NV), the
 * buffer rnea reads. out: E^-1 entries 00 01 02 11 12 21 22, sdot (3), W_k (3 x 3),
 * per leg the U-joint factors (n of u1, n of u2, g). Returns 0 or a MOTION_CODES
 * value (then qva and out are not to be read). */
int pmd_motion(const double *in, double *qva, double *out)
{
    const double r00 = in[0], r01 = in[1], r02 = in[2];
    const double r10 = in[3], r11 = in[4], r12 = in[5];
    const double r20 = in[6], r21 = in[7], r22 = in[8];
    const double w0 = in[9], w1 = in[10], w2 = in[11];
    const double wd0 = in[12], wd1 = in[13], wd2 = in[14];
    double lg[3][12], K[3][3];
    double det, fro2, c00, c01, c02, c10, c11, c12, c20, c21, c22, inv_det;
    double al, be, ga, ca, sa, cb, sb, e3x, e3y, e3z, icb;
    double i00, i01, i02, i11, i12, i21, i22, thd0, thd1, thd2;
    double c1y, c1z, wxy0, wxy1, wxy2, c2x, c2y, c2z, bx, by, bz;
    int i, k;
    /* validate.rows_are_rotation on R's columns a, b, c */
    {
        const double lo = -PMD_ROT_TOL, tol = PMD_ROT_TOL;
        const double e[6] = {
            r00 * r00 + r10 * r10 + r20 * r20 - 1.0, r01 * r01 + r11 * r11 + r21 * r21 - 1.0,
            r02 * r02 + r12 * r12 + r22 * r22 - 1.0, r00 * r01 + r10 * r11 + r20 * r21,
            r00 * r02 + r10 * r12 + r20 * r22, r01 * r02 + r11 * r12 + r21 * r22};
        for (k = 0; k < 6; k++)
            if (!(lo <= e[k] && e[k] <= tol))
                return @NOT_ROTATION@;
        if (!(r00 * (r11 * r22 - r21 * r12) - r01 * (r10 * r22 - r20 * r12)
                  + r02 * (r10 * r21 - r20 * r11) > 0.0))
            return @NOT_ROTATION@;
    }
    /* _plain3's test: the sum, so that a finite sum that overflows goes to Python too */
    if (!pmd_finite(w0 + w1 + w2) || !pmd_finite(wd0 + wd1 + wd2))
        return @NOT_FINITE@;
    /* the legs stage: r = R a_i, ell = C_i - A_i, l.u, K row r x ell, s_i, disc_i */
    for (i = 0; i < 3; i++) {
        const double ax = pmd_a[i][0], ay = pmd_a[i][1], az = pmd_a[i][2];
        const double ux = pmd_u[i][0], uy = pmd_u[i][1], uz = pmd_u[i][2];
        const double L = pmd_L[i];
        const double rx = r00 * ax + r01 * ay + r02 * az;
        const double ry = r10 * ax + r11 * ay + r12 * az;
        const double rz = r20 * ax + r21 * ay + r22 * az;
        const double px = pmd_O[0] + rx - pmd_B[i][0];
        const double py = pmd_O[1] + ry - pmd_B[i][1];
        const double pz = pmd_O[2] + rz - pmd_B[i][2];
        const double t = px * ux + py * uy + pz * uz;
        const double disc = t * t - (px * px + py * py + pz * pz) + L * L;
        const double s = t + pmd_branch[i] * sqrt(disc > 0.0 ? disc : 0.0);
        const double ex = s * ux - px, ey = s * uy - py, ez = s * uz - pz;
        const double lu = ex * ux + ey * uy + ez * uz;
        /* the checks of _state_one: reach, rail, kappa_I = L / |l.u| */
        if (!(disc >= 0.0 && 0.0 <= s && s <= pmd_rail[i] && fabs(lu) * PMD_KMAX >= L))
            return @LEG@;
        lg[i][0] = rx; lg[i][1] = ry; lg[i][2] = rz;
        lg[i][3] = ex; lg[i][4] = ey; lg[i][5] = ez;
        lg[i][6] = lu;
        K[i][0] = ry * ez - rz * ey;
        K[i][1] = rz * ex - rx * ez;
        K[i][2] = rx * ey - ry * ex;
        lg[i][10] = s;
    }
    c00 = K[1][1] * K[2][2] - K[1][2] * K[2][1];
    c01 = K[1][2] * K[2][0] - K[1][0] * K[2][2];
    c02 = K[1][0] * K[2][1] - K[1][1] * K[2][0];
    det = K[0][0] * c00 + K[0][1] * c01;
    det += K[0][2] * c02;
    if (det == 0.0 || !pmd_finite(det))
        return @DET@;
    fro2 = K[0][0] * K[0][0] + K[0][1] * K[0][1] + K[0][2] * K[0][2] + K[1][0] * K[1][0]
           + K[1][1] * K[1][1] + K[1][2] * K[1][2];
    fro2 += K[2][0] * K[2][0] + K[2][1] * K[2][1] + K[2][2] * K[2][2];
    /* kappa_II = cond(K) <= |K|_F^3 / |det K|: the bound decides most poses */
    if (fro2 * sqrt(fro2) > PMD_KMAX * fabs(det) && pmd_cond3(K, det) > PMD_KMAX)
        return @KAPPA@;
    if (hypot(r00, r01) < 1e-9)
        return @GIMBAL@;
    /* the motion stage: J^-1 = K^-1 diag(lu), K^-1 = adj(K) / det K */
    c10 = K[2][1] * K[0][2] - K[2][2] * K[0][1];
    c11 = K[2][2] * K[0][0] - K[2][0] * K[0][2];
    c12 = K[2][0] * K[0][1] - K[2][1] * K[0][0];
    c20 = K[0][1] * K[1][2] - K[0][2] * K[1][1];
    c21 = K[0][2] * K[1][0] - K[0][0] * K[1][2];
    c22 = K[0][0] * K[1][1] - K[0][1] * K[1][0];
    inv_det = 1.0 / (K[0][0] * c00 + K[0][1] * c01 + K[0][2] * c02);
    out[10] = c00 * inv_det * lg[0][6];
    out[11] = c01 * inv_det * lg[0][6];
    out[12] = c02 * inv_det * lg[0][6];
    out[13] = c10 * inv_det * lg[1][6];
    out[14] = c11 * inv_det * lg[1][6];
    out[15] = c12 * inv_det * lg[1][6];
    out[16] = c20 * inv_det * lg[2][6];
    out[17] = c21 * inv_det * lg[2][6];
    out[18] = c22 * inv_det * lg[2][6];
    /* platform angles (R = Rx Ry Rz) and omega = E th' */
    al = atan2(-r12, r22);
    be = asin(pmd_clip1(r02));
    ga = atan2(-r01, r00);
    ca = cos(al); sa = sin(al); cb = cos(be); sb = sin(be);
    e3x = sb; e3y = -sa * cb; e3z = ca * cb;
    if (cb == 0.0)
        return @ZERO_DIVISION@;
    icb = 1.0 / cb;
    i00 = (ca * e3z - sa * e3y) * icb; i01 = sa * e3x * icb; i02 = -ca * e3x * icb;
    i11 = e3z * icb; i12 = -e3y * icb;
    i21 = -sa * icb; i22 = ca * icb;
    thd0 = i00 * w0 + i01 * w1 + i02 * w2;
    thd1 = i11 * w1 + i12 * w2;
    thd2 = i21 * w1 + i22 * w2;
    /* E' th' = th1' (w_x x e2) + th2' (w_xy x e3) */
    c1y = -thd0 * sa; c1z = thd0 * ca;
    wxy0 = thd0; wxy1 = thd1 * ca; wxy2 = thd1 * sa;
    c2x = wxy1 * e3z - wxy2 * e3y;
    c2y = wxy2 * e3x - wxy0 * e3z;
    c2z = wxy0 * e3y - wxy1 * e3x;
    bx = wd0 - thd2 * c2x;
    by = wd1 - thd1 * c1y - thd2 * c2y;
    bz = wd2 - thd1 * c1z - thd2 * c2z;
    for (k = 0; k < 3 * PMD_NV; k++)
        qva[k] = 0.0;
    qva[pmd_jp[0]] = al; qva[pmd_jp[1]] = be; qva[pmd_jp[2]] = ga;
    qva[PMD_NV + pmd_jp[0]] = thd0;
    qva[PMD_NV + pmd_jp[1]] = thd1;
    qva[PMD_NV + pmd_jp[2]] = thd2;
    qva[2 * PMD_NV + pmd_jp[0]] = i00 * bx + i01 * by + i02 * bz;
    qva[2 * PMD_NV + pmd_jp[1]] = i11 * by + i12 * bz;
    qva[2 * PMD_NV + pmd_jp[2]] = i21 * by + i22 * bz;
    for (i = 0; i < 3; i++) {
        const double rx = lg[i][0], ry = lg[i][1], rz = lg[i][2];
        const double ex = lg[i][3], ey = lg[i][4], ez = lg[i][5], lu = lg[i][6];
        const double kx = K[i][0], ky = K[i][1], kz = K[i][2];
        const double ux = pmd_u[i][0], uy = pmd_u[i][1], uz = pmd_u[i][2];
        const double *qa = pmd_QL[i][0], *qb = pmd_QL[i][1], *qc = pmd_QL[i][2];
        double *uf = out + 19 + 9 * i;
        double sd, wrx, wry, wrz, edx, edy, edz, arx, ary, arz, sdd, eddx, eddy, eddz;
        double wex, wey, wez, wedx, wedy, wedz, dex, dey, dez, wwex, wwey, wwez;
        double m00, m01, m02, m10, m11, m12, m20, m21, m22, d0, y, z, xx, xy, xz;
        double dd0, yd, zd, ddd0, ddd1, ddd2, u2, cu2, icu2, u2d, u2dd, rho2, irho2, num;
        sd = (kx * w0 + ky * w1 + kz * w2) / lu;
        /* w x r, ell' = sd u - w x r, acc_r = wd x r + w x (w x r) */
        wrx = w1 * rz - w2 * ry; wry = w2 * rx - w0 * rz; wrz = w0 * ry - w1 * rx;
        edx = sd * ux - wrx; edy = sd * uy - wry; edz = sd * uz - wrz;
        arx = wd1 * rz - wd2 * ry + w1 * wrz - w2 * wry;
        ary = wd2 * rx - wd0 * rz + w2 * wrx - w0 * wrz;
        arz = wd0 * ry - wd1 * rx + w0 * wry - w1 * wrx;
        /* sddot from d2/dt2 |ell|^2 = 0: ell . (s'' u - acc_r) + |ell'|^2 = 0 */
        sdd = ((ex * arx + ey * ary + ez * arz) - (edx * edx + edy * edy + edz * edz)) / lu;
        eddx = sdd * ux - arx; eddy = sdd * uy - ary; eddz = sdd * uz - arz;
        out[7 + i] = sd;
        qva[pmd_js[i]] = lg[i][10] - pmd_offset[i];
        qva[PMD_NV + pmd_js[i]] = sd;
        qva[2 * PMD_NV + pmd_js[i]] = sdd;
        /* w x ell, w x ell', wd x ell, w x (w x ell) */
        wex = w1 * ez - w2 * ey; wey = w2 * ex - w0 * ez; wez = w0 * ey - w1 * ex;
        wedx = w1 * edz - w2 * edy; wedy = w2 * edx - w0 * edz; wedz = w0 * edy - w1 * edx;
        dex = wd1 * ez - wd2 * ey; dey = wd2 * ex - wd0 * ez; dez = wd0 * ey - wd1 * ex;
        wwex = w1 * wez - w2 * wey; wwey = w2 * wex - w0 * wez; wwez = w0 * wey - w1 * wex;
        /* the rod direction d = Q_i^T R^T ell / L = Rx(u1) Ry(u2) e_z, M = Q_i^T R^T / L */
        m00 = qa[0] * r00 + qa[1] * r01 + qa[2] * r02;
        m01 = qa[0] * r10 + qa[1] * r11 + qa[2] * r12;
        m02 = qa[0] * r20 + qa[1] * r21 + qa[2] * r22;
        m10 = qb[0] * r00 + qb[1] * r01 + qb[2] * r02;
        m11 = qb[0] * r10 + qb[1] * r11 + qb[2] * r12;
        m12 = qb[0] * r20 + qb[1] * r21 + qb[2] * r22;
        m20 = qc[0] * r00 + qc[1] * r01 + qc[2] * r02;
        m21 = qc[0] * r10 + qc[1] * r11 + qc[2] * r12;
        m22 = qc[0] * r20 + qc[1] * r21 + qc[2] * r22;
        d0 = m00 * ex + m01 * ey + m02 * ez;
        y = m10 * ex + m11 * ey + m12 * ez;
        z = m20 * ex + m21 * ey + m22 * ez;
        xx = edx - wex; xy = edy - wey; xz = edz - wez;
        dd0 = m00 * xx + m01 * xy + m02 * xz;
        yd = m10 * xx + m11 * xy + m12 * xz;
        zd = m20 * xx + m21 * xy + m22 * xz;
        xx = eddx - dex - 2.0 * wedx + wwex;
        xy = eddy - dey - 2.0 * wedy + wwey;
        xz = eddz - dez - 2.0 * wedz + wwez;
        ddd0 = m00 * xx + m01 * xy + m02 * xz;
        ddd1 = m10 * xx + m11 * xy + m12 * xz;
        ddd2 = m20 * xx + m21 * xy + m22 * xz;
        u2 = asin(pmd_clip1(d0));
        cu2 = cos(u2);
        rho2 = y * y + z * z;
        if (cu2 == 0.0 || rho2 == 0.0)
            return @ZERO_DIVISION@;
        icu2 = 1.0 / cu2;
        u2d = dd0 * icu2;
        u2dd = (ddd0 + sin(u2) * u2d * u2d) * icu2;
        irho2 = 1.0 / rho2;
        num = z * yd - y * zd;
        qva[pmd_ju1[i]] = atan2(-y, z);
        qva[PMD_NV + pmd_ju1[i]] = -num * irho2;
        qva[2 * PMD_NV + pmd_ju1[i]] =
            (y * ddd2 - z * ddd1) * irho2 + num * 2.0 * (y * yd + z * zd) * irho2 * irho2;
        qva[pmd_ju2[i]] = u2;
        qva[PMD_NV + pmd_ju2[i]] = u2d;
        qva[2 * PMD_NV + pmd_ju2[i]] = u2dd;
        /* U-joint rows of V in factored form: n of u1, n of u2, g = r + ell */
        uf[0] = (y * m20 - z * m10) * irho2;
        uf[1] = (y * m21 - z * m11) * irho2;
        uf[2] = (y * m22 - z * m12) * irho2;
        uf[3] = m00 * icu2; uf[4] = m01 * icu2; uf[5] = m02 * icu2;
        uf[6] = rx + ex; uf[7] = ry + ey; uf[8] = rz + ez;
    }
    out[0] = i00; out[1] = i01; out[2] = i02; out[3] = i11;
    out[4] = i12; out[5] = i21; out[6] = i22;
    for (k = 0; k < 3 * PMD_NV; k++)
        if (!pmd_finite(qva[k]))
            return @NOT_FINITE_RESULT@;
    for (k = 0; k < 46; k++)
        if (!pmd_finite(out[k]))
            return @NOT_FINITE_RESULT@;
    return 0;
}

/* f = V^T tau from the factors pmd_motion left in out: f_k = tau_k + W_k . (E^-T tau_p
 * + P) + N_k . u_k, P = sum_i N_i x g_i, N_i = t1 n1 + t2 n2 (Dynamics._inverse_dynamics_one) */
void pmd_project(const double *tau, double *out)
{
    const double tp0 = tau[pmd_jp[0]], tp1 = tau[pmd_jp[1]], tp2 = tau[pmd_jp[2]];
    double Px = out[0] * tp0;
    double Py = out[1] * tp0 + out[3] * tp1 + out[5] * tp2;
    double Pz = out[2] * tp0 + out[4] * tp1 + out[6] * tp2;
    double cu[3];
    int i;
    for (i = 0; i < 3; i++) {
        const double *uf = out + 19 + 9 * i;
        const double t1 = tau[pmd_ju1[i]], t2 = tau[pmd_ju2[i]];
        const double Nx = t1 * uf[0] + t2 * uf[3];
        const double Ny = t1 * uf[1] + t2 * uf[4];
        const double Nz = t1 * uf[2] + t2 * uf[5];
        Px += Ny * uf[8] - Nz * uf[7];
        Py += Nz * uf[6] - Nx * uf[8];
        Pz += Nx * uf[7] - Ny * uf[6];
        cu[i] = Nx * pmd_u[i][0] + Ny * pmd_u[i][1] + Nz * pmd_u[i][2];
    }
    for (i = 0; i < 3; i++) {
        const double *W = out + 10 + 3 * i;
        out[46 + i] = tau[pmd_js[i]] + (W[0] * Px + W[1] * Py + W[2] * Pz) + cu[i];
    }
}
"""


def _rows(rows: list[list[float]]) -> str:
    return ", ".join(_c_vec(r) for r in rows)


def _ints(xs: list[int]) -> str:
    return "{" + ", ".join(str(int(x)) for x in xs) + "}"


def motion_c_source(mc: MotionConstants) -> str:
    """The C of the one-motion kernel for the constants ``mc``, as source text.

    Defines ``int pmd_motion(const double *in, double *qva, double *out)`` (R, omega
    [rad/s], omega_dot [rad/s^2] in; q, v, a and the velocity map's factors out; 0
    or a :data:`MOTION_CODES` value) and ``void pmd_project(const double *tau, double
    *out)`` (rnea's torques [N, N m] to the slider forces [N] in ``out[46:49]``).
    """
    values = {
        "NV": str(int(mc.nv)),
        "KMAX": _c(float(mc.kmax)),
        "ROT_TOL": _c(ROTATION_TOL),
        "PI": _c(math.pi),
        "O": _c_vec(mc.center),
        "L": _c_vec(mc.rod_lengths),
        "RAIL": _c_vec(mc.rail_lengths),
        "BRANCH": _c_vec(mc.branches),
        "OFFSET": _c_vec(mc.travel_offsets),
        "A": _rows(mc.anchors),
        "B": _rows(mc.rail_starts),
        "U": _rows(mc.rail_units),
        "QL": ", ".join("{" + _rows([list(c) for c in QL]) + "}" for QL in mc.rod_maps),
        "JS": _ints(mc.idx_slider),
        "JP": _ints(mc.idx_platform),
        "JU1": _ints(mc.idx_u1),
        "JU2": _ints(mc.idx_u2),
    }
    values.update({k: str(v) for k, v in MOTION_CODES.items()})
    out = _C_SOURCE
    for key, value in values.items():
        out = out.replace(f"@{key}@", value)
    if "@" in out:
        raise AssertionError("unfilled placeholder in the motion kernel's C")
    return out


class CompiledMotion:
    """The C one-motion kernel of one mechanism, loaded from its shared library.

    Not thread-safe: it keeps its call buffers (numpy arrays whose memory the C reads
    and writes, the pointers made once), and writes q, v, a into the Dynamics' rnea buffer.
    """

    def __init__(self, library: Path, qva: FloatArray) -> None:
        self.library = library
        lib = ctypes.CDLL(str(library))
        dp = ctypes.POINTER(ctypes.c_double)
        # No argtypes: they would convert every argument on each call (~0.6 us); the
        # only arguments ever passed are the pointers made here.
        self._motion, self._project = lib.pmd_motion, lib.pmd_project
        self._motion.restype = ctypes.c_int
        self._project.restype = None
        #: Inputs: R (row-major), omega [rad/s], omega_dot [rad/s^2].
        self._in = np.zeros(15)
        self._R, self._w, self._wd = self._in[:9].reshape(3, 3), self._in[9:12], self._in[12:]
        self._qva = qva  # q, v, a for rnea, written by the C
        self._out = np.zeros(_NOUT)
        self._f = self._out[_F:]
        self._tau = np.zeros(qva.shape[0] // 3)
        out = self._out.ctypes.data_as(dp)
        self._margs = (self._in.ctypes.data_as(dp), qva.ctypes.data_as(dp), out)
        self._pargs = (self._tau.ctypes.data_as(dp), out)

    def motion(self, R: FloatArray, omega: object, omega_dot: object) -> int:
        """Run the kernel on R (a float (3, 3) array), omega, omega_dot (float (3,) arrays
        or the scalar 0); 0, or a :data:`MOTION_CODES` value when the Python kernel must
        decide."""
        self._R[...] = R  # the C checks it is a rotation, and the finiteness
        # written out for omega and omega_dot: a loop over pairs cost ~0.5 us a call
        if type(omega) is np.ndarray and omega.shape == (3,) and omega.dtype is _F64:
            self._w[...] = omega
        elif _is_zero(omega):
            self._w[...] = 0.0
        else:
            return _INPUT_TYPE
        if type(omega_dot) is np.ndarray and omega_dot.shape == (3,) and omega_dot.dtype is _F64:
            self._wd[...] = omega_dot
        elif _is_zero(omega_dot):
            self._wd[...] = 0.0
        else:
            return _INPUT_TYPE
        code: int = self._motion(*self._margs)
        return code

    def project(self, tau: FloatArray) -> FloatArray:
        """Slider forces [N] (3,) f = V^T tau, for the last motion run (code 0)."""
        self._tau[...] = tau
        self._project(*self._pargs)
        return self._f.copy()

    def sdot(self) -> list[float]:
        """Slider rates [m/s] of the last motion run."""
        sd: list[float] = self._out[_SDOT:_COLS].tolist()
        return sd

    def state(
        self,
    ) -> tuple[
        list[float],
        list[float],
        list[float],
        tuple[float, ...],
        list[float],
        tuple[tuple[float, ...], ...],
        list[tuple[float, ...]],
    ]:
        """The last motion's q, v, a, E^-1, sdot, W_k and U-joint factors, laid out as
        :meth:`pm_pin.psus.dynamics.Dynamics._state_one` gives them (for the tests)."""
        nv = self._tau.shape[0]
        qva = self._qva.tolist()
        o = self._out.tolist()
        cols = tuple(tuple(o[_COLS + 3 * k : _COLS + 3 * k + 3]) for k in range(3))
        ufac = [tuple(o[_UFAC + 9 * i : _UFAC + 9 * i + 9]) for i in range(3)]
        return (
            qva[:nv],
            qva[nv : 2 * nv],
            qva[2 * nv :],
            tuple(o[_EINV:_SDOT]),
            o[_SDOT:_COLS],
            cols,
            ufac,
        )


def compiled_motion(
    mc: MotionConstants, qva: FloatArray, compiler: str | None = None
) -> CompiledMotion | None:
    """The compiled one-motion kernel of the constants ``mc`` (built on first use, cached
    by a hash of its source), writing q, v, a into ``qva`` (3 nv,); or None without a
    compiler or where the build fails."""
    cc = find_compiler(compiler)
    if cc is None:
        return None
    # no fused multiply-adds (GCC fuses by default where the target has them): the C
    # then rounds as the Python kernel does, operation for operation
    lib = build_library(motion_c_source(mc), cc, "pmd", ("-O2", "-ffp-contract=off"))
    return None if lib is None else CompiledMotion(lib, qva)
