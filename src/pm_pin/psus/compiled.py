"""The servo-loop fast path: the LinuxCNC component's C kinematics, loaded with ctypes.

:func:`compiled_kinematics` builds the C of :func:`pm_pin.psus.ckernel.kinematics_c_source`
(the very code the LinuxCNC component runs) into a shared library with the system's C
compiler on first use, caches it (in ``$PM_PIN_CACHE_DIR``, default
``~/.cache/pm_pin``, keyed by a hash of the source, so every parameter set gets its
own) and loads it. Without a compiler it returns None, and
:meth:`pm_pin.psus.mechanism.Mechanism.servo_fk` falls back to the Python forward
kinematics.

The C's contract is the LinuxCNC one: travels in, orientation out, Newton from the
guess (then once from home), an error rather than a pose outside the working mode
(each leg on its IK branch, det K of the home pose's sign), residual below
:data:`COMPILED_FK_TOL_MM` (1e-12 mm, tighter than LinuxCNC's 1e-10 mm so that
it agrees with the Python forward kinematics to 1e-12 rad). The exported entry point
refuses a guess that is not a rotation (the check of :mod:`pm_pin.validate`, in C),
and the Python side words every refusal as the Python forward kinematics does.

The building and caching is :mod:`pm_pin.psus.cbuild`'s, shared with the batch
inverse kinematics of :mod:`pm_pin.psus.cbatch`.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.errors import AssemblyModeChange, ConvergenceError, InvalidArgument, NotAssemblable
from pm_pin.psus.cbuild import build_library, find_compiler
from pm_pin.psus.cbuild import cache_dir as cache_dir  # where the libraries are kept
from pm_pin.psus.ckernel import ERROR_CODES, FK_MAX_ITERATIONS
from pm_pin.psus.ckernel import kinematics_c_source as _source
from pm_pin.psus.params import MechanismParams
from pm_pin.validate import ROTATION_TOL

FloatArray = NDArray[np.float64]

#: Residual tolerance of the compiled forward kinematics [mm]: tighter than LinuxCNC's
#: 1e-10 mm, so that a pose agrees with the Python one (1e-13 m) to 1e-12 rad.
COMPILED_FK_TOL_MM = 1e-12

#: The API's own code for a guess that is not a rotation (the kernel's codes are -1..-14).
GUESS_NOT_ROTATION = -101

#: Exported entry points around the static C kernel (plain doubles, [mm]). The FK
#: checks its guess as :func:`pm_pin.validate.rows_are_rotation` does (max |R^T R - I|
#: <= tol, det R > 0, false for NaN): Newton from a matrix that is not a rotation would
#: return one that is not either.
_API = r"""
static int pmk_api_is_rotation(const double *R)
{
    const double tol = PMK_API_ROTATION_TOL, lo = -PMK_API_ROTATION_TOL;
    const double a0 = R[0], b0 = R[1], c0 = R[2];
    const double a1 = R[3], b1 = R[4], c1 = R[5];
    const double a2 = R[6], b2 = R[7], c2 = R[8];
    const double e[6] = {
        a0 * a0 + a1 * a1 + a2 * a2 - 1.0, b0 * b0 + b1 * b1 + b2 * b2 - 1.0,
        c0 * c0 + c1 * c1 + c2 * c2 - 1.0, a0 * b0 + a1 * b1 + a2 * b2,
        a0 * c0 + a1 * c1 + a2 * c2, b0 * c0 + b1 * c1 + b2 * c2};
    int k;
    for (k = 0; k < 6; k++)
        if (!(lo <= e[k] && e[k] <= tol))
            return 0;
    return a0 * (b1 * c2 - b2 * c1) - b0 * (a1 * c2 - a2 * c1) + c0 * (a1 * b2 - a2 * b1) > 0.0;
}

/* R made a rotation again: the Newton steps' rounding shrinks its columns by ~1e-17 a
   call, which a servo loop feeding each pose back as the next guess would add up to a
   refused guess within a day; one first-order polar step R (3 I - R^T R) / 2 on the
   first two columns, the third their cross product */
static void pmk_api_orthonormalize(double M[3][3])
{
    const double e00 = M[0][0] * M[0][0] + M[1][0] * M[1][0] + M[2][0] * M[2][0] - 1.0;
    const double e11 = M[0][1] * M[0][1] + M[1][1] * M[1][1] + M[2][1] * M[2][1] - 1.0;
    const double e01 = M[0][0] * M[0][1] + M[1][0] * M[1][1] + M[2][0] * M[2][1];
    const double h0 = 1.0 - 0.5 * e00, h1 = 1.0 - 0.5 * e11, q = 0.5 * e01;
    int r;
    for (r = 0; r < 3; r++) {
        const double c0 = M[r][0], c1 = M[r][1];
        M[r][0] = h0 * c0 - q * c1;
        M[r][1] = h1 * c1 - q * c0;
    }
    M[0][2] = M[1][0] * M[2][1] - M[2][0] * M[1][1];
    M[1][2] = M[2][0] * M[0][1] - M[0][0] * M[2][1];
    M[2][2] = M[0][0] * M[1][1] - M[1][0] * M[0][1];
}

int pmk_api_fk(const double *s, double *R, int *iterations)
{
    double M[3][3];
    int k, code;
    *iterations = 0;
    if (!pmk_api_is_rotation(R))
        return PMK_API_GUESS_NOT_ROTATION;
    for (k = 0; k < 9; k++)
        M[k / 3][k % 3] = R[k];
    code = pmk_fk_matrix(s, M, iterations);
    if (code == PMK_OK) {
        pmk_api_orthonormalize(M);
        for (k = 0; k < 9; k++)
            R[k] = M[k / 3][k % 3];
    }
    return code;
}

int pmk_api_ik(const double *R, double *s, int *leg)
{
    double M[3][3];
    int k;
    for (k = 0; k < 9; k++)
        M[k / 3][k % 3] = R[k];
    return pmk_ik_matrix(M, s, leg);
}
"""


def _api_source() -> str:
    return (
        f"#define PMK_API_ROTATION_TOL {ROTATION_TOL!r}\n"
        f"#define PMK_API_GUESS_NOT_ROTATION ({GUESS_NOT_ROTATION})\n" + _API
    )


class CompiledKinematics:
    """The C kinematics of one parameter set, loaded from its shared library.

    Not thread-safe (it keeps its call buffers: numpy arrays whose memory the C reads
    and writes, so that a call converts no Python floats through ctypes).
    """

    def __init__(self, library: Path) -> None:
        self.library = library
        lib = ctypes.CDLL(str(library))
        dp = ctypes.POINTER(ctypes.c_double)
        # No argtypes: they would convert every argument on each call (~0.6 us of a
        # ~1 us call); the only arguments ever passed are the pointers made here.
        self._fk, self._ik = lib.pmk_api_fk, lib.pmk_api_ik
        self._fk.restype = self._ik.restype = ctypes.c_int
        #: The call buffers: travels [mm], the orientation (row-major), the count out.
        self._s = np.zeros(3)
        self._R = np.zeros((3, 3))
        self._n = ctypes.c_int(0)
        self._args = (self._s.ctypes.data_as(dp), self._R.ctypes.data_as(dp), ctypes.byref(self._n))
        #: Newton iterations of the last :meth:`fk` call.
        self.iterations = 0

    def fk(self, s: ArrayLike, guess: ArrayLike) -> FloatArray:
        """Orientation (3, 3) for slider travels ``s`` [m] (3,), Newton from ``guess`` (3, 3).

        Raises:
            InvalidArgument: ``s`` not three finite numbers, ``guess`` not a rotation.
            NotAssemblable: a travel outside its rail.
            AssemblyModeChange: the only pose found is outside the working mode.
            ConvergenceError: no convergence, or a singular Jacobian.
        """
        if not (type(s) is np.ndarray and s.shape == (3,) and s.dtype == np.float64):
            s = validate.finite_array(s, "s", (3,), "m")
            if s.shape != (3,):
                raise InvalidArgument("s", f"must have shape (3,), got {s.shape}")
        if not (type(guess) is np.ndarray and guess.shape == (3, 3) and guess.dtype == np.float64):
            guess = validate.rotation(guess, "guess")
        np.multiply(s, 1e3, out=self._s)
        self._R[...] = guess  # the C checks it is a rotation
        code = self._fk(*self._args)
        self.iterations = self._n.value
        if code != 0:
            _raise_fk(code, s, guess)
        return self._R.copy()

    def ik(self, R: ArrayLike) -> FloatArray:
        """Slider travels [m] (3,) for one orientation (3, 3); ValueError if unreachable."""
        self._R[...] = validate.rotation(R, "R")
        code = self._ik(self._args[1], self._args[0], self._args[2])
        if code != 0:
            raise ValueError(f"leg {self._n.value + 1} cannot reach (C code {code})")
        return 1e-3 * self._s


def _raise_fk(code: int, s: FloatArray, guess: ArrayLike) -> None:
    """The error of a failed C forward kinematics, worded as the Python one's."""
    if code == GUESS_NOT_ROTATION:
        validate.rotation(guess, "guess")  # words the refusal
        raise InvalidArgument("guess", f"is not a rotation matrix to {ROTATION_TOL:g}")
    validate.finite_array(s, "s", (3,), "m")  # a NaN travel: named as such
    names = {v: k for k, v in ERROR_CODES.items()}
    name = names.get(code, str(code))
    if name == "FK_JOINT_OUT_OF_RANGE":
        raise NotAssemblable(0, "slider_outside_rail", f"a travel of {s * 1e3} mm is off its rail")
    if name == "FK_OTHER_MODE":
        raise AssemblyModeChange(
            None, float("nan"), float("nan"), "other_mode", "C kinematics: outside the working mode"
        )
    raise ConvergenceError(
        f"C forward kinematics ({name}; |f| in mm)",
        FK_MAX_ITERATIONS,
        float("nan"),
        COMPILED_FK_TOL_MM,
    )


def compiled_kinematics(
    params: MechanismParams | None = None, compiler: str | None = None
) -> CompiledKinematics | None:
    """The compiled kinematics of ``params`` (built on first use), or None without a compiler."""
    p = MechanismParams() if params is None else params
    source = "#include <math.h>\n" + _source(p, COMPILED_FK_TOL_MM) + _api_source()
    cc = find_compiler(compiler)
    if cc is None:
        return None
    lib = build_library(source, cc, "pmk")
    return None if lib is None else CompiledKinematics(lib)
