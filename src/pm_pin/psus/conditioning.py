"""The 2-norm condition number of a 3x3 matrix, in closed form: batched and scalar.

Both take the Gram matrix G = A A^T and |det A|. The eigenvalues lambda_1 >=
lambda_2 >= lambda_3 of G follow from the trigonometric solution of its
characteristic cubic; then sigma_3 = |det A| / (sigma_1 sigma_2), so

    cond = sigma_1 / sigma_3 = lambda_1 sqrt(lambda_2) / |det A|

(inf where det A = 0), accurate near singularities because the smallest singular
value comes from the determinant. The workspace maps use the batched form on
millions of poses; the servo-loop forward kinematics the scalar one in plain
floats.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def cond_from_gram(
    g00: FloatArray,
    g11: FloatArray,
    g22: FloatArray,
    g01: FloatArray,
    g02: FloatArray,
    g12: FloatArray,
    absdet: FloatArray,
) -> FloatArray:
    """2-norm condition numbers of 3x3 matrices A from G = A A^T and |det A| (batched)."""
    m = (g00 + g11 + g22) * (1.0 / 3.0)
    b00 = g00 - m
    b11 = g11 - m
    b22 = g22 - m
    o01 = g01 * g01
    o02 = g02 * g02
    o12 = g12 * g12
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (o01 + o02 + o12)
    p = np.sqrt(p2 * (1.0 / 6.0))
    detb = b00 * (b11 * b22 - o12) - g01 * (g01 * b22 - g12 * g02) + g02 * (g01 * g12 - b11 * g02)
    p3 = p * p * p
    np.maximum(p3, 1e-300, out=p3)
    ratio = detb / (2.0 * p3)
    np.clip(ratio, -1.0, 1.0, out=ratio)
    phi = np.arccos(ratio) * (1.0 / 3.0)
    twop = 2.0 * p
    lam1 = m + twop * np.cos(phi)
    lam3 = m + twop * np.cos(phi + 2.0 * math.pi / 3.0)
    lam2 = 3.0 * m - lam1 - lam3
    np.maximum(lam2, 0.0, out=lam2)
    with np.errstate(divide="ignore", invalid="ignore"):
        out: FloatArray = lam1 * np.sqrt(lam2) / absdet
    out[np.isnan(out)] = np.inf  # 0/0: rank <= 1
    np.maximum(out, 1.0, out=out)  # rounding can put a perfect conditioning just below 1
    return out


def sigma_extremes(rows: tuple[tuple[float, float, float], ...], det: float) -> tuple[float, float]:
    """Largest and smallest singular values of the 3x3 matrix of ``rows`` (determinant
    ``det``), plain floats: sigma_1 from the Gram matrix's largest eigenvalue, sigma_3 =
    |det| / (sigma_1 sigma_2) (0 where det = 0). Same formula as :func:`cond3`."""
    lam1, lam2 = _gram_top(rows)
    s1 = math.sqrt(lam1)
    s12 = s1 * math.sqrt(lam2)
    return s1, (abs(det) / s12 if s12 > 0.0 else 0.0)


def _gram_top(rows: tuple[tuple[float, float, float], ...]) -> tuple[float, float]:
    """The two largest eigenvalues of G = A A^T for A of ``rows``."""
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = rows
    g00, g11, g22 = (
        a0 * a0 + a1 * a1 + a2 * a2,
        b0 * b0 + b1 * b1 + b2 * b2,
        c0 * c0 + c1 * c1 + c2 * c2,
    )
    g01, g02, g12 = (
        a0 * b0 + a1 * b1 + a2 * b2,
        a0 * c0 + a1 * c1 + a2 * c2,
        b0 * c0 + b1 * c1 + b2 * c2,
    )
    m = (g00 + g11 + g22) / 3.0
    b00, b11, b22 = g00 - m, g11 - m, g22 - m
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (g01 * g01 + g02 * g02 + g12 * g12)
    p = math.sqrt(p2 / 6.0)
    detb = (
        b00 * (b11 * b22 - g12 * g12)
        - g01 * (g01 * b22 - g12 * g02)
        + g02 * (g01 * g12 - b11 * g02)
    )
    ratio = max(-1.0, min(1.0, detb / (2.0 * max(p * p * p, 1e-300))))
    phi = math.acos(ratio) / 3.0
    lam1 = m + 2.0 * p * math.cos(phi)
    lam3 = m + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return lam1, max(3.0 * m - lam1 - lam3, 0.0)


def cond3(rows: tuple[tuple[float, float, float], ...], det: float) -> float:
    """2-norm condition number of the 3x3 matrix of ``rows`` with determinant ``det``.

    Plain floats, the same formula as :func:`cond_from_gram` (a few microseconds).
    """
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = rows
    g00, g11, g22 = (
        a0 * a0 + a1 * a1 + a2 * a2,
        b0 * b0 + b1 * b1 + b2 * b2,
        c0 * c0 + c1 * c1 + c2 * c2,
    )
    g01, g02, g12 = (
        a0 * b0 + a1 * b1 + a2 * b2,
        a0 * c0 + a1 * c1 + a2 * c2,
        b0 * c0 + b1 * c1 + b2 * c2,
    )
    m = (g00 + g11 + g22) / 3.0
    b00, b11, b22 = g00 - m, g11 - m, g22 - m
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (g01 * g01 + g02 * g02 + g12 * g12)
    p = math.sqrt(p2 / 6.0)
    detb = (
        b00 * (b11 * b22 - g12 * g12)
        - g01 * (g01 * b22 - g12 * g02)
        + g02 * (g01 * g12 - b11 * g02)
    )
    ratio = max(-1.0, min(1.0, detb / (2.0 * max(p * p * p, 1e-300))))
    phi = math.acos(ratio) / 3.0
    lam1 = m + 2.0 * p * math.cos(phi)
    lam3 = m + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    lam2 = max(3.0 * m - lam1 - lam3, 0.0)
    absdet = abs(det)
    if absdet == 0.0:
        return math.inf
    return max(lam1 * math.sqrt(lam2) / absdet, 1.0)
